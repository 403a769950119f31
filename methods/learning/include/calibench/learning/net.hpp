#pragma once
// The interface every learned calibration network implements (LCCNet, RegNet, CalibNet).
//
// Correction convention (used by every learned method in calibench):
//   T_init = T_delta * T_gt            (core/decalibration.hpp, T_delta in the camera frame)
//   the network predicts T_corr = T_delta^-1 = T_gt * T_init^-1, so that
//   T_est = T_corr * T_init.
// T_corr is a camera-frame transform: it maps points that T_init took into the camera frame
// onto where T_gt would have put them. It is returned as a translation (metres) and a unit
// quaternion (w, x, y, z) of its rotation.
#include <map>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "calibench/core/transform.hpp"

namespace calibench::learning {

/// A batch of predicted corrections T_corr (see the file comment).
struct Prediction {
  torch::Tensor translation;  ///< [B, 3] metres, camera frame
  torch::Tensor rotation;     ///< [B, 4] unit quaternion (w, x, y, z)
  /// Architecture-specific extra outputs (for example CalibNet's so(3) vector).
  std::map<std::string, torch::Tensor> extras;
};

/// What a loss may need. Every tensor is on the network's device.
struct LossTarget {
  torch::Tensor translation;  ///< [B, 3] ground-truth correction translation, metres
  torch::Tensor rotation;     ///< [B, 4] ground-truth correction quaternion (w, x, y, z)
  /// Per sample [N_i, 3] float: the scan in the camera frame under T_init (T_init * p_lidar),
  /// subsampled (TrainingDataSettings::loss_points). T_corr applied to these gives T_est * p.
  std::vector<torch::Tensor> points;
  torch::Tensor lidar;     ///< [B, 1, H, W] the network's LiDAR input (projected with T_init)
  torch::Tensor lidar_gt;  ///< [B, 1, H, W] the same encoding projected with T_gt (optional)
  torch::Tensor camera;    ///< [B, 4] (fx, fy, cx, cy) at the network input resolution
};

/// A total loss and its named parts (detached copies for logging are taken by the trainer).
struct LossTerms {
  torch::Tensor total;
  std::map<std::string, torch::Tensor> parts;
};

/// A calibration network: (rgb, lidar image) batch -> correction prediction, plus its loss.
/// Implementations register their sub-modules with torch::nn::Module as usual, so
/// parameters(), to(device), train()/eval() and serialisation work on the whole network.
class CalibrationNet : public torch::nn::Module {
 public:
  ~CalibrationNet() override = default;
  /// rgb: [B, 3, H, W] normalised image; lidar: [B, 1, H, W] encoded depth (preprocess.hpp).
  virtual Prediction forward(const torch::Tensor& rgb, const torch::Tensor& lidar) = 0;
  virtual LossTerms loss(const Prediction& prediction, const LossTarget& target) = 0;
  /// Registry name ("lccnet") and size preset ("paper", "small", "tiny") it was built with.
  virtual std::string architecture() const = 0;
  virtual std::string preset() const = 0;
};

// ---- Quaternion and transform helpers shared by the losses and the trainer ----

/// Hamilton product of [B, 4] (w, x, y, z) quaternions.
torch::Tensor quaternion_multiply(const torch::Tensor& a, const torch::Tensor& b);
/// Conjugate (inverse of a unit quaternion), [B, 4].
torch::Tensor quaternion_conjugate(const torch::Tensor& q);
/// Angle between unit quaternions a and b, [B] radians, robust to the sign of q and
/// differentiable at zero (2 atan2(|vec(a^-1 b)|, |w(a^-1 b)|) with a small epsilon).
torch::Tensor quaternion_angle(const torch::Tensor& a, const torch::Tensor& b);
/// Rotation matrices [B, 3, 3] from unit quaternions [B, 4] (normalised first).
torch::Tensor quaternion_to_matrix(const torch::Tensor& q);
/// Apply (t, q) to points [N, 3]: R(q) p + t, for one sample (t: [3], q: [4]).
torch::Tensor transform_points(const torch::Tensor& translation, const torch::Tensor& rotation,
                               const torch::Tensor& points);
/// Mean over the batch of the mean distance between points moved by the prediction and by
/// the ground truth (LCCNet's L_P).
torch::Tensor point_distance_loss(const Prediction& prediction, const LossTarget& target);

/// SE3 <-> (translation [3], quaternion [4]) as double tensors on the CPU.
SE3 correction_to_se3(const torch::Tensor& translation, const torch::Tensor& rotation);
void se3_to_correction(const SE3& T, torch::Tensor& translation, torch::Tensor& rotation);

}  // namespace calibench::learning
