// RegNet: shapes, the weighted Euclidean loss, a short training run, checkpoints, the
// five-stage ladder and the method registration.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>

#include "../learning/checkpoint_round_trip.hpp"
#include "calibench/core/error.hpp"
#include "calibench/learning/learning.hpp"
#include "calibench/regnet/regnet.hpp"
#include "synthetic_frames.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::regnet;

namespace {

fs::path temp_dir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() /
      ("calibench-test-regnet-" + name + "-" +
       std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()));
  fs::create_directories(dir);
  return dir;
}

}  // namespace

TEST(RegNetNet, ShapesAtTinyPreset) {
  const auto config = RegNetConfig::preset_config("tiny");
  RegNetImpl net(config);
  const int B = 2;
  const auto rgb = torch::randn({B, 3, config.input_height, config.input_width});
  const auto lidar = torch::rand({B, 1, config.input_height, config.input_width});
  std::map<std::string, std::vector<int64_t>> expected = {{"rgb_features", {B, 48, 3, 10}},
                                                          {"depth_features", {B, 24, 3, 10}},
                                                          {"fused", {B, 72, 3, 10}},
                                                          {"matched", {B, 64, 3, 8}},
                                                          {"fc", {B, 32}},
                                                          {"output", {B, 7}}};
  for (const auto& [name, t] : net.trace(rgb, lidar)) {
    ASSERT_TRUE(expected.count(name)) << name;
    EXPECT_EQ(t.sizes().vec(), expected[name]) << name;
  }
  const auto p = net.forward(rgb, lidar);
  EXPECT_EQ(p.translation.sizes().vec(), (std::vector<int64_t>{B, 3}));
  EXPECT_LT((p.rotation.norm(2, 1) - 1).abs().max().item<float>(), 1e-5);
  // An untrained network starts at (about) the identity correction.
  EXPECT_LT(p.translation.abs().max().item<float>(), 0.05);
  EXPECT_GT(p.rotation.select(1, 0).min().item<float>(), 0.99);
}

TEST(RegNetNet, PaperStreamsHaveThePublishedWidths) {
  RegNetImpl net(RegNetConfig::preset_config("paper"));
  // First NiN block of each stream: k x k conv then two 1x1 convs.
  const auto first_conv = [](torch::nn::Sequential& stream) {
    auto block = stream[0]->as<NiNBlockImpl>();
    return std::make_pair(block->block[0]->as<torch::nn::Conv2dImpl>(),
                          block->block[3]->as<torch::nn::Conv2dImpl>());
  };
  const auto [rgb_conv, rgb_1x1] = first_conv(net.rgb);
  EXPECT_EQ(rgb_conv->options.out_channels(), 96);
  EXPECT_EQ(rgb_conv->options.kernel_size()->at(0), 11);
  EXPECT_EQ(rgb_conv->options.stride()->at(0), 4);
  EXPECT_EQ(rgb_1x1->options.kernel_size()->at(0), 1);
  const auto [depth_conv, depth_1x1] = first_conv(net.depth);
  EXPECT_EQ(depth_conv->options.out_channels(), 48);
  const auto rgb_last = net.rgb[4]->as<NiNBlockImpl>()->block[0]->as<torch::nn::Conv2dImpl>();
  const auto depth_last = net.depth[4]->as<NiNBlockImpl>()->block[0]->as<torch::nn::Conv2dImpl>();
  EXPECT_EQ(rgb_last->options.out_channels(), 384);
  EXPECT_EQ(depth_last->options.out_channels(), 192);
  EXPECT_EQ(
      net.rgb[2]->as<NiNBlockImpl>()->block[0]->as<torch::nn::Conv2dImpl>()->options.out_channels(),
      256);
}

TEST(RegNetLoss, WeightedEuclideanOnTranslationAndQuaternion) {
  const auto t_true = torch::tensor({{0.1, -0.2, 0.3}}, torch::kDouble);
  const auto q_true = torch::tensor({{0.9, 0.1, -0.3, 0.3}}, torch::kDouble);
  const auto q_unit = q_true / q_true.norm(2, 1, true);
  // Zero at the truth, for q and for -q (the same rotation).
  EXPECT_NEAR(regnet_loss(t_true, q_unit, t_true, q_unit).total.item<double>(), 0.0, 1e-15);
  EXPECT_NEAR(regnet_loss(t_true, -q_unit, t_true, q_unit).total.item<double>(), 0.0, 1e-15);
  // Caffe's Euclidean form: 1/2 |d|^2, weighted.
  LossSettings w;
  w.translation_weight = 3.0;
  w.rotation_weight = 5.0;
  const auto t_pred = t_true + torch::tensor({{0.1, 0.0, 0.0}}, torch::kDouble);
  auto q_pred = q_unit.clone();
  q_pred[0][0] += 0.02;
  const auto l = regnet_loss(t_pred, q_pred, t_true, q_unit, w);
  EXPECT_NEAR(l.translation.item<double>(), 0.5 * 0.01, 1e-12);
  EXPECT_NEAR(l.rotation.item<double>(), 0.5 * 0.0004, 1e-12);
  EXPECT_NEAR(l.total.item<double>(), 3.0 * 0.005 + 5.0 * 0.0002, 1e-12);
}

