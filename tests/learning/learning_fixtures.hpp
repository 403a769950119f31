#pragma once
// Helpers shared by the learning layer's test files (one executable, test_learning): a fresh
// folder per name, and two small test architectures, "test-net" (a few convs, trainable) and
// "const-test" (a constant correction, for ladders), registered once.
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <memory>
#include <string>
#include <utility>

#include <torch/torch.h>

#include "calibench/core/io_util.hpp"
#include "calibench/learning/learning.hpp"

namespace calibench::learning {

inline fs::path temp_dir(const std::string& name) {
  static std::atomic<int> counter{0};
  const fs::path dir =
      fs::temp_directory_path() / ("calibench_learning_" + name + "_" + std::to_string(::getpid()) +
                                   "_" + std::to_string(counter++));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

inline LossTerms simple_loss(const Prediction& p, const LossTarget& t) {
  LossTerms terms;
  const auto tr =
      torch::smooth_l1_loss(p.translation, t.translation, at::Reduction::None).sum(1).mean();
  const auto rot = quaternion_angle(p.rotation, t.rotation).mean();
  const auto pts = point_distance_loss(p, t);
  terms.total = tr + rot + pts;
  terms.parts = {{"translation", tr}, {"rotation", rot}, {"point", pts}};
  return terms;
}

/// A small trainable network: convs on the LiDAR image and the RGB image, pooled, to 6 numbers.
class TestNet : public CalibrationNet {
 public:
  explicit TestNet(std::string preset) : preset_(std::move(preset)) {
    conv_l =
        register_module("conv_l", torch::nn::Conv2d(torch::nn::Conv2dOptions(1, 8, 5).stride(2)));
    conv_r =
        register_module("conv_r", torch::nn::Conv2d(torch::nn::Conv2dOptions(3, 4, 5).stride(2)));
    fc = register_module("fc", torch::nn::Linear(12 * 4 * 4, 6));
    dropout = register_module("dropout", torch::nn::Dropout(0.2));
    torch::NoGradGuard g;
    fc->weight.mul_(0.01);
    fc->bias.zero_();
  }
  Prediction forward(const torch::Tensor& rgb, const torch::Tensor& lidar) override {
    auto a = torch::adaptive_avg_pool2d(torch::relu(conv_l(lidar * 10.0)), {4, 4});
    auto b = torch::adaptive_avg_pool2d(torch::relu(conv_r(rgb)), {4, 4});
    auto x = dropout(torch::cat({a, b}, 1).flatten(1));
    auto y = fc(x);
    Prediction p;
    p.translation = y.narrow(1, 0, 3);
    auto q = torch::cat({torch::ones({y.size(0), 1}, y.options()), 0.5 * y.narrow(1, 3, 3)}, 1);
    p.rotation = q / q.norm(2, 1, true);
    return p;
  }
  LossTerms loss(const Prediction& p, const LossTarget& t) override { return simple_loss(p, t); }
  std::string architecture() const override { return "test-net"; }
  std::string preset() const override { return preset_; }
  torch::nn::Conv2d conv_l{nullptr}, conv_r{nullptr};
  torch::nn::Linear fc{nullptr};
  torch::nn::Dropout dropout{nullptr};

 private:
  std::string preset_;
};

/// Predicts a constant correction held in two parameters (inputs ignored).
class ConstNet : public CalibrationNet {
 public:
  ConstNet() {
    t = register_parameter("t", torch::zeros({3}));
    q = register_parameter("q", torch::tensor({1.0f, 0.0f, 0.0f, 0.0f}));
  }
  Prediction forward(const torch::Tensor& rgb, const torch::Tensor&) override {
    const auto B = rgb.size(0);
    Prediction p;
    p.translation = t.unsqueeze(0).expand({B, 3});
    p.rotation = (q / q.norm()).unsqueeze(0).expand({B, 4});
    return p;
  }
  LossTerms loss(const Prediction& p, const LossTarget& tg) override { return simple_loss(p, tg); }
  std::string architecture() const override { return "const-test"; }
  std::string preset() const override { return "tiny"; }
  torch::Tensor t, q;
};

inline PreprocessSettings test_preprocess() {
  PreprocessSettings s;
  s.input_width = 64;
  s.input_height = 32;
  return s;
}

inline void register_test_architectures() {
  static bool done = false;
  if (done) return;
  done = true;
  Architecture a;
  a.name = "test-net";
  a.description = "test";
  a.presets = {"tiny", "tiny2"};
  a.create = [](const std::string& preset) { return std::make_shared<TestNet>(preset); };
  a.preprocess = [](const std::string&) { return test_preprocess(); };
  ArchitectureRegistry::instance().add(a);
  Architecture c;
  c.name = "const-test";
  c.description = "constant correction";
  c.presets = {"tiny"};
  c.create = [](const std::string&) { return std::make_shared<ConstNet>(); };
  c.preprocess = [](const std::string&) { return test_preprocess(); };
  ArchitectureRegistry::instance().add(c);
}

}  // namespace calibench::learning
