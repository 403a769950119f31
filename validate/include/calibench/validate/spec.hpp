#pragma once
// Sweep specs: what a `calibench sweep` runs, parsed and validated before any work starts.
//
//   seed: 42
//   trials_per_frame: 10
//   protocols: [uniform, magnitude, fixed]       # core's three (core/decalibration.hpp)
//   ranges: [20deg/1.5m, 10deg/1.0m, 5deg/0.5m]  # or "lccnet-ladder" / "paper-ranges"
//   datasets:
//     - {label: sim, domain: sim, path: sim/seq00, frames: {first: 0, count: 5, step: 1}}
//     - {label: kitti, domain: real, path: ../shared/data/kitti-object, frames: [0, 2]}
//   methods:
//     - {name: identity}
//     - {name: perturbed-oracle, label: oracle, settings: {rotation_deg: {...}}}
//     - {name: lccnet, weights: ladder.json, settings: {...}}
//     - {name: calib-anything, ranges: [10deg/0.5m], knows_range: false}
//     - {name: perturbed-oracle, label: oracle+edges, refine: edges, refine_settings: {...}}
//   success_thresholds: [1deg/2.5cm, 2deg/5cm]
//   robustness: {parameter: range_noise_sigma, values: [0, 0.02], datasets: [sim],
//                mode: load}                      # or regenerate (generator settings)
// A dataset may carry `generate: {preset: fixture, frames: 3, ...}` (render's GenerateSettings
// as JSON fields): it is generated into its path before the sweep when missing.
//
// Relative paths are relative to the spec file's folder. Unknown keys anywhere are errors.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/defaults.hpp"

namespace calibench::validate {

namespace fs = std::filesystem;

struct DatasetSpec {
  std::string label;
  std::string domain;  ///< "sim" or "real"
  fs::path path;       ///< resolved
  /// Frame indices to use; empty means every frame of the dataset.
  std::vector<std::size_t> frames;
  /// Frame selection as written, when it is a range (count 0 = to the end).
  std::size_t first = 0, count = 0, step = 1;
  bool explicit_frames = false;
  /// Generator settings (`generate:` block, resolved by resolve_generate_settings); null when
  /// the dataset is read as it is. A dataset with settings is generated into `path` when it
  /// is missing or incomplete.
  nlohmann::json generate;
};

struct MethodSpec {
  std::string name;   ///< registry name
  std::string label;  ///< name in records and tables (defaults to name; unique in a spec)
  YAML::Node config;  ///< settings passed to the factory (with `weights` resolved into it)
  /// Frames the method sees at once (`joint_frames:`, >= 1): the trial's frame plus the next
  /// joint_frames - 1 frames of the same dataset (the preceding ones near its end), passed as
  /// Context::extra_frames, for methods that fit one extrinsic to several frames. All of them
  /// must share the trial frame's T_cam_lidar, and they share its T_init.
  int joint_frames = 1;
  /// `knows_range: true`: the method is told each trial's decalibration range
  /// (Context::max_rotation_rad / max_translation_m). Off by default: a method that sizes its
  /// search from the range would know a bound on the answer.
  bool knows_range = false;
  /// `refine: edges` (or mutual_info, any registered method): a refinement stage run from the
  /// method's estimate (methods::RefinedMethod); `refine_settings:` its settings. Empty: none.
  std::string refine;
  YAML::Node refine_config;
  /// `ranges:` on the entry: the ranges this method runs at, as indices into
  /// SweepSpec::ranges (which then also lists every method's own ranges). Empty: all of
  /// SweepSpec::ranges.
  std::vector<std::size_t> ranges;
  bool runs_at(std::size_t range_index) const;
};

/// Threshold pair for success rates: a trial succeeds when both errors are at most these.
struct SuccessThreshold {
  double rotation_deg = 0;
  double translation_cm = 0;
  std::string label() const;  ///< "1deg/2.5cm"
  /// "1deg/2.5cm" or "1,2.5".
  static SuccessThreshold parse(const std::string& text);
};

/// One parameter varied along a robustness axis. Load-time parameters perturb each loaded
/// Frame deterministically (they work on real data too); generator parameters regenerate the
/// synthetic sequence through the render module's generate_sequence.
enum class RobustnessParam {
  kIntrinsicsError,  ///< load-time: relative focal-length error seen by the method (0.01 = 1%)
  kImageNoiseSigma,  ///< load-time: additive Gaussian image noise, 8-bit grey levels
  kImageBlurSigma,   ///< load-time: Gaussian blur of the image, pixels
  kRangeNoiseSigma,  ///< load-time: Gaussian noise along each LiDAR ray, metres
  kRayDropRate,      ///< load-time: probability that a LiDAR return is dropped
  kTimeOffset,       ///< generator: LiDAR-camera time offset with ego motion, seconds
  kSceneDensity,     ///< generator: density of the procedural street's props, 0..3 (preset: 1)
};
std::string to_string(RobustnessParam p);
RobustnessParam parse_robustness_param(const std::string& name);
bool is_load_time(RobustnessParam p);

struct RobustnessSpec {
  RobustnessParam parameter = RobustnessParam::kRangeNoiseSigma;
  std::vector<double> values;
  /// Labels of the datasets varied; empty = every dataset (load-time) or every sim dataset
  /// with a `generate` block (generator parameters).
  std::vector<std::string> datasets;
  /// true: regenerate each value's sequence through GenerateSettings (datasets with a
  /// `generate` block); false: apply the value to each loaded frame. `mode: regenerate|load`;
  /// the default is load for load-time parameters.
  bool regenerate = false;
};

struct SweepSpec {
  fs::path source;  ///< the spec file (empty when parsed from a string)
  std::uint64_t seed = 0;
  int trials_per_frame = 1;
  std::vector<DecalibProtocol> protocols{kDefaultProtocol};
  std::vector<DecalibRange> ranges;
  std::vector<DatasetSpec> datasets;
  std::vector<MethodSpec> methods;
  std::vector<SuccessThreshold> success_thresholds{{1.0, 2.5}, {2.0, 5.0}};
  std::optional<RobustnessSpec> robustness;
};

/// Parses and validates a spec: unknown keys, empty lists, non-positive trial counts and bad
/// ranges are ConfigErrors naming the file, line and field. Does not touch datasets or methods
/// (see check_sweep_spec).
SweepSpec parse_sweep_spec(const YAML::Node& root, const fs::path& source = {});
SweepSpec load_sweep_spec(const fs::path& path);

/// Everything that can be checked before work starts: every dataset opens and holds the
/// selected frames (DataError otherwise), every method is registered and accepts its
/// settings (ConfigError otherwise, from the method's own factory). Fills in
/// DatasetSpec::frames. Call register_builtin_methods() first.
void check_sweep_spec(SweepSpec& spec);

/// The spec as JSON for the manifest (resolved paths, explicit frame lists, defaults filled).
nlohmann::json spec_to_json(const SweepSpec& spec);

/// The LCCNet ladder (20/1.5, 10/1.0, 5/0.5, 2/0.2, 1/0.1) and the seed paper's ranges.
std::vector<DecalibRange> lccnet_ladder();
std::vector<DecalibRange> paper_ranges();

/// YAML to JSON (scalars become numbers or booleans where they parse as such).
nlohmann::json yaml_to_json(const YAML::Node& node);

}  // namespace calibench::validate
