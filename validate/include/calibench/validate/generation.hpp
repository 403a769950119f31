#pragma once
// Synthetic data for sweeps through the render module's generate_sequence: a dataset with a
// `generate:` block is generated into its path when missing (and resumed when interrupted),
// and a robustness axis in `regenerate` mode writes one sequence per value into a cache.
//
// Settings travel as JSON: {preset: NAME, ...fields of render::settings_to_json}, the preset's
// settings overridden by the fields given. Only this file's .cpp sees the render types.
#include <cstddef>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "calibench/core/progress.hpp"
#include "calibench/validate/spec.hpp"

namespace calibench::validate {

namespace fs = std::filesystem;

/// Whether this build links the render module.
bool generator_available();

/// The full generate settings (preset + overrides) as render::settings_to_json writes them.
/// Throws ConfigError naming `where` for unknown keys or bad values, or when the build has no
/// render module.
nlohmann::json resolve_generate_settings(const nlohmann::json& block, const std::string& where);

/// Number of frames those settings generate.
std::size_t generated_frame_count(const nlohmann::json& resolved);

/// `resolved` with a generator robustness parameter set:
///   range_noise_sigma  -> lidar_sim.range_noise_sigma_m (metres; 0 switches range noise off)
///   ray_drop_rate      -> lidar_sim.drop_random_probability
///   image_noise_sigma  -> render.read_noise (linear units; 0 switches sensor noise off)
///   image_blur_sigma   -> render.defocus_sigma_px (optical blur before noise; 0 = sharp)
///   time_offset_s      -> camera_time_offset_s (the image taken late; calib stays nominal)
///   scene_density      -> scene_density (the procedural street's density, 0..3)
/// intrinsics_error has no GenerateSettings field (it is a load-time error): ConfigError.
nlohmann::json with_generator_param(nlohmann::json resolved, RobustnessParam param, double value);
/// Whether a parameter can be applied through GenerateSettings.
bool has_generator_field(RobustnessParam param);

/// Generates the sequence into `dir` unless it is already complete (a manifest with the same
/// settings and every frame's files); resumes an interrupted generation. Returns true when it
/// generated anything.
bool ensure_generated(const nlohmann::json& resolved, const fs::path& dir, int threads,
                      const ProgressCallback& progress = {});

/// Cache folder of one robustness value of a generated dataset: DIR.robustness/PARAM=VALUE.
fs::path robustness_cache_dir(const fs::path& dataset_dir, RobustnessParam param, double value);

}  // namespace calibench::validate