TEST(RegNetNet, TrainingLowersValidationErrorCheckpointsAndLadder) {
  register_regnet_method(methods::MethodRegistry::instance());
  // Twelve scenes, each seen four times with fresh decalibrations; validation on 24 other
  // scenes (another seed) that training never sees, so the test measures generalisation, not
  // memory. The image never moves against the scene, so the network must read the
  // decalibration from the LiDAR image against it; a label with a wrong sign or frame would
  // make T_corr * T_init worse than T_init.
  const auto scenes = synthetic::make_frames(100, 12, 1.0);
  const auto val_frames = synthetic::make_frames(500, 24, 1.0);
  std::vector<Frame> train_frames;
  for (int copy = 0; copy < 4; ++copy)
    train_frames.insert(train_frames.end(), scenes.begin(), scenes.end());
  auto train = std::make_shared<learning::FrameListDataset>(train_frames, "train");
  auto val = std::make_shared<learning::FrameListDataset>(val_frames, "val");
  const fs::path dir = temp_dir("train");
  learning::TrainJob job;
  job.architecture = "regnet";
  job.preset = "tiny";
  job.train = {train};
  job.val = {val};
  job.range = DecalibRange::from_deg_m(10.0, 0.2);
  job.settings.epochs = 30;
  job.settings.batch_size = 8;
  job.settings.learning_rate = 1e-3;
  job.settings.schedule = learning::LrSchedule::kConstant;
  job.settings.device = "cpu";
  job.settings.threads = 1;
  job.settings.workers = 1;
  job.settings.seed = 11;
  // The reference ladder's weighting (scripts/train-reference.sh): at the default 1 the
  // 0.2 m translation term outweighs the rotation term and rotation generalises less.
  job.options = YAML::Load("{rotation_weight: 100}");
  job.out = dir / "regnet-tiny.pt";
  const auto result = learning::train_network(job);
  ASSERT_FALSE(result.epochs.empty());
  const auto& initial = result.meta.initial;
  const auto& final_errors = result.epochs.back().val;
  // The validation error of one epoch swings by +-15% from epoch to epoch at a constant
  // learning rate (and by more between CPUs, whose kernels round differently): the test judges
  // the mean of the last 10 epochs' validation medians.
  double rot_recent = 0.0, trans_recent = 0.0;
  const std::size_t recent = std::min<std::size_t>(10, result.epochs.size());
  for (std::size_t e = result.epochs.size() - recent; e < result.epochs.size(); ++e) {
    rot_recent += result.epochs[e].val.rot_deg_median / static_cast<double>(recent);
    trans_recent += result.epochs[e].val.trans_cm_median / static_cast<double>(recent);
  }
  std::cout << "regnet tiny: initial " << initial.rot_deg_mean << " deg / " << initial.trans_cm_mean
            << " cm -> " << final_errors.rot_deg_mean << " deg / " << final_errors.trans_cm_mean
            << " cm\n";
  std::cout << "regnet tiny, initial (medians) " << initial.rot_deg_median << " deg / "
            << initial.trans_cm_median << " cm, mean of the last " << recent
            << " epochs: " << rot_recent << " deg / " << trans_recent << " cm\n";
  // Rotation must improve clearly on the held-out scenes. Measured (mean of the last 10 epochs
  // over the initial median, AVX-512 Xeon) with seeds 11 / 12 / 13: 0.73x / 0.56x / 0.56x.
  // Translation (0.2 m) is not learned in these 180 steps: 1.02x / 1.01x / 1.03x. No setting
  // tried taught both in this budget (5 deg / 0.5 m, 10 deg / 1 m, 20 deg / 1.5 m,
  // rotation_weight 1-100, Adam 1e-3-3e-3): the network learns translation (0.81-0.91x) only
  // where it then leaves rotation unlearned (1.0-1.15x), so translation is held to "does not
  // diverge" with a margin three times the largest rise measured.
  EXPECT_LT(rot_recent, 0.8 * initial.rot_deg_median);
  EXPECT_LT(trans_recent, 1.1 * initial.trans_cm_median);

  // The preset is read from the file: loading with and without naming it gives the same
  // network (the weights themselves round-trip in CheckpointRoundTripKeepsEveryWeightAndBuffer).
  const auto a = learning::load_network(job.out, torch::Device(torch::kCPU), "regnet", "tiny");
  const auto b = learning::load_network(job.out, torch::Device(torch::kCPU), "regnet");
  EXPECT_EQ(a.meta.range.label(), job.range.label());
  EXPECT_EQ(a.meta.input_width, 160);
  EXPECT_EQ(a.meta.input_height, 48);
  const auto config = RegNetConfig::preset_config("tiny");
  torch::manual_seed(3);
  const auto rgb = torch::randn({1, 3, config.input_height, config.input_width});
  const auto lidar = torch::rand({1, 1, config.input_height, config.input_width});
  {
    torch::NoGradGuard no_grad;
    const auto pa = a.net->forward(rgb, lidar), pb = b.net->forward(rgb, lidar);
    EXPECT_TRUE(torch::equal(pa.translation, pb.translation));
    EXPECT_TRUE(torch::equal(pa.rotation, pb.rotation));
  }
  EXPECT_THROW(learning::load_network(job.out, torch::Device(torch::kCPU), "regnet", "small"),
               DataError);

  // The paper's five-stage ladder: a manifest whose stages (here all the same network) run
  // one after another, each from the previous estimate.
  const auto ranges = learning::default_ladder_ranges();
  ASSERT_EQ(ranges.size(), 5u);
  EXPECT_EQ(ranges.front().label(), DecalibRange::from_deg_m(20, 1.5).label());
  EXPECT_EQ(ranges.back().label(), DecalibRange::from_deg_m(1, 0.1).label());
  learning::LadderManifest manifest;
  manifest.architecture = "regnet";
  manifest.preset = "tiny";
  for (std::size_t k = 0; k < ranges.size(); ++k) {
    manifest.stages.push_back({"stage" + std::to_string(k + 1), job.out.filename(), ranges[k]});
  }
  manifest.write(dir / "ladder.json");
  YAML::Node node;
  node["weights"] = (dir / "ladder.json").string();
  node["device"] = "cpu";
  auto method = methods::MethodRegistry::instance().create("regnet", node);
  EXPECT_EQ(method->name(), "regnet");
  const Frame frame = synthetic::make_frame(900, 1.0);
  const SE3 T_init = DecalibrationSampler(job.range, DecalibProtocol::kUniformPerAxis, 4)
                         .perturb(frame.T_cam_lidar, 0);
  const auto estimate = methods::run_method(*method, frame, T_init, methods::Context{});
  ASSERT_TRUE(estimate.ok) << estimate.failure_reason;
  ASSERT_EQ(estimate.stages.size(), 5u);
  EXPECT_TRUE(estimate.stages.back().T_est.isApprox(estimate.T_est));
  YAML::Node bad = YAML::Clone(node);
  bad["wieghts"] = "x";
  EXPECT_THROW(methods::MethodRegistry::instance().create("regnet", bad), ConfigError);
  fs::remove_all(dir);
}

