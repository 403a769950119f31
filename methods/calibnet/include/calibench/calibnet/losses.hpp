#pragma once
// CalibNet's training losses (Iyer et al. 2018, Sec. III-D):
//   L = alpha * L_photo + beta * L_cloud
// L_photo: dense L2 between the depth map moved by the predicted correction and the depth map
// moved by the true one. L_cloud: a distance between the point clouds moved by the predicted
// and by the true correction, Chamfer's or the Earth Mover's ("Chamfer or Earth Mover's", the
// paper says). All are differentiable in the predicted transform.
#include <cstdint>
#include <vector>

#include <torch/torch.h>

#include "calibench/calibnet/spatial_transformer.hpp"

namespace calibench::calibnet {

struct LossSettings {
  /// Weight of the photometric (depth-map) loss. The original TensorFlow code
  /// (epiception/CalibNet) uses 1; so do we.
  double alpha = 1.0;
  /// Weight of the Chamfer loss. The original TensorFlow code uses 1 (gitouni/CalibNet_pytorch
  /// uses 0.3); we keep the original's value.
  double beta = 1.0;
  /// Chamfer is O(N M): at most this many points per sample enter it (an evenly strided
  /// subset, so the loss is deterministic).
  int chamfer_max_points = 1024;
  /// The photometric loss compares depth / this (metres): 80 m, the network's own input
  /// encoding, so both terms are of similar size (in metres^2 the dense term would swamp the
  /// Chamfer term by about 10^3).
  double photometric_depth_scale_m = 80.0;
  /// The cloud term: false, Chamfer (the original code's); true, the Earth Mover's distance,
  /// the paper's other choice. Chamfer matches each point to its nearest neighbour, so a cloud
  /// slid along its own surfaces (a street moved along the street) costs almost nothing and
  /// translation gets little gradient; the Earth Mover's distance of a cloud and its translate
  /// by t is exactly |t|^2 (tests/calibnet), so translation is seen in full.
  bool earth_movers = false;
  /// The Earth Mover's term is solved per sample on at most this many points (strided).
  int emd_max_points = 256;
  /// Its entropic blur in metres (Sinkhorn's epsilon is its square): the transport plan is
  /// exact up to distances of about this size.
  double emd_blur_m = 0.05;
  SpatialTransformerSettings transformer;
};

/// Mean squared difference over all pixels of two depth maps [B, 1, H, W].
torch::Tensor photometric_loss(const torch::Tensor& predicted, const torch::Tensor& target);

/// Symmetric Chamfer distance between clouds a [N, 3] and b [M, 3]: mean over a of the squared
/// distance to the nearest point of b, plus the same from b to a (metres^2).
torch::Tensor chamfer_distance(const torch::Tensor& a, const torch::Tensor& b);

/// Earth Mover's distance between clouds a [N, 3] and b [M, 3] of equal total mass (uniform
/// weights): the least mean squared distance (metres^2) over transport plans, here the
/// entropic optimum found by log-domain Sinkhorn iterations with blur annealed from the
/// clouds' extent down to `blur_m`. The plan is solved without gradient and the cost
/// differentiated through it (the envelope theorem), so the gradient is that of the
/// transport cost at the optimal plan.
torch::Tensor earth_movers_distance(const torch::Tensor& a, const torch::Tensor& b,
                                    double blur_m = 0.05);

struct CalibNetLoss {
  /// `cloud` is the Chamfer or the Earth Mover's term, as LossSettings::earth_movers says.
  torch::Tensor total, photometric, cloud;
};

/// The full loss for a batch. depth_init [B, 1, H, W] is the input depth map (metres) made with
/// T_init; T_pred and T_true [B, 4, 4] are predicted and true corrections (T_gt = T_corr T_init).
/// The photometric target is the input map moved by T_true through the same transformer, so
/// both maps share the splat's footprint and the loss is exactly zero at T_pred = T_true.
/// The cloud term compares clouds moved by T_pred and T_true: `points` [N_b, 3] (the scan in
/// the camera frame under T_init, one per sample) when given, else the back-projected map.
CalibNetLoss calibnet_loss(const torch::Tensor& depth_init, const TensorCamera& camera,
                           const torch::Tensor& T_pred, const torch::Tensor& T_true,
                           const LossSettings& settings = {},
                           const std::vector<torch::Tensor>& points = {});

}  // namespace calibench::calibnet
