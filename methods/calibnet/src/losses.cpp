#include "calibench/calibnet/losses.hpp"

#include <algorithm>

namespace calibench::calibnet {

torch::Tensor photometric_loss(const torch::Tensor& predicted, const torch::Tensor& target) {
  return (predicted - target).pow(2).mean();
}

torch::Tensor chamfer_distance(const torch::Tensor& a, const torch::Tensor& b) {
  if (a.size(0) == 0 || b.size(0) == 0) return torch::zeros({}, a.options());
  // Squared distances from the expansion |x|^2 - 2 x.y + |y|^2 (cdist's sqrt would make the
  // gradient infinite at coincident points).
  const auto d2 =
      (a.pow(2).sum(1, true) - 2 * a.matmul(b.transpose(0, 1)) + b.pow(2).sum(1).unsqueeze(0))
          .clamp_min(0.0);
  return std::get<0>(d2.min(1)).mean() + std::get<0>(d2.min(0)).mean();
}

namespace {

torch::Tensor strided_subset(const torch::Tensor& points, int max_points) {
  const auto n = points.size(0);
  if (max_points <= 0 || n <= max_points) return points;
  const auto index = torch::linspace(0, static_cast<double>(n - 1), max_points,
                                     torch::TensorOptions().dtype(torch::kDouble))
                         .round()
                         .to(torch::kLong)
                         .to(points.device());
  return points.index_select(0, index);
}

}  // namespace

CalibNetLoss calibnet_loss(const torch::Tensor& depth_init, const TensorCamera& camera,
                           const torch::Tensor& T_pred, const torch::Tensor& T_true,
                           const LossSettings& settings,
                           const std::vector<torch::Tensor>& points_init) {
  const auto B = depth_init.size(0);
  const int H = static_cast<int>(depth_init.size(2));
  const int W = static_cast<int>(depth_init.size(3));
  std::vector<torch::Tensor> predicted_maps, target_maps, chamfers;
  for (std::int64_t b = 0; b < B; ++b) {
    const auto K = camera.K[b];
    const auto offset = camera.offset[b];
    const auto points = back_project(depth_init[b][0], K, offset);
    const auto moved_pred = transform_points(T_pred[b], points);
    const auto moved_true = transform_points(T_true[b], points);
    predicted_maps.push_back(splat_depth(moved_pred, K, offset, H, W, settings.transformer));
    // The target is a constant: detach so no gradient is spent on it.
    target_maps.push_back(splat_depth(moved_true.detach(), K, offset, H, W, settings.transformer));
    const auto cloud = points_init.empty()
                           ? strided_subset(points, settings.chamfer_max_points)
                           : strided_subset(points_init.at(static_cast<std::size_t>(b)),
                                            settings.chamfer_max_points)
                                 .to(T_pred.scalar_type());
    chamfers.push_back(chamfer_distance(transform_points(T_pred[b], cloud),
                                        transform_points(T_true[b], cloud).detach()));
  }
  CalibNetLoss loss;
  const double unit = settings.photometric_depth_scale_m;
  loss.photometric =
      photometric_loss(torch::stack(predicted_maps) / unit, torch::stack(target_maps) / unit);
  loss.chamfer = torch::stack(chamfers).mean();
  loss.total = settings.alpha * loss.photometric + settings.beta * loss.chamfer;
  return loss;
}

}  // namespace calibench::calibnet
