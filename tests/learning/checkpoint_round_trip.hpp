#pragma once
// A network of one registered architecture, saved and loaded again: the loaded network must
// predict exactly what the saved one did. Used by the RegNet, CalibNet and LCCNet tests.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <string>

#include "calibench/learning/architecture.hpp"
#include "calibench/learning/checkpoint.hpp"

namespace calibench::test_support {

inline void expect_checkpoint_round_trip(const std::string& architecture, const std::string& preset,
                                         const std::filesystem::path& file) {
  const learning::Architecture& arch = learning::ArchitectureRegistry::instance().get(architecture);
  torch::manual_seed(21);
  const auto net = learning::create_network(arch, preset);
  // Buffers (batch-norm running statistics) off their defaults too, so that a checkpoint that
  // lost them would be caught.
  {
    torch::NoGradGuard no_grad;
    for (auto& buffer : net->buffers())
      if (buffer.is_floating_point()) buffer.uniform_(0.5, 1.5);
  }
  net->eval();
  const learning::PreprocessSettings input = arch.preprocess(preset);
  learning::CheckpointMeta meta;
  meta.architecture = architecture;
  meta.preset = preset;
  meta.input_width = input.input_width;
  meta.input_height = input.input_height;
  meta.range = DecalibRange::from_deg_m(10.0, 1.0);
  learning::save_checkpoint(file, *net, meta);
  const auto loaded =
      learning::load_network(file, torch::Device(torch::kCPU), architecture, preset);

  torch::manual_seed(5);
  const auto rgb = torch::randn({2, 3, input.input_height, input.input_width});
  const auto lidar = torch::rand({2, 1, input.input_height, input.input_width});
  torch::NoGradGuard no_grad;
  const auto saved = net->forward(rgb, lidar), back = loaded.net->forward(rgb, lidar);
  EXPECT_TRUE(torch::equal(saved.translation, back.translation)) << architecture;
  EXPECT_TRUE(torch::equal(saved.rotation, back.rotation)) << architecture;
  // A network with other random weights predicts something else, so the equality above says
  // the weights came back, not that any two networks agree.
  torch::manual_seed(99);
  const auto other = learning::create_network(arch, preset);
  other->eval();
  EXPECT_FALSE(torch::equal(other->forward(rgb, lidar).translation, saved.translation))
      << architecture;
}

}  // namespace calibench::test_support
