// A quick look over a dataset: points per scan and the share that lands in the image.
#include <cmath>

#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/projection.hpp"

namespace calibench {

namespace {

/// k indices spread evenly from 0 to n-1 (all of them when k is 0 or >= n).
std::vector<std::size_t> spread_indices(std::size_t n, std::size_t k) {
  std::vector<std::size_t> out;
  if (k == 0 || k >= n) {
    for (std::size_t i = 0; i < n; ++i) out.push_back(i);
    return out;
  }
  for (std::size_t i = 0; i < k; ++i) {
    const double t = k == 1 ? 0.0 : static_cast<double>(i) / static_cast<double>(k - 1);
    out.push_back(static_cast<std::size_t>(std::llround(t * static_cast<double>(n - 1))));
  }
  return out;
}

}  // namespace

DatasetSummary summarize_dataset(const Dataset& dataset, const DatasetSummarySettings& settings,
                                 const ProgressCallback& progress) {
  DatasetSummary summary;
  summary.layout = dataset.layout();
  summary.root = dataset.root();
  summary.label = dataset.label;
  summary.n_frames = dataset.size();
  summary.has_images = dataset.has_images();
  const std::vector<std::size_t> indices = spread_indices(dataset.size(), settings.max_frames);
  LoadOptions options;
  options.image = settings.read_images;
  double sum_points = 0.0, sum_fraction = 0.0;
  for (std::size_t k = 0; k < indices.size(); ++k) {
    FrameSummary f;
    f.index = indices[k];
    f.id = dataset.frame_id(f.index);
    if (progress) progress(k, indices.size(), "frame " + f.id);
    try {
      const Frame frame = dataset.load(f.index, options);
      const Projection p = project_points(frame.cloud, frame.camera, frame.T_cam_lidar);
      f.n_points = frame.cloud.size();
      f.n_in_image = p.uv.size();
      f.fraction_in_image = p.fraction_in_image();
      f.width = frame.camera.width;
      f.height = frame.camera.height;
      f.timestamp = frame.timestamp;
      f.has_labels = frame.cloud.has_labels();
      f.has_ground_truth = !frame.depth.empty();
      sum_points += static_cast<double>(f.n_points);
      sum_fraction += f.fraction_in_image;
    } catch (const DataError& e) {
      f.error = e.what();
      ++summary.n_failed;
    }
    summary.frames.push_back(std::move(f));
  }
  if (progress) progress(indices.size(), indices.size(), "done");
  const std::size_t n_ok = indices.size() - summary.n_failed;
  if (n_ok > 0) {
    summary.mean_points = sum_points / static_cast<double>(n_ok);
    summary.mean_fraction_in_image = sum_fraction / static_cast<double>(n_ok);
  }
  summary.warnings = dataset.warnings();
  return summary;
}

}  // namespace calibench
