#pragma once
// Multi-range ladders: one network per decalibration range, applied in order, each starting
// from the previous stage's estimate (RegNet, LCCNet: 20deg/1.5m, 10deg/1.0m, 5deg/0.5m,
// 2deg/0.2m, 1deg/0.1m). A ladder manifest (JSON) lists the stages' checkpoints, relative to
// the manifest's folder.
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/frame.hpp"
#include "calibench/learning/checkpoint.hpp"
#include "calibench/learning/preprocess.hpp"
#include "calibench/learning/trainer.hpp"

namespace calibench::learning {

namespace fs = std::filesystem;

struct LadderStageSpec {
  std::string name;     ///< "stage1-20deg/1.5m"
  fs::path checkpoint;  ///< relative to the manifest folder (or absolute)
  DecalibRange range;
};

struct LadderManifest {
  int format = 1;
  std::string architecture;
  std::string preset;
  std::vector<LadderStageSpec> stages;  ///< in the order inference runs them
  std::string to_json() const;
  static LadderManifest from_json(const std::string& text, const std::string& file);
  static LadderManifest read(const fs::path& file);
  void write(const fs::path& file) const;  ///< atomic
};

/// True when `file` is a ladder manifest (a JSON file with a "stages" array), false for a
/// checkpoint. Throws DataError when the file does not exist.
bool is_ladder_manifest(const fs::path& file);

/// Stage k (0-based) of a ladder for `range`: name "stage1-20deg/1.5m" and checkpoint file
/// "stage1_20deg_1.5m.pt", as train-ladder and import-weights write them.
LadderStageSpec ladder_stage(std::size_t k, const DecalibRange& range);

/// A ladder manifest over existing checkpoints, for stages trained one by one (a stage
/// fine-tuned from the previous stage's weights with `calibench train --init`): stage k is
/// `checkpoints[k]`, named by ladder_stage() after the range in its sidecar, its path written
/// relative to the manifest's folder. Every sidecar must name the same architecture and
/// preset; DataError names the checkpoint that differs. Writes `manifest_file` (atomic).
LadderManifest assemble_ladder(const std::vector<fs::path>& checkpoints,
                               const fs::path& manifest_file);

/// The LCCNet/RegNet ladder ranges 20/1.5, 10/1.0, 5/0.5, 2/0.2, 1/0.1 (deg/m).
std::vector<DecalibRange> default_ladder_ranges();

/// What one stage of inference did.
struct StageOutput {
  std::string name;
  SE3 T_est = SE3::Identity();
  double seconds = 0.0;             ///< the whole stage
  double preprocess_seconds = 0.0;  ///< projection and resize
  double network_seconds = 0.0;     ///< forward pass
  std::size_t n_lidar_pixels = 0;
};

/// Loaded networks (one checkpoint, or every stage of a ladder) ready for inference.
class Estimator {
 public:
  /// `weights` is a checkpoint or a ladder manifest. expected_* (when not empty) must match.
  static Estimator load(const fs::path& weights, const torch::Device& device,
                        const std::string& expected_architecture = {},
                        const std::string& expected_preset = {});
  /// Wrap already-built networks (tests, benchmarks). Stages run in the order given.
  Estimator(std::vector<LoadedNetwork> stages, std::vector<std::string> names,
            torch::Device device);

  /// Run every stage in order from T_init; stage k starts from stage k-1's estimate. Returns
  /// one StageOutput per stage; the last one's T_est is the final estimate.
  std::vector<StageOutput> run(const Frame& frame, const SE3& T_init) const;
  /// One stage: T_est = T_corr * T_current.
  StageOutput run_stage(std::size_t stage, const Frame& frame, const SE3& T_current) const;

  std::size_t n_stages() const { return stages_.size(); }
  const CheckpointMeta& meta(std::size_t stage) const { return stages_.at(stage).meta; }
  const PreprocessSettings& preprocess(std::size_t stage) const { return pre_.at(stage); }
  std::string architecture() const;
  std::string preset() const;

 private:
  std::vector<LoadedNetwork> stages_;
  std::vector<std::string> names_;
  std::vector<PreprocessSettings> pre_;
  torch::Device device_;
};

/// Train every stage of a ladder into `out_dir` (stageK.pt + sidecars, ladder.json). With
/// `resume`, finished stages are kept and an interrupted one continues. Each stage trains on
/// its own range; the base job's range is ignored.
struct LadderJob {
  TrainJob base;
  std::vector<DecalibRange> ranges = default_ladder_ranges();
  fs::path out_dir;
  bool resume = false;
};
struct LadderTrainResult {
  fs::path manifest;
  std::vector<TrainResult> stages;
};
/// on_stage(k, n) is called before stage k (0-based) of n starts.
LadderTrainResult train_ladder(const LadderJob& job, const TrainCallbacks& callbacks = {},
                               const std::function<void(std::size_t, std::size_t)>& on_stage = {});

}  // namespace calibench::learning
