#pragma once
// Training samples over any calibench Dataset (synthetic or KITTI odometry/raw/object).
//
// Sample `index` of epoch `e` is a pure function of (seed, e, index): its decalibration is
// DecalibrationSampler(range, protocol, mix_seed(seed, e)).sample(index) and its colour
// jitter is seeded from the same triple. Validation uses one fixed epoch (perturbations drawn
// once, as in LCCNet's test set). Loading runs on worker threads feeding a bounded queue.
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <exception>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <torch/torch.h>

#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/learning/defaults.hpp"
#include "calibench/learning/net.hpp"
#include "calibench/learning/preprocess.hpp"

namespace calibench::learning {

struct TrainingDataSettings {
  DecalibRange range;  ///< required: the decalibration range of this network
  DecalibProtocol protocol = kDefaultProtocol;
  std::uint64_t seed = 1;
  bool augment = true;               ///< colour jitter (turned off for validation)
  std::size_t loss_points = 2048;    ///< scan points kept per sample for the point loss
  bool gt_depth = false;             ///< also project with T_gt (LossTarget::lidar_gt)
  std::size_t min_lidar_pixels = 0;  ///< 0 = keep all; else redraw T_delta (up to 8 times)
  PreprocessSettings preprocess;
};

/// One preprocessed sample. Tensors are CPU float.
struct TrainingSample {
  torch::Tensor rgb;          ///< [3, H, W]
  torch::Tensor lidar;        ///< [1, H, W] projected with T_init
  torch::Tensor lidar_gt;     ///< [1, H, W] projected with T_gt (only with gt_depth)
  torch::Tensor points;       ///< [N, 3] T_init * p for a subsample of the scan
  torch::Tensor translation;  ///< [3] of T_corr = T_gt * T_init^-1
  torch::Tensor rotation;     ///< [4] (w, x, y, z) of T_corr
  torch::Tensor camera;       ///< [4] (fx, fy, cx, cy) at the network resolution
  SE3 T_init = SE3::Identity();
  SE3 T_gt = SE3::Identity();
  std::size_t index = 0;
  std::size_t n_lidar_pixels = 0;
};

/// A collated batch: inputs plus the loss target, and the transforms for error metrics.
struct Batch {
  torch::Tensor rgb;    ///< [B, 3, H, W]
  torch::Tensor lidar;  ///< [B, 1, H, W]
  LossTarget target;
  std::vector<SE3> T_init, T_gt;
  std::vector<std::size_t> indices;
  std::size_t size() const { return T_init.size(); }
  /// Copy every tensor to `device`.
  Batch to(const torch::Device& device) const;
};
Batch collate(std::vector<TrainingSample> samples);

/// Frames held in memory, as a Dataset (tests, frames generated in-process).
class FrameListDataset : public Dataset {
 public:
  FrameListDataset(std::vector<Frame> frames, std::string name = "memory");
  DatasetLayout layout() const override { return DatasetLayout::kOdometry; }
  const fs::path& root() const override { return root_; }
  std::size_t size() const override { return frames_.size(); }
  std::string frame_id(std::size_t index) const override;
  Frame load(std::size_t index, const LoadOptions& options = {}) const override;
  std::vector<DatasetWarning> warnings() const override { return {}; }

 private:
  std::vector<Frame> frames_;
  fs::path root_;
};

class CalibrationDataset {
 public:
  /// Concatenation of `sources` (each frame is one sample per epoch). Throws ConfigError when
  /// the range is zero or no frames are given.
  CalibrationDataset(std::vector<std::shared_ptr<const Dataset>> sources,
                     TrainingDataSettings settings);
  std::size_t size() const { return total_; }
  /// Thread-safe; throws DataError (naming the frame) when a frame cannot be read.
  TrainingSample get(std::size_t index, std::uint64_t epoch) const;
  /// "label (root, N frames)" per source, for checkpoint metadata.
  std::vector<std::string> describe() const;
  const TrainingDataSettings& settings() const { return settings_; }

 private:
  std::vector<std::shared_ptr<const Dataset>> sources_;
  std::vector<std::size_t> offsets_;
  std::size_t total_ = 0;
  TrainingDataSettings settings_;
};

struct LoaderSettings {
  std::size_t batch_size = kDefaultBatchSize;
  int workers = kDefaultLoaderWorkers;                  ///< loading threads (at least 1)
  std::size_t queue_batches = kDefaultPrefetchBatches;  ///< bounded prefetch queue, in batches
  bool shuffle = true;            ///< order seeded by mix_seed(seed, epoch)
  bool drop_last = false;         ///< drop a final partial batch
  std::size_t max_samples = 0;    ///< 0 = all; else the first max_samples of the order
};

/// Iterates one epoch in batches, loaded by worker threads into a bounded queue. The batch
/// order is deterministic whatever the number of workers.
class BatchLoader {
 public:
  BatchLoader(const CalibrationDataset& dataset, LoaderSettings settings, std::uint64_t epoch);
  ~BatchLoader();
  BatchLoader(const BatchLoader&) = delete;
  BatchLoader& operator=(const BatchLoader&) = delete;
  /// The next batch, or nullopt at the end of the epoch. Rethrows a worker's exception.
  std::optional<Batch> next();
  std::size_t batches() const { return n_batches_; }
  /// Seconds next() spent blocked waiting for a batch.
  double wait_seconds() const { return wait_seconds_; }

 private:
  void work();
  const CalibrationDataset& dataset_;
  LoaderSettings settings_;
  std::uint64_t epoch_;
  std::vector<std::size_t> order_;
  std::size_t n_batches_ = 0;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::size_t next_to_load_ = 0;    ///< batch index the next free worker takes
  std::size_t next_to_return_ = 0;  ///< batch index next() returns next
  std::map<std::size_t, Batch> ready_;
  std::exception_ptr error_;
  bool stop_ = false;
  double wait_seconds_ = 0.0;
  std::vector<std::thread> threads_;
};

}  // namespace calibench::learning
