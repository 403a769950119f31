#include "calibench/validate/generation.hpp"

#include <fmt/format.h>

#include "calibench/core/error.hpp"

#if CALIBENCH_HAVE_RENDER
#include "calibench/render/generate.hpp"
#endif

namespace calibench::validate {

using nlohmann::json;

bool has_generator_field(RobustnessParam param) {
  switch (param) {
    case RobustnessParam::kRangeNoiseSigma:
    case RobustnessParam::kRayDropRate:
    case RobustnessParam::kImageNoiseSigma:
    case RobustnessParam::kImageBlurSigma:
    case RobustnessParam::kTimeOffset:
    case RobustnessParam::kSceneDensity:
      return true;
    case RobustnessParam::kIntrinsicsError:
      return false;
  }
  return false;
}

fs::path robustness_cache_dir(const fs::path& dataset_dir, RobustnessParam param, double value) {
  fs::path base = dataset_dir;
  if (base.filename().empty()) base = base.parent_path();
  return base.parent_path() / (base.filename().string() + ".robustness") /
         fmt::format("{}={:g}", to_string(param), value);
}

json with_generator_param(json resolved, RobustnessParam param, double value) {
  switch (param) {
    case RobustnessParam::kRangeNoiseSigma:
      resolved["lidar_sim"]["range_noise"] = value > 0;
      resolved["lidar_sim"]["range_noise_sigma_m"] = value;
      return resolved;
    case RobustnessParam::kRayDropRate:
      resolved["lidar_sim"]["drop_random_probability"] = value;
      return resolved;
    case RobustnessParam::kImageNoiseSigma:
      resolved["render"]["sensor_noise"] = value > 0;
      resolved["render"]["read_noise"] = value;
      return resolved;
    case RobustnessParam::kImageBlurSigma:
      resolved["render"]["defocus_blur"] = value > 0;
      resolved["render"]["defocus_sigma_px"] = value;
      return resolved;
    case RobustnessParam::kTimeOffset:
      resolved["camera_time_offset_s"] = value;
      return resolved;
    case RobustnessParam::kSceneDensity:
      resolved["scene_density"] = value;
      return resolved;
    default:
      throw ConfigError(fmt::format(
          "robustness parameter '{}' has no field in the generator's settings (GenerateSettings); "
          "it cannot be regenerated",
          to_string(param)));
  }
}

#if CALIBENCH_HAVE_RENDER

bool generator_available() {
  return true;
}

json resolve_generate_settings(const json& block, const std::string& where) {
  if (!block.is_object())
    throw ConfigError(fmt::format("{}: 'generate' must be a mapping of generator settings", where));
  json overrides = block;
  std::string preset = "default";
  if (overrides.contains("preset")) {
    preset = overrides.at("preset").get<std::string>();
    overrides.erase("preset");
  }
  for (const char* k : {"out_dir", "resume", "force", "threads"})
    if (overrides.contains(k))
      throw ConfigError(fmt::format("{}: generate.{} is set by the validator", where, k));
  render::GenerateSettings base = render::generate_preset(preset);
  json j = render::settings_to_json(base);
  j.merge_patch(overrides);
  const render::GenerateSettings s = render::settings_from_json(j, where + ".generate");
  s.validate();
  return render::settings_to_json(s);
}

std::size_t generated_frame_count(const json& resolved) {
  return render::settings_from_json(resolved, "generate").frames;
}

bool ensure_generated(const json& resolved, const fs::path& dir, int threads,
                      const ProgressCallback& progress) {
  render::GenerateSettings s = render::settings_from_json(resolved, "generate");
  s.out_dir = dir;
  s.threads = threads;
  if (fs::exists(dir / "manifest.json")) {
    bool complete = true;
    for (std::size_t k = 0; k < s.frames && complete; ++k)
      complete = render::SequenceGenerator::frame_complete(dir, k);
    const json manifest = render::read_manifest(dir);
    if (complete && manifest.contains("settings") && manifest["settings"] == resolved) return false;
    s.resume = true;  // generate_sequence checks that the settings match
  }
  render::generate_sequence(s, progress);
  return true;
}

#else

bool generator_available() {
  return false;
}

json resolve_generate_settings(const json&, const std::string& where) {
  throw ConfigError(fmt::format(
      "{}: 'generate' needs the render module's generate_sequence, which this build lacks", where));
}

std::size_t generated_frame_count(const json&) {
  return 0;
}

bool ensure_generated(const json&, const fs::path& dir, int, const ProgressCallback&) {
  throw ConfigError(
      fmt::format("{}: cannot generate: this build has no render module", dir.string()));
}

#endif

}  // namespace calibench::validate
