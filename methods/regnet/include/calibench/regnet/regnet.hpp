#pragma once
// RegNet (Schneider, Piewak, Stiller, Franke, Zoellner; IV 2017) on the shared learning layer
// (methods/learning). There is no official code; the layout follows the paper's Fig. 2.
//
// Network-in-Network (NiN) blocks: a k x k conv followed by two 1x1 convs, each conv followed
// by batch norm (ours, for training from scratch) and ReLU.
//   RGB stream:   NiN 96 11x11 s4 -> max-pool 3 s2 -> NiN 256 5x5 -> max-pool -> NiN 384 3x3
//   depth stream: the same with half the channels (48, 128, 192), trained from scratch,
//                 on the inverse-depth image projected with T_init
//   fusion: concat (576) -> NiN matching blocks 512 5x5 s2 and 512 3x3 s2
//   -> average-pool to 3 x 8 -> FC 512 -> FC 256 -> 7 = translation (3) + quaternion (4)
// (channel counts times the preset's scale). The prediction is the correction T_corr with
// T_est = T_corr * T_init (learning/net.hpp).
//
// Output: translation plus a unit quaternion rather than the paper's dual quaternion. The
// dual part of a dual quaternion is (1/2) t q, so a Euclidean loss on it mixes the rotation
// into the translation error and its weight has no unit. With (t, q) the loss weights are per
// metre^2 and per unit quaternion distance^2, translation is read off directly, and the output
// means the same as LCCNet's, so both share the ladder and the learned Method unchanged.
//
// The paper initialises the RGB stream from ImageNet NiN weights; none can be downloaded here,
// so both streams are trained from scratch.
//
// Ladder (paper): five networks at 20deg/1.5m, 10deg/1.0m, 5deg/0.5m, 2deg/0.2m, 1deg/0.1m
// (learning::default_ladder_ranges()), applied one after another.
#include <string>
#include <vector>

#include <torch/torch.h>
#include <yaml-cpp/yaml.h>

#include "calibench/learning/net.hpp"
#include "calibench/learning/preprocess.hpp"
#include "calibench/methods/method.hpp"
#include "calibench/regnet/loss.hpp"

namespace calibench::regnet {

/// Sizes of one preset. `paper`: 352 x 1216, the KITTI crop used by the RegNet
/// reimplementations of the published setup (CharlesQ9/Implementation-of-Regnet), full
/// channels; `small`: 176 x 608; `tiny` (tests, CPU training): 48 x 160, 1/8 channels.
struct RegNetConfig {
  std::string preset = "paper";
  int input_width = 1216, input_height = 352;
  double channel_scale = 1.0;  ///< every filter count and FC width is multiplied by this
  /// Throws ConfigError for a name other than paper, small, lean, tiny.
  static RegNetConfig preset_config(const std::string& preset);
  /// The input pipeline: centre crop to 1216 x 352, resize, inverse depth (1/m).
  learning::PreprocessSettings preprocess() const;
};

/// k x k conv (stride s, "same" padding) then two 1x1 convs, each followed by batch norm and
/// ReLU.
class NiNBlockImpl : public torch::nn::Module {
 public:
  NiNBlockImpl(int in_channels, int out_channels, int kernel, int stride);
  torch::Tensor forward(const torch::Tensor& x) { return block->forward(x); }
  torch::nn::Sequential block{nullptr};
};
TORCH_MODULE(NiNBlock);

class RegNetImpl : public learning::CalibrationNet {
 public:
  explicit RegNetImpl(RegNetConfig config, LossSettings loss = {});
  /// rgb [B, 3, H, W] normalised, lidar [B, 1, H, W] inverse depth (1/m, 0 = empty).
  learning::Prediction forward(const torch::Tensor& rgb, const torch::Tensor& lidar) override;
  /// Parts: "translation", "rotation" (loss.hpp).
  learning::LossTerms loss(const learning::Prediction& prediction,
                           const learning::LossTarget& target) override;
  std::string architecture() const override { return "regnet"; }
  std::string preset() const override { return config_.preset; }
  const RegNetConfig& config() const { return config_; }
  const LossSettings& loss_settings() const { return loss_settings_; }

  /// Every intermediate tensor of one forward pass, by layer name (for shape tests).
  std::vector<std::pair<std::string, torch::Tensor>> trace(const torch::Tensor& rgb,
                                                           const torch::Tensor& lidar);

  torch::nn::Sequential rgb{nullptr}, depth{nullptr}, matching{nullptr}, fc{nullptr};
  torch::nn::Linear output{nullptr};

 private:
  RegNetConfig config_;
  LossSettings loss_settings_;
};

/// The architecture settings `calibench train --config/--set` may change (every key optional,
/// each >= 0): translation_weight, rotation_weight (LossSettings). Strict: unknown keys and bad
/// values throw ConfigError. `resolved` (optional) receives every setting as JSON object text.
LossSettings loss_settings_from_yaml(const YAML::Node& options, std::string* resolved = nullptr);

/// Registers architecture "regnet" (ArchitectureRegistry) and method "regnet" (the learned
/// method: weights is a checkpoint or a ladder manifest).
void register_regnet_method(methods::MethodRegistry& registry);

}  // namespace calibench::regnet
