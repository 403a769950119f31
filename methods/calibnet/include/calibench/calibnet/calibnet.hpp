#pragma once
// CalibNet (Iyer, Ram, Murthy, Krishna; IROS 2018; epiception/CalibNet) on the shared learning
// layer (methods/learning).
//
//   rgb [B,3,H,W]   -> ResNet-18                                       -> [B, 512 s, H/32, W/32]
//   depth [B,1,H,W] -> 5x5 max-pool (stride 1) -> ResNet-18, every filter halved
//                                                                      -> [B, 256 s, H/32, W/32]
//   concat (768 s) -> 3x3 conv 384 s stride 2 -> 3x3 conv 384 s stride 2 -> 1x2 conv 384 s
//   -> average-pool to 2 x 4 -> FC -> translation (3) and so(3) rotation vector (3)
//   T_corr = make_transform(exp(phi), t)          (s: the preset's channel scale)
// The prediction is the correction T_corr with T_est = T_corr * T_init (learning/net.hpp).
//
// The paper starts the RGB branch from ImageNet weights and freezes it. The RGB encoder
// uses torchvision's names, so an ImageNet ResNet-18 loads into it (Architecture::
// load_rgb_pretrained); without one it trains from scratch. `freeze_rgb` stops its gradients.
//
// Loss (losses.hpp): alpha * photometric depth loss + beta * Chamfer distance, alpha = beta =
// 1 as in the original TensorFlow code.
//
// Iterative refinement: the method's `iterations` setting runs the network again on the
// depth map re-projected with the corrected extrinsic, that many times (and a ladder
// manifest chains networks trained on shrinking ranges).
#include <string>
#include <vector>

#include <torch/torch.h>
#include <yaml-cpp/yaml.h>

#include "calibench/calibnet/losses.hpp"
#include "calibench/learning/learned_method.hpp"
#include "calibench/learning/net.hpp"
#include "calibench/learning/preprocess.hpp"
#include "calibench/learning/resnet.hpp"
#include "calibench/methods/method.hpp"

namespace calibench::calibnet {

/// Sizes of one preset. `paper` is CalibNet's KITTI input, 375 x 1242 (the image as it is),
/// at full width; `small` halves the image; `tiny` (tests, CPU training) is 48 x 160 with an
/// eighth of the channels.
struct CalibNetConfig {
  std::string preset = "paper";
  int input_width = 1242, input_height = 375;
  double channel_scale = 1.0;  ///< every filter count is multiplied by this
  int fc_width = 512;          ///< the fully connected layer before the two heads
  /// Depth input: z / depth_scale_m (the transformer decodes it back to metres).
  double depth_scale_m = 80.0;
  /// Throws ConfigError for a name other than paper, small, lean, tiny.
  static CalibNetConfig preset_config(const std::string& preset);
  /// The input pipeline of this preset (no padding: the image is resized as a whole).
  learning::PreprocessSettings preprocess() const;
};

class CalibNetImpl : public learning::CalibrationNet {
 public:
  explicit CalibNetImpl(CalibNetConfig config, LossSettings loss = {});
  /// Prediction::extras["rotation_vector"] holds the so(3) output, extras["transform"] the
  /// [B, 4, 4] T_corr.
  learning::Prediction forward(const torch::Tensor& rgb, const torch::Tensor& lidar) override;
  /// Parts: "photometric" and "chamfer" (or "emd" with earth_movers). Uses target.lidar (the input depth map), target.camera
  /// and target.points.
  learning::LossTerms loss(const learning::Prediction& prediction,
                           const learning::LossTarget& target) override;
  std::string architecture() const override { return "calibnet"; }
  std::string preset() const override { return config_.preset; }
  const CalibNetConfig& config() const { return config_; }
  const LossSettings& loss_settings() const { return loss_settings_; }
  /// Stop (or restart) gradients into the RGB branch, as the paper does with pretrained weights.
  void freeze_rgb(bool frozen);

  /// Every intermediate tensor of one forward pass, by layer name (for shape tests).
  std::vector<std::pair<std::string, torch::Tensor>> trace(const torch::Tensor& rgb,
                                                           const torch::Tensor& lidar);

  learning::ResNetEncoder rgb{nullptr};
  learning::ResNetEncoder depth{nullptr};
  torch::nn::Sequential aggregation{nullptr};
  torch::nn::Linear fc{nullptr}, fc_translation{nullptr}, fc_rotation{nullptr};

 private:
  CalibNetConfig config_;
  LossSettings loss_settings_;
};

/// Quaternions (w, x, y, z) [B, 4] of rotation vectors [B, 3], differentiable (Taylor near 0).
torch::Tensor rotation_vector_to_quaternion(const torch::Tensor& phi);

/// CalibNet as a calibration method: the learned method (weights: a checkpoint or a ladder
/// manifest; preset, device, threads, min_lidar_pixels) plus
///   iterations: 1   # passes of the whole network (or ladder), each on the depth map
///                   # re-projected with the previous pass's estimate
class CalibNetMethod : public methods::Method {
 public:
  CalibNetMethod(learning::LearnedMethodSettings settings, int iterations);
  static std::unique_ptr<CalibNetMethod> from_yaml(const YAML::Node& config);
  std::string name() const override { return "calibnet"; }
  YAML::Node settings() const override;
  methods::Estimate estimate(const Frame& frame, const SE3& T_init,
                             const methods::Context& context) override;

 private:
  learning::LearnedMethodSettings settings_;
  int iterations_;
  std::shared_ptr<learning::Estimator> estimator_;
};

/// The architecture settings `calibench train --config/--set` may change (every key optional):
/// alpha, beta (>= 0), chamfer_max_points (>= 1), photometric_depth_scale_m (> 0),
/// min_depth_m (the transformer's near plane, > 0), earth_movers (bool), emd_max_points (>= 1),
/// emd_blur_m (> 0) (LossSettings). Strict: unknown keys and
/// bad values throw ConfigError. `resolved` (optional) receives every setting as JSON text.
LossSettings loss_settings_from_yaml(const YAML::Node& options, std::string* resolved = nullptr);

/// Registers architecture "calibnet" (ArchitectureRegistry) and method "calibnet".
void register_calibnet_method(methods::MethodRegistry& registry);

}  // namespace calibench::calibnet
