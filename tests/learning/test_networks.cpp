// Tests of networks at work: a ladder's stages run in order from the previous estimate,
// torchvision's ResNet-18 layout loaded by name, the device chosen from a setting, and an
// architecture without settings.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/projection.hpp"
#include "calibench/learning/learning.hpp"
#include "learning_fixtures.hpp"
#include "synthetic_scene.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::learning;

TEST(Ladder, StagesRunInOrderFromThePreviousEstimate) {
  register_test_architectures();
  const fs::path dir = temp_dir("ladder");
  const SE3 C1 = make_transform(Vec3(0.2, 0.0, 0.0), Vec3(0.0, 0.0, 0.0));
  const SE3 C2 = make_transform(Vec3(0.0, 0.0, 0.0), Vec3(0.0, 0.5, 0.0));
  LadderManifest manifest;
  manifest.architecture = "const-test";
  manifest.preset = "tiny";
  int k = 0;
  for (const SE3& C : {C1, C2}) {
    ConstNet net;
    torch::Tensor t, q;
    se3_to_correction(C, t, q);
    torch::NoGradGuard g;
    net.t.copy_(t);
    net.q.copy_(q);
    CheckpointMeta meta;
    meta.architecture = "const-test";
    meta.preset = "tiny";
    meta.input_width = 64;
    meta.input_height = 32;
    meta.range = k == 0 ? DecalibRange::from_deg_m(20, 1.5) : DecalibRange::from_deg_m(10, 1.0);
    const std::string file = "stage" + std::to_string(++k) + ".pt";
    save_checkpoint(dir / file, net, meta);
    manifest.stages.push_back({"stage" + std::to_string(k), file, meta.range});
  }
  manifest.write(dir / "ladder.json");
  EXPECT_TRUE(is_ladder_manifest(dir / "ladder.json"));
  EXPECT_FALSE(is_ladder_manifest(dir / "stage1.pt"));

  const Estimator est = Estimator::load(dir / "ladder.json", torch::kCPU, "const-test");
  ASSERT_EQ(est.n_stages(), 2u);
  const Frame frame = synthetic::make_frame(7, 0, 4);
  const SE3 T_init = make_transform(Vec3(0.0, 0.05, 0.0), Vec3(0.3, 0.0, 0.0)) * frame.T_cam_lidar;
  const auto stages = est.run(frame, T_init);
  ASSERT_EQ(stages.size(), 2u);
  EXPECT_EQ(stages[0].name, "stage1");
  EXPECT_EQ(stages[1].name, "stage2");
  EXPECT_TRUE(stages[0].T_est.isApprox(C1 * T_init, 1e-6));
  EXPECT_TRUE(stages[1].T_est.isApprox(C2 * C1 * T_init, 1e-6));
  EXPECT_FALSE(stages[1].T_est.isApprox(C1 * C2 * T_init, 1e-3));  // order matters
  EXPECT_GT(stages[0].n_lidar_pixels, 0u);

  // The same stages assembled from their checkpoints into a manifest in another folder:
  // names and ranges from the sidecars, paths relative to the manifest, the same estimates.
  const LadderManifest assembled =
      assemble_ladder({dir / "stage1.pt", dir / "stage2.pt"}, dir / "sub" / "assembled.json");
  ASSERT_EQ(assembled.stages.size(), 2u);
  EXPECT_EQ(assembled.architecture, "const-test");
  EXPECT_EQ(assembled.preset, "tiny");
  EXPECT_EQ(assembled.stages[0].name, "stage1-20deg/1.5m");
  EXPECT_EQ(assembled.stages[1].name, "stage2-10deg/1m");
  EXPECT_EQ(assembled.stages[1].checkpoint, fs::path("../stage2.pt"));
  const auto again =
      Estimator::load(dir / "sub" / "assembled.json", torch::kCPU, "const-test").run(frame, T_init);
  ASSERT_EQ(again.size(), 2u);
  EXPECT_TRUE(again[1].T_est.isApprox(stages[1].T_est, 1e-12));
  // A stage of another preset is refused, naming its file.
  {
    ConstNet net;
    CheckpointMeta meta;
    meta.architecture = "const-test";
    meta.preset = "small";
    meta.input_width = 64;
    meta.input_height = 32;
    meta.range = DecalibRange::from_deg_m(5, 0.5);
    save_checkpoint(dir / "other.pt", net, meta);
  }
  try {
    assemble_ladder({dir / "stage1.pt", dir / "other.pt"}, dir / "bad.json");
    ADD_FAILURE() << "a mixed-preset ladder was assembled";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("other.pt"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("small"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "bad.json"));

  // Through the generic learned Method.
  methods::MethodRegistry registry;
  register_learned_method(registry, "const-test", "test");
  YAML::Node config;
  config["weights"] = (dir / "ladder.json").string();
  config["device"] = "cpu";
  auto method = registry.create("const-test", config);
  const methods::Estimate e = methods::run_method(*method, frame, T_init, {});
  ASSERT_TRUE(e.ok) << e.failure_reason;
  ASSERT_EQ(e.stages.size(), 2u);
  EXPECT_EQ(e.stages[1].name, "stage2");
  EXPECT_TRUE(e.T_est.isApprox(C2 * C1 * T_init, 1e-6));
  EXPECT_EQ(e.diagnostics.count("stage2_network_s"), 1u);
  YAML::Node bad = YAML::Clone(config);
  bad["weight"] = "x";
  EXPECT_THROW(registry.create("const-test", bad), ConfigError);
  EXPECT_THROW(registry.create("const-test", YAML::Node()), ConfigError);
  YAML::Node wrong_preset = YAML::Clone(config);
  wrong_preset["preset"] = "paper";
  EXPECT_THROW(registry.create("const-test", wrong_preset), DataError);
  fs::remove_all(dir);
}

TEST(Pretrained, TorchvisionResNet18LayoutLoadsByName) {
  // The torchvision resnet18 state-dict keys and shapes, written out independently here.
  StateDict file_state;
  auto add = [&](const std::string& k, std::vector<int64_t> shape) {
    file_state.emplace_back(k, torch::randn(shape));
  };
  auto add_bn = [&](const std::string& p, int64_t c) {
    add(p + ".weight", {c});
    add(p + ".bias", {c});
    add(p + ".running_mean", {c});
    file_state.emplace_back(p + ".running_var", torch::rand({c}) + 0.5);
    file_state.emplace_back(p + ".num_batches_tracked", torch::tensor(int64_t{100}));
  };
  add("conv1.weight", {64, 3, 7, 7});
  add_bn("bn1", 64);
  int64_t in = 64;
  for (int layer = 1; layer <= 4; ++layer) {
    const int64_t c = 64 << (layer - 1);
    for (int b = 0; b < 2; ++b) {
      const std::string p = "layer" + std::to_string(layer) + "." + std::to_string(b);
      add(p + ".conv1.weight", {c, b == 0 ? in : c, 3, 3});
      add_bn(p + ".bn1", c);
      add(p + ".conv2.weight", {c, c, 3, 3});
      add_bn(p + ".bn2", c);
      if (b == 0 && layer > 1) {
        add(p + ".downsample.0.weight", {c, in, 1, 1});
        add_bn(p + ".downsample.1", c);
      }
    }
    in = c;
  }
  add("fc.weight", {1000, 512});
  add("fc.bias", {1000});
  const fs::path dir = temp_dir("pretrained");
  write_state_dict(dir / "resnet18.pth", file_state);

  struct Holder : torch::nn::Module {
    Holder() { rgb = register_module("rgb", ResNetEncoder(ResNetOptions{})); }
    ResNetEncoder rgb{nullptr};
  } holder;
  const StateDict read = read_state_dict(dir / "resnet18.pth");
  ASSERT_EQ(read.size(), file_state.size());
  const PretrainedReport report =
      apply_state_dict(holder, read, torchvision_resnet_map("rgb."), true, "rgb.", "resnet18.pth");
  EXPECT_EQ(report.ignored.size(), 2u);  // fc.weight, fc.bias
  EXPECT_TRUE(report.missing.empty());
  EXPECT_EQ(report.loaded.size(), file_state.size() - 2);
  auto find = [&](const std::string& key) {
    for (const auto& kv : read)
      if (kv.first == key) return kv.second;
    return torch::Tensor();
  };
  EXPECT_TRUE(torch::equal(holder.rgb->layer3->named_parameters()["0.downsample.0.weight"],
                           find("layer3.0.downsample.0.weight")));
  EXPECT_TRUE(torch::equal(holder.rgb->bn1->running_var, find("bn1.running_var")));

  // Wrapped as {"state_dict": ...}, and a wrong shape is refused naming the key.
  StateDict wrong = file_state;
  wrong[0].second = torch::randn({64, 1, 7, 7});
  write_state_dict(dir / "wrapped.pth", wrong, "state_dict");
  try {
    apply_state_dict(holder, read_state_dict(dir / "wrapped.pth"), torchvision_resnet_map("rgb."),
                     true, "rgb.");
    FAIL() << "shape mismatch accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("conv1.weight"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

TEST(Device, SelectionFromSetting) {
  EXPECT_EQ(select_device("cpu").type(), torch::kCPU);
  const auto a = select_device("auto");
  EXPECT_EQ(a.type(), torch::cuda::is_available() ? torch::kCUDA : torch::kCPU);
  EXPECT_THROW(select_device("gpu"), ConfigError);
  if (!torch::cuda::is_available()) {
    EXPECT_THROW(select_device("cuda"), ConfigError);
  }
}

TEST(Architecture, WithoutSettingsRefusesAnyAndRecordsNone) {
  register_test_architectures();
  const Architecture& arch = ArchitectureRegistry::instance().get("test-net");
  EXPECT_EQ(resolve_architecture_options(arch, YAML::Node()), "{}");
  EXPECT_EQ(resolve_architecture_options(arch, YAML::Load("{}")), "{}");
  EXPECT_THROW(resolve_architecture_options(arch, YAML::Load("{lambda_T: 1}")), ConfigError);
  EXPECT_THROW(create_network(arch, "tiny", YAML::Load("{lambda_T: 1}")), ConfigError);
  EXPECT_NE(create_network(arch, "tiny"), nullptr);
  // Metadata written before settings existed reads as "no settings".
  CheckpointMeta meta;
  meta.architecture = "test-net";
  auto j = YAML::Load(meta.to_json());
  EXPECT_TRUE(j["architecture_options"].IsMap());
  std::string text = meta.to_json();
  const auto at = text.find("\"architecture_options\"");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, std::string("\"architecture_options\": {}").size(), "\"old_field\": 0");
  EXPECT_EQ(CheckpointMeta::from_json(text, "old.json").architecture_options, "{}");
}

