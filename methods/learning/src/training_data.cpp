#include "calibench/learning/training_data.hpp"

#include <algorithm>
#include <chrono>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/random.hpp"

namespace calibench::learning {

namespace {
// Independent streams derived from (seed, epoch, index).
constexpr std::uint64_t kJitterStream = 0x6a17;
constexpr std::uint64_t kPointStream = 0x9017;
constexpr std::uint64_t kShuffleStream = 0x5f1e;
}  // namespace

// ---- FrameListDataset ----

FrameListDataset::FrameListDataset(std::vector<Frame> frames, std::string name)
    : frames_(std::move(frames)), root_("memory:" + name) {
  label = std::move(name);
}

std::string FrameListDataset::frame_id(std::size_t index) const {
  return frames_.at(index).id.empty() ? fmt::format("{:06d}", index) : frames_.at(index).id;
}

Frame FrameListDataset::load(std::size_t index, const LoadOptions& options) const {
  if (index >= frames_.size()) {
    throw DataError(root_.string(), fmt::format("frame {} of {}", index, frames_.size()));
  }
  Frame f = frames_[index];
  if (!options.image) f.image = cv::Mat();
  return f;
}

// ---- CalibrationDataset ----

CalibrationDataset::CalibrationDataset(std::vector<std::shared_ptr<const Dataset>> sources,
                                       TrainingDataSettings settings)
    : sources_(std::move(sources)), settings_(std::move(settings)) {
  if (!(settings_.range.max_rotation_rad > 0.0) && !(settings_.range.max_translation_m > 0.0)) {
    throw ConfigError("training data: the decalibration range is zero (give e.g. --range 10,1.0)");
  }
  for (const auto& s : sources_) {
    if (!s) throw ConfigError("training data: null dataset");
    offsets_.push_back(total_);
    total_ += s->size();
  }
  if (total_ == 0) throw ConfigError("training data: no frames in the given datasets");
}

std::vector<std::string> CalibrationDataset::describe() const {
  std::vector<std::string> out;
  for (const auto& s : sources_) {
    out.push_back(fmt::format("{} ({}, {} frames, {})", s->label, s->root().string(), s->size(),
                              to_string(s->layout())));
  }
  return out;
}

TrainingSample CalibrationDataset::get(std::size_t index, std::uint64_t epoch) const {
  if (index >= total_) throw Error(fmt::format("training sample {} of {}", index, total_));
  const auto it = std::upper_bound(offsets_.begin(), offsets_.end(), index) - 1;
  const auto source = static_cast<std::size_t>(it - offsets_.begin());
  const Dataset& data = *sources_[source];
  LoadOptions load_options;
  load_options.ground_truth_extras = false;
  const Frame frame = data.load(index - *it, load_options);
  if (frame.image.empty()) {
    throw DataError(data.root().string(), "frame " + data.frame_id(index - *it) + " has no image");
  }

  const auto& s = settings_;
  const DecalibrationSampler sampler(s.range, s.protocol, mix_seed(s.seed, epoch));
  TrainingSample out;
  out.index = index;
  out.T_gt = frame.T_cam_lidar;
  Rng jitter(mix_seed(s.seed, kJitterStream, mix_seed(epoch, index)));
  out.rgb = prepare_rgb(frame.image, s.preprocess, s.augment ? &jitter : nullptr);
  // Redraw (deterministically) when too few points land in the image, if asked to.
  for (int attempt = 0;; ++attempt) {
    const std::uint64_t draw =
        attempt == 0 ? index : mix_seed(index, static_cast<std::uint64_t>(attempt));
    out.T_init = sampler.perturb(out.T_gt, draw);
    out.lidar =
        prepare_lidar(frame.cloud, frame.camera, out.T_init, s.preprocess, &out.n_lidar_pixels);
    if (s.min_lidar_pixels == 0 || out.n_lidar_pixels >= s.min_lidar_pixels || attempt >= 8) break;
  }
  if (s.gt_depth) {
    out.lidar_gt = prepare_lidar(frame.cloud, frame.camera, out.T_gt, s.preprocess);
  }

  // Points for the point-distance loss, in the camera frame under T_init.
  const std::vector<std::size_t> keep = kept_points(frame.cloud, s.preprocess);
  const std::size_t n = std::min(keep.size(), s.loss_points);
  Rng pick(mix_seed(s.seed, kPointStream, mix_seed(epoch, index)));
  auto points = torch::empty({static_cast<std::int64_t>(n), 3}, torch::kFloat);
  auto* pp = points.data_ptr<float>();
  const Eigen::Matrix3f R = out.T_init.rotation().cast<float>();
  const Eigen::Vector3f t = out.T_init.translation().cast<float>();
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t j = n == keep.size() ? keep[k] : keep[pick.below(keep.size())];
    const auto& p = frame.cloud.points[j];
    const Eigen::Vector3f q = R * Eigen::Vector3f(p.x, p.y, p.z) + t;
    pp[3 * k] = q.x();
    pp[3 * k + 1] = q.y();
    pp[3 * k + 2] = q.z();
  }
  out.points = points;

