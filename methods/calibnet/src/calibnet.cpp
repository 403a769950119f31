#include "calibench/calibnet/calibnet.hpp"

#include <algorithm>
#include <cmath>

#include "calibench/calibnet/lie.hpp"
#include "calibench/core/error.hpp"

namespace calibench::calibnet {
namespace nn = torch::nn;

namespace {

int scaled(int channels, double scale) {
  return std::max(1, static_cast<int>(std::lround(channels * scale)));
}

// The aggregated features are pooled to this grid before the fully connected layer, so one
// FC size serves every input size (at `paper` the 1x2 conv leaves 3 x 9).
constexpr int kPoolHeight = 2;
constexpr int kPoolWidth = 4;

torch::Tensor intrinsics_matrix(const torch::Tensor& camera) {  // [B, 4] -> [B, 3, 3]
  const auto B = camera.size(0);
  auto K = torch::zeros({B, 3, 3}, camera.options());
  K.select(1, 0).select(1, 0).copy_(camera.select(1, 0));
  K.select(1, 1).select(1, 1).copy_(camera.select(1, 1));
  K.select(1, 0).select(1, 2).copy_(camera.select(1, 2));
  K.select(1, 1).select(1, 2).copy_(camera.select(1, 3));
  K.select(1, 2).select(1, 2).fill_(1.0);
  return K;
}

}  // namespace

CalibNetConfig CalibNetConfig::preset_config(const std::string& preset) {
  CalibNetConfig c;
  c.preset = preset;
  if (preset == "paper") return c;
  if (preset == "small") {
    c.input_width = 621;
    c.input_height = 188;
    return c;
  }
  if (preset == "lean") {  // small's input at 3/8 of the channels: CPU-sized, small enough to ship
    c.input_width = 621;
    c.input_height = 188;
    c.channel_scale = 0.375;
    c.fc_width = 256;
    return c;
  }
  if (preset == "tiny") {
    c.input_width = 160;
    c.input_height = 48;
    c.channel_scale = 0.125;
    c.fc_width = 64;
    return c;
  }
  throw ConfigError("calibnet: unknown preset '" + preset + "' (known: paper, small, lean, tiny)");
}

learning::PreprocessSettings CalibNetConfig::preprocess() const {
  learning::PreprocessSettings p;
  p.input_width = input_width;
  p.input_height = input_height;
  p.pad_width = 1242;  // KITTI's image as it is: resized, never padded
  p.pad_height = 375;
  p.depth_encoding = learning::DepthEncoding::kDepthOverScale;
  p.depth_scale_m = depth_scale_m;
  p.min_planar_distance_m = 0.0;  // CalibNet keeps every point in view
  return p;
}

torch::Tensor rotation_vector_to_quaternion(const torch::Tensor& phi) {
  const auto theta2 = (phi * phi).sum(1, true);
  const auto small = theta2 < 1e-8;
  const auto safe2 = torch::where(small, torch::ones_like(theta2), theta2);
  const auto theta = safe2.sqrt();
  // q = (cos(theta/2), sin(theta/2)/theta * phi); Taylor near zero.
  const auto w = torch::where(small, 1 - theta2 / 8, (theta / 2).cos());
  const auto s = torch::where(small, 0.5 - theta2 / 48, (theta / 2).sin() / theta);
  return torch::cat({w, s * phi}, 1);
}

CalibNetImpl::CalibNetImpl(CalibNetConfig config, LossSettings loss)
    : config_(std::move(config)), loss_settings_(loss) {
  const double s = config_.channel_scale;
  learning::ResNetOptions rgb_options;
  rgb_options.base_width = scaled(64, s);
  learning::ResNetOptions depth_options;
  depth_options.in_channels = 1;
  depth_options.base_width = scaled(32, s);  // every filter count halved
  rgb = register_module("rgb", learning::ResNetEncoder(rgb_options));
  depth = register_module("depth", learning::ResNetEncoder(depth_options));
  const int fused = rgb->out_channels() + depth->out_channels();  // 768 at full width
  const int agg = scaled(384, s);
  const auto conv = [](int in, int out, int stride) {
    return nn::Conv2d(nn::Conv2dOptions(in, out, 3).stride(stride).padding(1).bias(false));
  };
  aggregation = register_module(
      "aggregation", nn::Sequential(conv(fused, agg, 2), nn::BatchNorm2d(agg), nn::ReLU(),
                                    conv(agg, agg, 2), nn::BatchNorm2d(agg), nn::ReLU(),
                                    nn::Conv2d(nn::Conv2dOptions(agg, agg, {1, 2})), nn::ReLU(),
                                    nn::AdaptiveAvgPool2d(nn::AdaptiveAvgPool2dOptions(
                                        std::vector<int64_t>{kPoolHeight, kPoolWidth}))));
  fc = register_module("fc", nn::Linear(agg * kPoolHeight * kPoolWidth, config_.fc_width));
  fc_translation = register_module("fc_translation", nn::Linear(config_.fc_width, 3));
  fc_rotation = register_module("fc_rotation", nn::Linear(config_.fc_width, 3));
  // Start near the identity correction: small output weights, zero bias.
  torch::NoGradGuard no_grad;
  for (auto* head : {&fc_translation, &fc_rotation}) {
    (*head)->weight.mul_(0.01);
    (*head)->bias.zero_();
  }
}

std::vector<std::pair<std::string, torch::Tensor>> CalibNetImpl::trace(const torch::Tensor& rgb_in,
                                                                       const torch::Tensor& lidar) {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  // CalibNet max-pools the sparse depth image 5x5 first, so its branch sees denser input.
  const auto dense = torch::max_pool2d(lidar, {5, 5}, {1, 1}, {2, 2});
  out.emplace_back("depth_pooled", dense);
  out.emplace_back("rgb_features", rgb(rgb_in));
  out.emplace_back("depth_features", depth(dense));
  out.emplace_back("fused", torch::cat({out[1].second, out[2].second}, 1));
  out.emplace_back("aggregated", aggregation->forward(out.back().second));
  out.emplace_back("fc", torch::relu(fc(out.back().second.flatten(1))));
  out.emplace_back("translation", fc_translation(out.back().second));
  out.emplace_back("rotation_vector", fc_rotation(out[out.size() - 2].second));
  return out;
}

learning::Prediction CalibNetImpl::forward(const torch::Tensor& rgb_in,
                                           const torch::Tensor& lidar) {
  const auto dense = torch::max_pool2d(lidar, {5, 5}, {1, 1}, {2, 2});
  const auto fused = torch::cat({rgb(rgb_in), depth(dense)}, 1);
  const auto h = torch::relu(fc(aggregation->forward(fused).flatten(1)));
  learning::Prediction p;
  p.translation = fc_translation(h);
  const auto phi = fc_rotation(h);
  p.rotation = rotation_vector_to_quaternion(phi);
  p.extras["rotation_vector"] = phi;
  p.extras["transform"] = make_transform(phi, p.translation);
  return p;
}

learning::LossTerms CalibNetImpl::loss(const learning::Prediction& prediction,
                                       const learning::LossTarget& target) {
  const auto B = target.lidar.size(0);
  TensorCamera camera;
  camera.K = intrinsics_matrix(target.camera.to(target.lidar.scalar_type()));
  // LossTarget carries no baseline offset: the points are treated as seen from the camera
  // centre. Predicted and target maps are built the same way, so the loss still vanishes
  // exactly at the true correction (see the README).
  camera.offset = torch::zeros({B, 3}, target.lidar.options());
  const auto to_transform = [](const torch::Tensor& t, const torch::Tensor& q) {
    return assemble_transform(learning::quaternion_to_matrix(q), t);
  };
  // extras["transform"] is the exp-map output itself; a bare Prediction goes through its
  // quaternion.
  const auto T_pred = prediction.extras.count("transform")
                          ? prediction.extras.at("transform")
                          : to_transform(prediction.translation, prediction.rotation);
  const auto T_true = to_transform(target.translation, target.rotation).detach();
  const auto depth_init = target.lidar * config_.depth_scale_m;
  const auto l = calibnet_loss(depth_init, camera, T_pred, T_true, loss_settings_, target.points);
  learning::LossTerms terms;
  terms.total = l.total;
  terms.parts["photometric"] = l.photometric;
  terms.parts[loss_settings_.earth_movers ? "emd" : "chamfer"] = l.cloud;
  return terms;
}

void CalibNetImpl::freeze_rgb(bool frozen) {
  for (auto& p : rgb->parameters()) p.set_requires_grad(!frozen);
}

}  // namespace calibench::calibnet
