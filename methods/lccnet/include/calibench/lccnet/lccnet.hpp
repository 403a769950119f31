#pragma once
// LCCNet (Lv et al., CVPR Workshops 2021; IIPCVLAB/LCCNet) on the shared learning layer.
//
// rgb [B,3,H,W] -> (x - 0.45) / 0.225 -> ResNet-18 (ReLU)  -> f_rgb   [B,C,H/32,W/32]
// lidar [B,1,H,W] -> conv 7x7 (bias, no BN), LeakyReLU(0.1), max pool, ReLU basic blocks
//                                                            -> f_lidar [B,C,H/32,W/32]
// correlation(f_rgb, f_lidar), max displacement 4 -> [B,81,h,w], LeakyReLU(0.1)
// dense aggregation: x = cat(conv_k(x), x) for widths 128/128/96/64/32 (3x3, LeakyReLU(0.1))
// flatten -> FC 512 -> {FC 256 -> 3 translation, FC 256 -> 4 quaternion (normalised)}
// The prediction is the correction T_corr with T_est = T_corr * T_init (learning/net.hpp).
#include <string>
#include <vector>

#include <torch/torch.h>
#include <yaml-cpp/yaml.h>

#include "calibench/learning/net.hpp"
#include "calibench/learning/pretrained.hpp"
#include "calibench/learning/resnet.hpp"
#include "calibench/methods/method.hpp"

namespace calibench::lccnet {

/// Sizes of one preset. `paper` is the published network at 256 x 512.
struct LCCNetConfig {
  std::string preset = "paper";
  int input_width = 512, input_height = 256;
  int resnet_width = 64;                                  ///< conv1/layer1 channels (ResNet-18: 64)
  int max_displacement = 4;                               ///< correlation: (2 md + 1)^2 channels
  std::vector<int> aggregation = {128, 128, 96, 64, 32};  ///< dense conv widths
  int fc_width = 512;
  int head_width = 256;
  /// Average-pool the aggregated cost volume to this grid before fc1 (0 = no pooling).
  int fc_pool_height = 0, fc_pool_width = 0;
  double dropout = 0.0;
  /// The public code's input pipeline and output convention, for its published weights
  /// (calibench import-weights): the inputs of PreprocessSettings::official_lccnet_pipeline,
  /// and heads that give M = [R(q) | t] with T_corr = M^-1.
  bool official_io = false;
  /// "paper", "small" (128 x 256 input, half widths), "lean" (small's input, quarter widths,
  /// pooled before fc1), "lean-unpooled" (lean without that pooling) or "tiny" (64 x 128, 1/8
  /// widths).
  /// Throws ConfigError for another name.
  static LCCNetConfig preset_config(const std::string& preset);
};

/// LCCNet's loss weights (public code: 0.5 and 0.5; translation weight 2.0 inside L_T).
struct LCCNetLossSettings {
  double lambda_T = 0.5;
  double lambda_P = 0.5;
  double translation_weight = 2.0;
  double rotation_weight = 1.0;
};

/// The architecture settings `calibench train --config/--set` may change (every key optional):
///   lambda_T, lambda_P, translation_weight, rotation_weight   (LCCNetLossSettings, >= 0)
///   dropout                                                    (before fc1, in [0, 1))
///   official_io                     (bool: the public code's input pipeline and output)
struct LCCNetOptions {
  LCCNetLossSettings loss;
  double dropout = 0.0;
  bool official_io = false;
  /// Strict (unknown keys, bad types and negative weights throw ConfigError). `resolved`
  /// (optional) receives every setting as JSON object text.
  static LCCNetOptions from_yaml(const YAML::Node& options, std::string* resolved = nullptr);
};

/// PWC-Net style correlation in plain tensor operations: for each displacement (dy, dx) in
/// [-md, md]^2, ordered dy-major, the channel mean of f1(y, x) * f2(y + dy, x + dx), with f2
/// zero-padded. f1, f2: [B, C, H, W] -> [B, (2 md + 1)^2, H, W].
torch::Tensor correlation(const torch::Tensor& f1, const torch::Tensor& f2, int max_displacement);

class LCCNetImpl : public learning::CalibrationNet {
 public:
  explicit LCCNetImpl(LCCNetConfig config, LCCNetLossSettings loss = {});
  learning::Prediction forward(const torch::Tensor& rgb, const torch::Tensor& lidar) override;
  /// fc1's output -> the two heads (with official_io, converted to T_corr).
  learning::Prediction heads(const torch::Tensor& fc1_out);
  /// The aggregated features as fc1 sees them (pooled at `lean`).
  torch::Tensor pool_for_fc(const torch::Tensor& x) const;
  learning::LossTerms loss(const learning::Prediction& prediction,
                           const learning::LossTarget& target) override;
  std::string architecture() const override { return "lccnet"; }
  std::string preset() const override { return config_.preset; }
  const LCCNetConfig& config() const { return config_; }
  const LCCNetLossSettings& loss_settings() const { return loss_settings_; }

  /// Every intermediate tensor of one forward pass, by layer name (for shape tests).
  std::vector<std::pair<std::string, torch::Tensor>> trace(const torch::Tensor& rgb,
                                                           const torch::Tensor& lidar);

  learning::ResNetEncoder rgb{nullptr};
  learning::ResNetEncoder lidar{nullptr};
  std::vector<torch::nn::Conv2d> aggregation;
  torch::nn::Linear fc1{nullptr}, fc_translation1{nullptr}, fc_rotation1{nullptr};
  torch::nn::Linear fc_translation2{nullptr}, fc_rotation2{nullptr};
  torch::nn::Dropout dropout{nullptr};

 private:
  LCCNetConfig config_;
  LCCNetLossSettings loss_settings_;
};

/// Key map from the official LCCNet checkpoint (models/LCCNet.py: net_encoder.encoder.*,
/// conv1_lidar, layerN_lidar.*, conv6_K.0.*, fc1, fc1_trasl, fc1_rot, fc2_trasl, fc2_rot;
/// `module.` stripped) onto LCCNetImpl's names. Keys of modules its forward pass never uses
/// at use_feat_from = 1 (conv1_rgb, layerN_rgb.*, the ImageNet fc, conv5_* ...) map to nullopt.
learning::KeyMap official_key_map();

/// Registers architecture "lccnet" (ArchitectureRegistry) and method "lccnet".
void register_lccnet_method(methods::MethodRegistry& registry);

}  // namespace calibench::lccnet