  const SE3 T_corr = out.T_gt * out.T_init.inverse();
  torch::Tensor tt, tq;
  se3_to_correction(T_corr, tt, tq);
  out.translation = tt.to(torch::kFloat);
  out.rotation = tq.to(torch::kFloat);
  const CameraModel cam = network_camera(frame.camera, s.preprocess);
  out.camera = torch::tensor({cam.fx, cam.fy, cam.cx, cam.cy}, torch::kDouble).to(torch::kFloat);
  return out;
}

// ---- Batches ----

Batch collate(std::vector<TrainingSample> samples) {
  if (samples.empty()) throw Error("collate: empty batch");
  Batch b;
  std::vector<torch::Tensor> rgb, lidar, lidar_gt, t, q, cam;
  for (auto& s : samples) {
    rgb.push_back(s.rgb);
    lidar.push_back(s.lidar);
    if (s.lidar_gt.defined()) lidar_gt.push_back(s.lidar_gt);
    t.push_back(s.translation);
    q.push_back(s.rotation);
    cam.push_back(s.camera);
    b.target.points.push_back(s.points);
    b.T_init.push_back(s.T_init);
    b.T_gt.push_back(s.T_gt);
    b.indices.push_back(s.index);
  }
  b.rgb = torch::stack(rgb);
  b.lidar = torch::stack(lidar);
  b.target.lidar = b.lidar;
  if (lidar_gt.size() == samples.size()) b.target.lidar_gt = torch::stack(lidar_gt);
  b.target.translation = torch::stack(t);
  b.target.rotation = torch::stack(q);
  b.target.camera = torch::stack(cam);
  return b;
}

Batch Batch::to(const torch::Device& device) const {
  Batch b = *this;
  auto move = [&](torch::Tensor& x) {
    if (x.defined()) x = x.to(device);
  };
  move(b.rgb);
  move(b.lidar);
  move(b.target.translation);
  move(b.target.rotation);
  move(b.target.lidar_gt);
  move(b.target.camera);
  b.target.lidar = b.lidar;
  for (auto& p : b.target.points) move(p);
  return b;
}

// ---- BatchLoader ----

BatchLoader::BatchLoader(const CalibrationDataset& dataset, LoaderSettings settings,
                         std::uint64_t epoch)
    : dataset_(dataset), settings_(settings), epoch_(epoch) {
  if (settings_.batch_size == 0) throw ConfigError("batch size must be at least 1");
  order_.resize(dataset.size());
  for (std::size_t i = 0; i < order_.size(); ++i) order_[i] = i;
  if (settings_.shuffle) {
    Rng rng(mix_seed(dataset.settings().seed, kShuffleStream, epoch));
    for (std::size_t i = order_.size(); i > 1; --i) std::swap(order_[i - 1], order_[rng.below(i)]);
  }
  if (settings_.max_samples > 0 && settings_.max_samples < order_.size()) {
    order_.resize(settings_.max_samples);
  }
  const std::size_t B = settings_.batch_size;
  n_batches_ =
      settings_.drop_last && order_.size() >= B ? order_.size() / B : (order_.size() + B - 1) / B;
  const int workers = std::max(1, settings_.workers);
  for (int w = 0; w < workers; ++w) threads_.emplace_back([this] { work(); });
}

BatchLoader::~BatchLoader() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  for (auto& t : threads_) t.join();
}

void BatchLoader::work() {
  const std::size_t queue = std::max<std::size_t>(1, settings_.queue_batches);
  for (;;) {
    std::size_t b = 0;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [&] { return stop_ || next_to_load_ < next_to_return_ + queue; });
      if (stop_ || next_to_load_ >= n_batches_) return;
      b = next_to_load_++;
    }
    try {
      const std::size_t B = settings_.batch_size;
      const std::size_t begin = b * B;
      const std::size_t end = std::min(order_.size(), begin + B);
      std::vector<TrainingSample> samples;
      samples.reserve(end - begin);
      for (std::size_t i = begin; i < end; ++i) samples.push_back(dataset_.get(order_[i], epoch_));
      Batch batch = collate(std::move(samples));
      std::lock_guard<std::mutex> lock(mutex_);
      ready_.emplace(b, std::move(batch));
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!error_) error_ = std::current_exception();
      stop_ = true;
    }
    cv_.notify_all();
  }
}

std::optional<Batch> BatchLoader::next() {
  std::unique_lock<std::mutex> lock(mutex_);
  if (next_to_return_ >= n_batches_) return std::nullopt;
  const auto start = std::chrono::steady_clock::now();
  cv_.wait(lock, [&] { return error_ || ready_.count(next_to_return_) != 0; });
  wait_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (error_) std::rethrow_exception(error_);
  auto node = ready_.extract(next_to_return_);
  ++next_to_return_;
  lock.unlock();
  cv_.notify_all();
  return std::move(node.mapped());
}

}  // namespace calibench::learning
