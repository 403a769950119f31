#include "calibench/calibnet/losses.hpp"

#include <algorithm>
#include <cmath>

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

torch::Tensor earth_movers_distance(const torch::Tensor& a, const torch::Tensor& b, double blur_m) {
  if (a.size(0) == 0 || b.size(0) == 0) return torch::zeros({}, a.options());
  const auto cost =
      (a.pow(2).sum(1, true) - 2 * a.matmul(b.transpose(0, 1)) + b.pow(2).sum(1).unsqueeze(0))
          .clamp_min(0.0);
  torch::Tensor plan;
  {
    torch::NoGradGuard no_grad;
    // Log-domain Sinkhorn on the detached cost, with epsilon annealed geometrically from the
    // largest cost (where one iteration is already converged) to blur^2: each level starts
    // from the previous level's potentials, so two iterations per level suffice (epsilon
    // scaling); the last level runs ten.
    const auto C = cost.detach();
    const double log_a = -std::log(static_cast<double>(a.size(0)));
    const double log_b = -std::log(static_cast<double>(b.size(0)));
    auto f = torch::zeros({C.size(0)}, C.options());
    auto g = torch::zeros({C.size(1)}, C.options());
    const double eps_end = std::max(blur_m * blur_m, 1e-12);
    double eps = std::max(C.max().item<double>(), eps_end);
    const auto update = [&](double e) {
      f = -e * torch::logsumexp((g.unsqueeze(0) - C) / e + log_b, 1);
      g = -e * torch::logsumexp((f.unsqueeze(1) - C) / e + log_a, 0);
    };
    while (eps > eps_end) {
      for (int k = 0; k < 2; ++k) update(eps);
      eps = std::max(eps * 0.5, eps_end);
    }
    for (int k = 0; k < 10; ++k) update(eps_end);
    plan = torch::exp((f.unsqueeze(1) + g.unsqueeze(0) - C) / eps_end + log_a + log_b);
  }
  return (plan * cost).sum();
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
  std::vector<torch::Tensor> predicted_maps, target_maps, clouds;
  for (std::int64_t b = 0; b < B; ++b) {
    const auto K = camera.K[b];
    const auto offset = camera.offset[b];
    const auto points = back_project(depth_init[b][0], K, offset);
    const auto moved_pred = transform_points(T_pred[b], points);
    const auto moved_true = transform_points(T_true[b], points);
    predicted_maps.push_back(splat_depth(moved_pred, K, offset, H, W, settings.transformer));
    // The target is a constant: detach so no gradient is spent on it.
    target_maps.push_back(splat_depth(moved_true.detach(), K, offset, H, W, settings.transformer));
    const int max_points =
        settings.earth_movers ? settings.emd_max_points : settings.chamfer_max_points;
    const auto cloud = points_init.empty()
                           ? strided_subset(points, max_points)
                           : strided_subset(points_init.at(static_cast<std::size_t>(b)),
                                            max_points)
                                 .to(T_pred.scalar_type());
    const auto moved = transform_points(T_pred[b], cloud);
    const auto target = transform_points(T_true[b], cloud).detach();
    clouds.push_back(settings.earth_movers
                         ? earth_movers_distance(moved, target, settings.emd_blur_m)
                         : chamfer_distance(moved, target));
  }
  CalibNetLoss loss;
  const double unit = settings.photometric_depth_scale_m;
  loss.photometric =
      photometric_loss(torch::stack(predicted_maps) / unit, torch::stack(target_maps) / unit);
  loss.cloud = torch::stack(clouds).mean();
  loss.total = settings.alpha * loss.photometric + settings.beta * loss.cloud;
  return loss;
}

}  // namespace calibench::calibnet