TEST(RegNetNet, CheckpointRoundTripKeepsEveryWeightAndBuffer) {
  register_regnet_method(methods::MethodRegistry::instance());
  const fs::path dir = temp_dir("roundtrip");
  test_support::expect_checkpoint_round_trip("regnet", "tiny", dir / "w.pt");
  fs::remove_all(dir);
}

TEST(RegNetNet, ArchitectureSettingsReachTheLossAndUnknownKeysAreRefused) {
  register_regnet_method(methods::MethodRegistry::instance());
  const auto& arch = learning::ArchitectureRegistry::instance().get("regnet");
  auto net = std::dynamic_pointer_cast<RegNetImpl>(learning::create_network(
      arch, "tiny", YAML::Load("{translation_weight: 4.0, rotation_weight: 0.5}")));
  ASSERT_TRUE(net);
  EXPECT_DOUBLE_EQ(net->loss_settings().translation_weight, 4.0);
  EXPECT_DOUBLE_EQ(net->loss_settings().rotation_weight, 0.5);
  const auto resolved =
      YAML::Load(learning::resolve_architecture_options(arch, YAML::Load("{rotation_weight: 2}")));
  EXPECT_DOUBLE_EQ(resolved["translation_weight"].as<double>(), 1.0);
  EXPECT_DOUBLE_EQ(resolved["rotation_weight"].as<double>(), 2.0);
  EXPECT_THROW(learning::resolve_architecture_options(arch, YAML::Load("{alpha: 1}")), ConfigError);
  EXPECT_THROW(learning::resolve_architecture_options(arch, YAML::Load("{rotation_weight: -1}")),
               ConfigError);
}
