#pragma once
// The generic training loop for every CalibrationNet: Adam with weight decay, a step or cosine
// LR schedule, gradient-norm clipping, a validation pass per epoch with the validator's error
// metrics, a per-epoch CSV log (FILE.csv), atomic checkpoints each epoch and exact resume
// (weights, optimizer state and epoch; sampling and shuffling are pure functions of
// (seed, epoch), and LibTorch's RNG is reseeded from them each epoch).
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/progress.hpp"
#include "calibench/learning/checkpoint.hpp"
#include "calibench/learning/defaults.hpp"
#include "calibench/learning/training_data.hpp"

namespace calibench::learning {

namespace fs = std::filesystem;

enum class LrSchedule { kConstant, kStep, kCosine };
std::string to_string(LrSchedule schedule);
LrSchedule parse_lr_schedule(const std::string& name);  ///< "constant", "step", "cosine"

struct TrainSettings {
  int epochs = 120;  ///< LCCNet trains 120 epochs per stage
  std::size_t batch_size = kDefaultBatchSize;
  double learning_rate = 3e-4;  ///< Adam, LCCNet's value
  double weight_decay = 5e-6;   ///< Adam weight decay, LCCNet's value
  LrSchedule schedule = LrSchedule::kStep;
  std::vector<int> milestones = {20, 50, 70};  ///< kStep: epochs where LR *= lr_gamma
  double lr_gamma = 0.5;
  double min_learning_rate = 1e-6;    ///< kCosine floor
  double grad_clip_norm = 2.0;        ///< max global gradient L2 norm, 0 = off
  int workers = kDefaultLoaderWorkers;                      ///< data loading threads
  std::size_t prefetch_batches = kDefaultPrefetchBatches;  ///< bounded queue depth
  std::size_t max_train_samples = 0;  ///< per epoch, 0 = all
  std::size_t max_val_samples = 0;    ///< 0 = all
  std::uint64_t seed = 1;
  std::string device = "auto";     ///< "cpu", "cuda", "cuda:N", "auto"
  int threads = 0;                 ///< LibTorch intra-op threads, 0 = default
  bool augment = true;             ///< colour jitter on training samples
  std::size_t loss_points = 2048;  ///< points per sample for the point-distance loss
  /// Validation perturbations are drawn once with this epoch number (and the seed).
  std::uint64_t validation_epoch = 1000003;
  std::string to_json() const;
};

/// What one epoch did. Errors use the validator's definitions.
struct EpochStats {
  int epoch = 0;  ///< 1-based
  double learning_rate = 0.0;
  double train_loss = 0.0;
  double val_loss = 0.0;
  ErrorSummary val;
  double seconds = 0.0;
  double data_wait_fraction = 0.0;  ///< share of the training time spent waiting for data
  double samples_per_second = 0.0;
};

struct TrainJob {
  std::string architecture;  ///< registry name, e.g. "lccnet"
  std::string preset = kDefaultPreset;
  std::vector<std::shared_ptr<const Dataset>> train;
  std::vector<std::shared_ptr<const Dataset>> val;  ///< empty: no validation pass
  DecalibRange range;
  DecalibProtocol protocol = kDefaultProtocol;
  TrainSettings settings;
  fs::path out;  ///< checkpoint file; FILE.json, FILE.optim (resume state), FILE.csv beside it
  bool resume = false;      ///< continue from `out` when it exists (exactly)
  fs::path rgb_pretrained;  ///< optional ImageNet ResNet-18 state dict for the RGB branch
  fs::path init_weights;    ///< optional checkpoint to start from (same architecture)
  /// The architecture's own settings (a YAML map, e.g. {lambda_T: 0.5}; null = defaults),
  /// validated before any work and recorded resolved in the checkpoint metadata.
  YAML::Node options;
};

/// Progress: done/total batches over the whole run; `what` carries loss, error and epoch. The
/// CLI's ProgressBar adds the ETA. on_epoch is called after each epoch's checkpoint is written.
struct TrainCallbacks {
  ProgressCallback progress;
  std::function<void(const EpochStats&)> on_epoch;
  /// A sentence the user should read before the run goes on, e.g. that a resume plans another
  /// number of epochs than the interrupted run, which moves a cosine schedule.
  std::function<void(const std::string&)> notice;
};

struct TrainResult {
  fs::path checkpoint;
  CheckpointMeta meta;
  std::vector<EpochStats> epochs;  ///< the epochs run in this call
  int start_epoch = 0;             ///< epochs already done before this call (resume)
  bool already_complete = false;   ///< resume found every epoch done
};

/// Throws ConfigError for bad settings (before any work), DataError for unreadable data.
TrainResult train_network(const TrainJob& job, const TrainCallbacks& callbacks = {});

/// Validation of a network on a dataset with the validator's metrics (no gradients).
struct Evaluation {
  ErrorSummary errors;
  ErrorSummary initial;
  double loss = 0.0;
};
Evaluation evaluate_network(CalibrationNet& net, const CalibrationDataset& data,
                            const LoaderSettings& loader, std::uint64_t epoch,
                            const torch::Device& device);

/// Rotation (deg) and translation (cm, |t(E)| with E = T_est T_gt^-1) errors of T_est against
/// T_gt: the validator's definitions (core's calibration_error).
double rotation_error_deg(const SE3& T_est, const SE3& T_gt);
double translation_error_cm(const SE3& T_est, const SE3& T_gt);
ErrorSummary summarize_errors(const std::vector<double>& rot_deg,
                              const std::vector<double>& trans_cm);

}  // namespace calibench::learning
