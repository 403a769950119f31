#include "calibench/lccnet/lccnet.hpp"

#include <fmt/format.h>

#include "calibench/core/error.hpp"

namespace calibench::lccnet {

namespace nn = torch::nn;
using learning::LossTarget;
using learning::LossTerms;
using learning::Prediction;

LCCNetConfig LCCNetConfig::preset_config(const std::string& preset) {
  LCCNetConfig c;
  c.preset = preset;
  if (preset == "paper") return c;
  if (preset == "small") {
    c.input_width = 256;
    c.input_height = 128;
    c.resnet_width = 32;
    c.aggregation = {64, 64, 48, 32, 16};
    c.fc_width = 256;
    c.head_width = 128;
    return c;
  }
  if (preset == "lean" || preset == "lean-unpooled") {
    // For CPU training and inference, and small enough to ship (methods/lccnet/README.md,
    // "Reference weights"): small's input, a quarter of its ResNet width, and (`lean`) the
    // cost volume average-pooled from 4 x 8 to 2 x 4 before fc1, which at `small` holds 30% of
    // the parameters. `lean-unpooled` keeps the 4 x 8 grid: fc1 then sees where in the image
    // the misalignment is, which the translation needs (README), for 3.7 MB more in fp16.
    c.input_width = 256;
    c.input_height = 128;
    c.resnet_width = 16;
    c.aggregation = {64, 64, 48, 32, 16};
    c.fc_width = 256;
    c.head_width = 128;
    if (preset == "lean") {
      c.fc_pool_height = 2;
      c.fc_pool_width = 4;
    }
    return c;
  }
  if (preset == "tiny") {
    c.input_width = 128;
    c.input_height = 64;
    c.resnet_width = 8;
    c.aggregation = {16, 16, 12, 8, 4};
    c.fc_width = 32;
    c.head_width = 16;
    return c;
  }
  throw ConfigError("lccnet: unknown preset '" + preset +
                    "': presets are paper, small, lean, lean-unpooled, tiny");
}

torch::Tensor correlation(const torch::Tensor& f1, const torch::Tensor& f2, int md) {
  if (f1.sizes() != f2.sizes() || f1.dim() != 4) {
    throw Error("correlation: expected two [B, C, H, W] tensors of the same shape");
  }
  const std::int64_t H = f1.size(2), W = f1.size(3);
  const auto padded = torch::constant_pad_nd(f2, {md, md, md, md}, 0.0);
  std::vector<torch::Tensor> out;
  out.reserve(static_cast<std::size_t>((2 * md + 1) * (2 * md + 1)));
  for (int dy = -md; dy <= md; ++dy) {
    for (int dx = -md; dx <= md; ++dx) {
      const auto shifted = padded.narrow(2, md + dy, H).narrow(3, md + dx, W);
      out.push_back((f1 * shifted).mean(1));
    }
  }
  return torch::stack(out, 1);
}

namespace {

/// Size after ResNet's five stride-2 stages (conv1, max pool, layer2..4): ceil halvings.
std::int64_t feature_size(std::int64_t n) {
  for (int k = 0; k < 5; ++k) n = (n + 1) / 2;
  return n;
}

}  // namespace

LCCNetImpl::LCCNetImpl(LCCNetConfig config, LCCNetLossSettings loss)
    : config_(std::move(config)), loss_settings_(loss) {
  // As the authors' models/LCCNet.py: the RGB encoder is torchvision's ResNet-18 applied to
  // (x - 0.45) / 0.225 of its (ImageNet-normalised) input; the LiDAR branch is a biased 7x7
  // stem without batch norm, LeakyReLU(0.1), then the same ReLU basic blocks.
  learning::ResNetOptions rgb_options;
  rgb_options.in_channels = 3;
  rgb_options.base_width = config_.resnet_width;
  rgb_options.input_shift = 0.45;
  rgb_options.input_scale = 0.225;
  learning::ResNetOptions lidar_options;
  lidar_options.in_channels = 1;
  lidar_options.base_width = config_.resnet_width;
  lidar_options.stem_bias = true;
  lidar_options.stem_batch_norm = false;
  lidar_options.stem_leaky_slope = 0.1;
  rgb = register_module("rgb", learning::ResNetEncoder(rgb_options));
  lidar = register_module("lidar", learning::ResNetEncoder(lidar_options));

  const int md = config_.max_displacement;
  int channels = (2 * md + 1) * (2 * md + 1);
  for (std::size_t k = 0; k < config_.aggregation.size(); ++k) {
    const int out = config_.aggregation[k];
    aggregation.push_back(register_module(
        fmt::format("aggregation{}", k),
        nn::Conv2d(nn::Conv2dOptions(channels, out, 3).stride(1).padding(1).bias(true))));
    channels += out;
  }
  const bool pooled = config_.fc_pool_height > 0 && config_.fc_pool_width > 0;
  const std::int64_t fc_in =
      pooled ? std::int64_t{channels} * config_.fc_pool_height * config_.fc_pool_width
             : channels * feature_size(config_.input_height) * feature_size(config_.input_width);
  fc1 = register_module("fc1", nn::Linear(fc_in, config_.fc_width));
  fc_translation1 =
      register_module("fc_translation1", nn::Linear(config_.fc_width, config_.head_width));
  fc_rotation1 = register_module("fc_rotation1", nn::Linear(config_.fc_width, config_.head_width));
  fc_translation2 = register_module("fc_translation2", nn::Linear(config_.head_width, 3));
  fc_rotation2 = register_module("fc_rotation2", nn::Linear(config_.head_width, 4));
  dropout = register_module("dropout", nn::Dropout(config_.dropout));

  // Start at the identity correction: small output weights, quaternion bias (1, 0, 0, 0).
  torch::NoGradGuard no_grad;
  fc_translation2->weight.mul_(0.01);
  fc_translation2->bias.zero_();
  fc_rotation2->weight.mul_(0.01);
  fc_rotation2->bias.copy_(torch::tensor({1.0f, 0.0f, 0.0f, 0.0f}));
}

std::vector<std::pair<std::string, torch::Tensor>> LCCNetImpl::trace(
    const torch::Tensor& rgb_in, const torch::Tensor& lidar_in) {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  const char* names[] = {"conv1", "layer1", "layer2", "layer3", "layer4"};
  const auto f_rgb = rgb->features(rgb_in);
  const auto f_lidar = lidar->features(lidar_in);
  for (int k = 0; k < 5; ++k) out.emplace_back(std::string("rgb.") + names[k], f_rgb[k]);
  for (int k = 0; k < 5; ++k) out.emplace_back(std::string("lidar.") + names[k], f_lidar[k]);
  auto x = torch::leaky_relu(correlation(f_rgb[4], f_lidar[4], config_.max_displacement), 0.1);
  out.emplace_back("correlation", x);
  for (std::size_t k = 0; k < aggregation.size(); ++k) {
    x = torch::cat({torch::leaky_relu(aggregation[k]->forward(x), 0.1), x}, 1);
    out.emplace_back(fmt::format("aggregation{}", k), x);
  }
  x = dropout(pool_for_fc(x).flatten(1));
  out.emplace_back("flatten", x);
  x = torch::leaky_relu(fc1(x), 0.1);
  out.emplace_back("fc1", x);
  const Prediction p = heads(x);
  out.emplace_back("translation", p.translation);
  out.emplace_back("rotation", p.rotation);
  return out;
}

torch::Tensor LCCNetImpl::pool_for_fc(const torch::Tensor& x) const {
  if (config_.fc_pool_height <= 0 || config_.fc_pool_width <= 0) return x;
  return torch::adaptive_avg_pool2d(x, {config_.fc_pool_height, config_.fc_pool_width});
}

Prediction LCCNetImpl::heads(const torch::Tensor& x) {
  Prediction p;
  p.translation = fc_translation2(torch::leaky_relu(fc_translation1(x), 0.1));
  const auto q = fc_rotation2(torch::leaky_relu(fc_rotation1(x), 0.1));
  p.rotation = q / q.norm(2, 1, true).clamp_min(1e-12);
  if (config_.official_io) {
    // The public code's (t, q) is M = [R(q) | t], and it moves the points by M^-1
    // (rotate_forward in its utils.py): T_corr = M^-1 = [R^T | -R^T t].
    p.rotation = learning::quaternion_conjugate(p.rotation);
    const auto R_t = learning::quaternion_to_matrix(p.rotation);  // R(q)^T
    p.translation = -torch::bmm(R_t, p.translation.unsqueeze(2)).squeeze(2);
  }
  return p;
}

Prediction LCCNetImpl::forward(const torch::Tensor& rgb_in, const torch::Tensor& lidar_in) {
  const auto f_rgb = rgb->forward(rgb_in);
  const auto f_lidar = lidar->forward(lidar_in);
  auto x = torch::leaky_relu(correlation(f_rgb, f_lidar, config_.max_displacement), 0.1);
  for (auto& conv : aggregation) x = torch::cat({torch::leaky_relu(conv->forward(x), 0.1), x}, 1);
  x = dropout(pool_for_fc(x).flatten(1));
  return heads(torch::leaky_relu(fc1(x), 0.1));
}

LossTerms LCCNetImpl::loss(const Prediction& prediction, const LossTarget& target) {
  // L = lambda_T (2.0 SmoothL1(t) + angle(q)) + lambda_P mean |T_pred p - T_gt p|.
  const auto& s = loss_settings_;
  const auto translation =
      torch::smooth_l1_loss(prediction.translation, target.translation, at::Reduction::None)
          .sum(1)
          .mean();
  const auto rotation = learning::quaternion_angle(prediction.rotation, target.rotation).mean();
  const auto points = learning::point_distance_loss(prediction, target);
  LossTerms terms;
  terms.total = s.lambda_T * (s.translation_weight * translation + s.rotation_weight * rotation) +
                s.lambda_P * points;
  terms.parts = {{"translation", translation}, {"rotation", rotation}, {"point", points}};
  return terms;
}

}  // namespace calibench::lccnet
