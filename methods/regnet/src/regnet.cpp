#include "calibench/regnet/regnet.hpp"

#include <algorithm>
#include <cmath>

#include "calibench/core/error.hpp"

namespace calibench::regnet {
namespace nn = torch::nn;

namespace {

int scaled(int channels, double scale) {
  return std::max(1, static_cast<int>(std::lround(channels * scale)));
}

nn::MaxPool2d pool() {
  return nn::MaxPool2d(nn::MaxPool2dOptions(3).stride(2).padding(1));
}

nn::Sequential stream(int in_channels, int c1, int c2, int c3) {
  return nn::Sequential(NiNBlock(in_channels, c1, 11, 4), pool(), NiNBlock(c1, c2, 5, 1), pool(),
                        NiNBlock(c2, c3, 3, 1));
}

// The matched features are pooled to this grid before the fully connected layers, so one FC
// size serves every input size (at `paper` the matching blocks leave 6 x 19).
constexpr int kPoolHeight = 3;
constexpr int kPoolWidth = 8;

}  // namespace

RegNetConfig RegNetConfig::preset_config(const std::string& preset) {
  RegNetConfig c;
  c.preset = preset;
  if (preset == "paper") return c;
  if (preset == "small") {
    c.input_width = 608;
    c.input_height = 176;
    return c;
  }
  if (preset == "lean") {  // small's input at 3/8 of the channels: CPU-sized, small enough to ship
    c.input_width = 608;
    c.input_height = 176;
    c.channel_scale = 0.375;
    return c;
  }
  if (preset == "tiny") {
    c.input_width = 160;
    c.input_height = 48;
    c.channel_scale = 0.125;
    return c;
  }
  throw ConfigError("regnet: unknown preset '" + preset + "' (known: paper, small, lean, tiny)");
}

learning::PreprocessSettings RegNetConfig::preprocess() const {
  learning::PreprocessSettings p;
  p.input_width = input_width;
  p.input_height = input_height;
  p.pad_width = 1216;  // centre crop of KITTI's 1242 x 375
  p.pad_height = 352;
  p.depth_encoding = learning::DepthEncoding::kInverseDepth;
  p.min_planar_distance_m = 0.0;  // RegNet keeps every point in view
  return p;
}

NiNBlockImpl::NiNBlockImpl(int in_channels, int out_channels, int kernel, int stride) {
  // conv -> batch norm -> ReLU, three times (k x k, 1x1, 1x1). The batch norms are ours: the
  // 2017 NiN had none, but without its ImageNet initialisation the plain 15-layer ReLU stack
  // barely moves in a CPU-sized training budget.
  block = nn::Sequential();
  const auto unit = [this](int in, int out, int k, int s) {
    block->push_back(
        nn::Conv2d(nn::Conv2dOptions(in, out, k).stride(s).padding(k / 2).bias(false)));
    block->push_back(nn::BatchNorm2d(out));
    block->push_back(nn::ReLU());
  };
  unit(in_channels, out_channels, kernel, stride);
  unit(out_channels, out_channels, 1, 1);
  unit(out_channels, out_channels, 1, 1);
  register_module("block", block);
}

RegNetImpl::RegNetImpl(RegNetConfig config, LossSettings loss)
    : config_(std::move(config)), loss_settings_(loss) {
  const double s = config_.channel_scale;
  const int r3 = scaled(384, s), d3 = scaled(192, s);
  rgb = register_module("rgb", stream(3, scaled(96, s), scaled(256, s), r3));
  depth = register_module("depth", stream(1, scaled(48, s), scaled(128, s), d3));  // half
  const int m = scaled(512, s);
  matching = register_module("matching",
                             nn::Sequential(NiNBlock(r3 + d3, m, 5, 2), NiNBlock(m, m, 3, 2),
                                            nn::AdaptiveAvgPool2d(nn::AdaptiveAvgPool2dOptions(
                                                std::vector<int64_t>{kPoolHeight, kPoolWidth}))));
  const int f1 = scaled(512, s), f2 = scaled(256, s);
  fc = register_module("fc", nn::Sequential(nn::Linear(m * kPoolHeight * kPoolWidth, f1),
                                            nn::ReLU(), nn::Linear(f1, f2), nn::ReLU()));
  output = register_module("output", nn::Linear(f2, 7));
  // Start at the identity correction: small output weights, quaternion bias (1, 0, 0, 0).
  torch::NoGradGuard no_grad;
  output->weight.mul_(0.01);
  output->bias.zero_();
  output->bias[3].fill_(1.0);
}

std::vector<std::pair<std::string, torch::Tensor>> RegNetImpl::trace(const torch::Tensor& rgb_in,
                                                                     const torch::Tensor& lidar) {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  out.emplace_back("rgb_features", rgb->forward(rgb_in));
  out.emplace_back("depth_features", depth->forward(lidar));
  out.emplace_back("fused", torch::cat({out[0].second, out[1].second}, 1));
  out.emplace_back("matched", matching->forward(out.back().second));
  out.emplace_back("fc", fc->forward(out.back().second.flatten(1)));
  out.emplace_back("output", output(out.back().second));
  return out;
}

learning::Prediction RegNetImpl::forward(const torch::Tensor& rgb_in, const torch::Tensor& lidar) {
  const auto fused = torch::cat({rgb->forward(rgb_in), depth->forward(lidar)}, 1);
  const auto y = output(fc->forward(matching->forward(fused).flatten(1)));
  learning::Prediction p;
  p.translation = y.narrow(1, 0, 3);
  const auto q = y.narrow(1, 3, 4);
  p.rotation = q / q.norm(2, 1, true).clamp_min(1e-12);
  return p;
}

learning::LossTerms RegNetImpl::loss(const learning::Prediction& prediction,
                                     const learning::LossTarget& target) {
  const auto l = regnet_loss(prediction.translation, prediction.rotation, target.translation,
                             target.rotation, loss_settings_);
  learning::LossTerms terms;
  terms.total = l.total;
  terms.parts["translation"] = l.translation;
  terms.parts["rotation"] = l.rotation;
  return terms;
}

}  // namespace calibench::regnet
