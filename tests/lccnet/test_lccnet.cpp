// LCCNet: layer shapes, the correlation against loops, the loss, a short training run that
// must lower the validation error (catches sign and frame errors), the published layout
// (keys, branches, output convention) and import-weights.
#include <gtest/gtest.h>

#include <filesystem>

#include "../learning/synthetic_scene.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/lccnet/lccnet.hpp"
#include "calibench/learning/learning.hpp"
#include "lccnet_test_support.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::learning;
using calibench::lccnet::LCCNetConfig;
using calibench::lccnet::LCCNetImpl;
using calibench::test_support::register_lccnet_once;
using calibench::test_support::temp_dir;

namespace {

std::vector<int64_t> shape(const torch::Tensor& t) {
  return t.sizes().vec();
}

}  // namespace

TEST(LCCNet, ShapesThroughEveryLayerAtTiny) {
  torch::manual_seed(0);
  LCCNetImpl net(LCCNetConfig::preset_config("tiny"));
  net.eval();
  const auto trace = net.trace(torch::randn({2, 3, 64, 128}), torch::rand({2, 1, 64, 128}));
  std::map<std::string, std::vector<int64_t>> expected = {{"rgb.conv1", {2, 8, 32, 64}},
                                                          {"rgb.layer1", {2, 8, 16, 32}},
                                                          {"rgb.layer2", {2, 16, 8, 16}},
                                                          {"rgb.layer3", {2, 32, 4, 8}},
                                                          {"rgb.layer4", {2, 64, 2, 4}},
                                                          {"lidar.conv1", {2, 8, 32, 64}},
                                                          {"lidar.layer1", {2, 8, 16, 32}},
                                                          {"lidar.layer2", {2, 16, 8, 16}},
                                                          {"lidar.layer3", {2, 32, 4, 8}},
                                                          {"lidar.layer4", {2, 64, 2, 4}},
                                                          {"correlation", {2, 81, 2, 4}},
                                                          {"aggregation0", {2, 81 + 16, 2, 4}},
                                                          {"aggregation1", {2, 81 + 32, 2, 4}},
                                                          {"aggregation2", {2, 81 + 44, 2, 4}},
                                                          {"aggregation3", {2, 81 + 52, 2, 4}},
                                                          {"aggregation4", {2, 81 + 56, 2, 4}},
                                                          {"flatten", {2, 137 * 8}},
                                                          {"fc1", {2, 32}},
                                                          {"translation", {2, 3}},
                                                          {"rotation", {2, 4}}};
  ASSERT_EQ(trace.size(), expected.size());
  for (const auto& [name, t] : trace) {
    ASSERT_TRUE(expected.count(name)) << name;
    EXPECT_EQ(shape(t), expected[name]) << name;
  }
  const auto q = trace.back().second;
  EXPECT_TRUE(torch::allclose(q.norm(2, 1), torch::ones({2}), 1e-5, 1e-6));
  // forward() agrees with trace().
  torch::manual_seed(1);
  const auto rgb = torch::randn({1, 3, 64, 128}), lidar = torch::rand({1, 1, 64, 128});
  const auto p = net.forward(rgb, lidar);
  const auto tr = net.trace(rgb, lidar);
  EXPECT_TRUE(torch::allclose(p.translation, tr[tr.size() - 2].second));
  // Paper and small presets: the 1/32 feature map and the FC input size.
  EXPECT_EQ(LCCNetImpl(LCCNetConfig::preset_config("small")).fc1->weight.size(1),
            (81 + 64 + 64 + 48 + 32 + 16) * 4 * 8);
  // lean pools the 4 x 8 cost volume to 2 x 4 before fc1; lean-unpooled keeps the grid.
  EXPECT_EQ(LCCNetImpl(LCCNetConfig::preset_config("lean")).fc1->weight.size(1),
            (81 + 64 + 64 + 48 + 32 + 16) * 2 * 4);
  EXPECT_EQ(LCCNetImpl(LCCNetConfig::preset_config("lean-unpooled")).fc1->weight.size(1),
            (81 + 64 + 64 + 48 + 32 + 16) * 4 * 8);
  EXPECT_THROW(LCCNetConfig::preset_config("huge"), ConfigError);
}

TEST(LCCNet, CorrelationMatchesNaiveLoops) {
  torch::manual_seed(2);
  for (int md : {1, 4}) {
    const auto f1 = torch::randn({2, 5, 6, 7}, torch::kDouble);
    const auto f2 = torch::randn({2, 5, 6, 7}, torch::kDouble);
    const auto c = lccnet::correlation(f1, f2, md);
    const int D = 2 * md + 1;
    ASSERT_EQ(shape(c), (std::vector<int64_t>{2, D * D, 6, 7}));
    auto a = f1.accessor<double, 4>(), b = f2.accessor<double, 4>();
    auto out = c.accessor<double, 4>();
    double worst = 0.0;
    for (int n = 0; n < 2; ++n)
      for (int dy = -md; dy <= md; ++dy)
        for (int dx = -md; dx <= md; ++dx)
          for (int y = 0; y < 6; ++y)
            for (int x = 0; x < 7; ++x) {
              double sum = 0.0;
              const int y2 = y + dy, x2 = x + dx;
              if (y2 >= 0 && y2 < 6 && x2 >= 0 && x2 < 7) {
                for (int ch = 0; ch < 5; ++ch) sum += a[n][ch][y][x] * b[n][ch][y2][x2];
              }
              const int k = (dy + md) * D + (dx + md);
              worst = std::max(worst, std::abs(out[n][k][y][x] - sum / 5.0));
            }
    EXPECT_LT(worst, 1e-12) << "md " << md;
  }
}

TEST(LCCNet, LossIsZeroAtGroundTruthAndGrowsWithError) {
  LCCNetImpl net(LCCNetConfig::preset_config("tiny"));
  LossTarget target;
  torch::Tensor t, q;
  se3_to_correction(make_transform(Vec3(0.05, -0.1, 0.02), Vec3(0.3, -0.1, 0.2)), t, q);
  target.translation = t.to(torch::kFloat).view({1, 3});
  target.rotation = q.to(torch::kFloat).view({1, 4});
  target.points = {torch::randn({200, 3}) * 5.0 + torch::tensor({0.0f, 0.0f, 15.0f})};
  Prediction at_gt{target.translation.clone(), target.rotation.clone(), {}};
  EXPECT_NEAR(net.loss(at_gt, target).total.item<double>(), 0.0, 1e-6);
  double previous = 0.0;
  for (double e : {0.01, 0.05, 0.1, 0.3}) {
    // Error in rotation and translation together.
    const SE3 T_err = make_transform(Vec3(e, -e, 0.5 * e), Vec3(e, 0.0, -e));
    torch::Tensor te, qe;
    se3_to_correction(T_err * make_transform(Vec3(0.05, -0.1, 0.02), Vec3(0.3, -0.1, 0.2)), te, qe);
    Prediction p{te.to(torch::kFloat).view({1, 3}), qe.to(torch::kFloat).view({1, 4}), {}};
    const auto terms = net.loss(p, target);
    const double l = terms.total.item<double>();
    EXPECT_GT(l, previous) << "error " << e;
    EXPECT_GT(terms.parts.at("rotation").item<double>(), 0.0);
    EXPECT_GT(terms.parts.at("point").item<double>(), 0.0);
    previous = l;
  }
  // The quaternion sign does not matter.
  Prediction flipped{target.translation.clone(), -target.rotation.clone(), {}};
  EXPECT_NEAR(net.loss(flipped, target).total.item<double>(), 0.0, 1e-6);
}

TEST(LCCNet, ShortTrainingRunLowersValidationError) {
  register_lccnet_once();
  torch::set_num_threads(1);
  const fs::path dir = temp_dir("lccnet", "train");
  TrainJob job;
  job.architecture = "lccnet";
  job.preset = "tiny";
  // Twelve scenes, each seen four times with fresh decalibrations; validation on 24 other
  // scenes (another seed) that training never sees, so the test measures generalisation, not
  // memory. The image never moves, so the network has to read the decalibration from the
  // LiDAR image against it: labels with a wrong sign or frame would make T_corr * T_init worse
  // than T_init.
  std::vector<Frame> scenes = synthetic::make_frames(11, 12), train;
  for (int copy = 0; copy < 4; ++copy) train.insert(train.end(), scenes.begin(), scenes.end());
  job.train = {std::make_shared<FrameListDataset>(train, "train")};
  job.val = {std::make_shared<FrameListDataset>(synthetic::make_frames(500, 24), "val")};
  job.range = DecalibRange::from_deg_m(10, 0.2);
  job.settings.epochs = 20;
  job.settings.batch_size = 8;
  job.settings.learning_rate = 1e-3;
  job.settings.schedule = LrSchedule::kConstant;
  job.settings.device = "cpu";
  job.settings.workers = 1;
  job.settings.loss_points = 256;
  job.settings.seed = 5;
  // L_T's rotation term weighted 10 (default 1): at 0.2 m the translation and point terms
  // otherwise dominate and rotation generalises less (0.71x / 0.79x with seeds 5 / 6).
  job.options = YAML::Load("{rotation_weight: 10}");
  job.out = dir / "tiny.pt";
  const TrainResult r = train_network(job, {});
  ASSERT_GE(r.epochs.size(), 5u);
  const auto& init = r.meta.initial;
  // One epoch's validation median swings by 10-20% at a constant learning rate (more between
  // CPUs, whose kernels round differently): the test judges the mean of the last 5 epochs.
  double rot_recent = 0.0, trans_recent = 0.0;
  for (std::size_t e = r.epochs.size() - 5; e < r.epochs.size(); ++e) {
    rot_recent += r.epochs[e].val.rot_deg_median / 5.0;
    trans_recent += r.epochs[e].val.trans_cm_median / 5.0;
  }
  std::cout << "initial " << init.rot_deg_median << " deg " << init.trans_cm_median
            << " cm; mean of the last 5 epochs " << rot_recent << " deg " << trans_recent << " cm; "
            << r.epochs.back().samples_per_second << " samples/s\n";
  // Rotation must improve clearly on the held-out scenes. Measured (mean of the last 5 epochs
  // over the initial median, AVX-512 Xeon) with seeds 5 / 6 / 7: 0.70x / 0.61x / 0.52x.
  // Translation (0.2 m) is not learned in these 120 steps: 1.01x / 1.06x / 0.91x. No setting
  // tried taught both in this budget: at 10 deg / 1 m with translation_weight 5-10 and Adam
  // 1e-3-2e-3, translation reached 0.72-0.87x with seed 5 but rotation then only 0.92-1.02x,
  // and seed 6 left translation at 1.05x; so translation is held to "does not diverge".
  EXPECT_LT(rot_recent, 0.8 * init.rot_deg_median);
  EXPECT_LT(trans_recent, 1.1 * init.trans_cm_median);
  fs::remove_all(dir);
}

namespace {

/// The key names of IIPCVLAB/LCCNet's models/LCCNet.py (md = 4, use_feat_from = 1,
/// ResNet-18) with its shape formulas, at the `tiny` preset (ResNet width 8, 64 x 128 input),
/// small random values (so a forward pass stays finite); including the modules its forward pass
/// never runs (conv1_rgb, layerN_rgb, the ImageNet classifier).
StateDict official_tiny_state() {
  const int64_t w = 8;
  StateDict official;
  auto add = [&](const std::string& k, std::vector<int64_t> s) {
    official.emplace_back(k, torch::randn(s) * 0.05);
  };
  auto add_bn = [&](const std::string& p, int64_t c) {
    official.emplace_back(p + ".weight", torch::rand({c}) + 0.5);
    add(p + ".bias", {c});
    add(p + ".running_mean", {c});
    official.emplace_back(p + ".running_var", torch::rand({c}) + 0.5);
    official.emplace_back(p + ".num_batches_tracked", torch::tensor(int64_t{7}));
  };
  auto add_layers = [&](const std::string& layer_fmt) {
    int64_t in = w;
    for (int layer = 1; layer <= 4; ++layer) {
      const int64_t c = w << (layer - 1);
      std::string name = layer_fmt;
      name.replace(name.find('#'), 1, std::to_string(layer));
      for (int b = 0; b < 2; ++b) {
        const std::string p = name + "." + std::to_string(b);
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
  };
  add("net_encoder.encoder.conv1.weight", {w, 3, 7, 7});
  add_bn("net_encoder.encoder.bn1", w);
  add_layers("net_encoder.encoder.layer#");
  add("net_encoder.encoder.fc.weight", {1000, 8 * w});
  add("net_encoder.encoder.fc.bias", {1000});
  add("conv1_rgb.weight", {w, 3, 7, 7});
  add("conv1_rgb.bias", {w});
  add_layers("layer#_rgb");
  add("conv1_lidar.weight", {w, 1, 7, 7});  // nn.Conv2d(1, 64, 7, 2, 3): biased, no BN after
  add("conv1_lidar.bias", {w});
  add_layers("layer#_lidar");
  const int64_t widths[] = {16, 16, 12, 8, 4};  // 128/128/96/64/32 at the paper size
  int64_t in = 81;
  for (int k = 0; k < 5; ++k) {
    add("conv6_" + std::to_string(k) + ".0.weight", {widths[k], in, 3, 3});
    add("conv6_" + std::to_string(k) + ".0.bias", {widths[k]});
    in += widths[k];
  }
  // fc1 takes (81 + sum of widths) x (H / 32) x (W / 32): 64 x 128 -> 2 x 4.
  add("fc1.weight", {32, in * 2 * 4});
  add("fc1.bias", {32});
  add("fc1_trasl.weight", {16, 32});
  add("fc1_trasl.bias", {16});
  add("fc1_rot.weight", {16, 32});
  add("fc1_rot.bias", {16});
  add("fc2_trasl.weight", {3, 16});
  add("fc2_trasl.bias", {3});
  add("fc2_rot.weight", {4, 16});
  add("fc2_rot.bias", {4});
  return official;
}

torch::Tensor get(const StateDict& state, const std::string& key) {
  for (const auto& kv : state)
    if (kv.first == key) return kv.second;
  throw std::runtime_error("no key " + key);
}

std::size_t count_prefix(const std::vector<std::string>& keys, const std::string& prefix) {
  std::size_t n = 0;
  for (const auto& k : keys) n += k.rfind(prefix, 0) == 0 ? 1 : 0;
  return n;
}

}  // namespace

TEST(LCCNet, OfficialCheckpointKeysMapOntoOurModules) {
  register_lccnet_once();
  torch::manual_seed(3);
  const StateDict official = official_tiny_state();
  const fs::path dir = temp_dir("lccnet", "official");
  write_state_dict(dir / "kitti_iter1.tar", official, "state_dict");

  const Architecture& arch = ArchitectureRegistry::instance().get("lccnet");
  {
    // The paper network has the official shapes: fc1 is Linear(529 * 8 * 16, 512) at 256 x 512.
    LCCNetImpl paper(LCCNetConfig::preset_config("paper"));
    EXPECT_EQ(shape(paper.fc1->weight), (std::vector<int64_t>{512, 529 * 8 * 16}));
    EXPECT_EQ(shape(paper.aggregation[4]->weight),
              (std::vector<int64_t>{32, 81 + 128 + 128 + 96 + 64, 3, 3}));
    EXPECT_EQ(shape(paper.lidar->conv1->weight), (std::vector<int64_t>{64, 1, 7, 7}));
    EXPECT_EQ(shape(paper.lidar->conv1->bias), (std::vector<int64_t>{64}));
  }
  auto net = arch.create("tiny");
  const PretrainedReport report = arch.load_official(*net, dir / "kitti_iter1.tar");
  EXPECT_TRUE(report.missing.empty());
  EXPECT_TRUE(report.unexpected.empty());
  // Ignored: the ImageNet classifier and the from-scratch RGB branch, nothing else.
  EXPECT_EQ(count_prefix(report.ignored, "net_encoder.encoder.fc."), 2u);
  EXPECT_EQ(count_prefix(report.ignored, "conv1_rgb."), 2u);
  EXPECT_EQ(report.ignored.size(), 4u + count_prefix(report.ignored, "layer"));
  EXPECT_GT(count_prefix(report.ignored, "layer4_rgb."), 0u);
  EXPECT_EQ(report.loaded.size() + report.ignored.size(), official.size());
  auto& l = static_cast<LCCNetImpl&>(*net);
  EXPECT_TRUE(torch::equal(l.aggregation[2]->weight, get(official, "conv6_2.0.weight")));
  EXPECT_TRUE(torch::equal(l.lidar->layer3->named_parameters()["1.conv2.weight"],
                           get(official, "layer3_lidar.1.conv2.weight")));
  EXPECT_TRUE(torch::equal(l.lidar->conv1->bias, get(official, "conv1_lidar.bias")));
  EXPECT_TRUE(torch::equal(l.rgb->bn1->running_mean,
                           get(official, "net_encoder.encoder.bn1.running_mean")));
  EXPECT_TRUE(torch::equal(l.fc_rotation2->bias, get(official, "fc2_rot.bias")));

  // A key the official model does not have (our old layout's bn1_lidar) is refused.
  StateDict extra = official;
  extra.emplace_back("bn1_lidar.weight", torch::ones({8}));
  write_state_dict(dir / "extra.tar", extra, "state_dict");
  EXPECT_THROW(arch.load_official(*net, dir / "extra.tar"), DataError);

  // The RGB branch alone from a torchvision file (the same ResNet keys without the prefix).
  StateDict tv;
  for (const auto& [k, t] : official) {
    const std::string p = "net_encoder.encoder.";
    if (k.rfind(p, 0) == 0) tv.emplace_back(k.substr(p.size()), t * 2.0);
  }
  write_state_dict(dir / "resnet18.pth", tv);
  const PretrainedReport rgb = arch.load_rgb_pretrained(*net, dir / "resnet18.pth");
  EXPECT_TRUE(rgb.missing.empty());
  EXPECT_TRUE(
      torch::equal(l.rgb->conv1->weight, get(official, "net_encoder.encoder.conv1.weight") * 2.0));
  fs::remove_all(dir);
}

TEST(LCCNet, LoadsThePublishedLayoutFromFilesPythonWrote) {
  // tests/data/torch: CPython's pickle as torch.save drives it, legacy (torch 1.0, the
  // published files' format) and zip, the official keys at reduced widths.
  register_lccnet_once();
  LCCNetConfig c = LCCNetConfig::preset_config("tiny");
  c.resnet_width = 1;
  c.aggregation = {4, 4, 3, 2, 1};
  c.fc_width = 4;
  c.head_width = 4;
  c.official_io = true;
  const fs::path fixtures = fs::path(CALIBENCH_SOURCE_DIR) / "tests" / "data" / "torch";
  for (const char* name : {"lccnet_official_tiny_legacy.tar", "lccnet_official_tiny_zip.pth"}) {
    SCOPED_TRACE(name);
    LCCNetImpl net(c);
    const StateDict state = read_state_dict(fixtures / name);
    const PretrainedReport report =
        apply_state_dict(net, state, lccnet::official_key_map(), true, "", name);
    EXPECT_TRUE(report.missing.empty());
    EXPECT_EQ(report.loaded.size(), module_state(net).size());
    EXPECT_TRUE(torch::equal(net.lidar->conv1->bias, get(state, "conv1_lidar.bias")));
    EXPECT_TRUE(torch::equal(net.fc_rotation2->weight, get(state, "fc2_rot.weight")));
    EXPECT_TRUE(torch::equal(net.rgb->layer4->named_buffers()["1.bn2.running_var"],
                             get(state, "net_encoder.encoder.layer4.1.bn2.running_var")));
    // A finite prediction from the loaded weights.
    net.eval();
    const Prediction p = net.forward(torch::zeros({1, 3, 64, 128}), torch::zeros({1, 1, 64, 128}));
    EXPECT_TRUE(torch::isfinite(p.translation).all().item<bool>());
  }
}

TEST(LCCNet, BranchesFollowThePublicCode) {
  torch::manual_seed(4);
  LCCNetImpl net(LCCNetConfig::preset_config("tiny"));
  net.eval();
  // LiDAR: a biased 7x7 stem without batch norm, LeakyReLU(0.1); ReLU basic blocks.
  EXPECT_FALSE(net.lidar->bn1);
  ASSERT_TRUE(net.lidar->conv1->bias.defined());
  const auto lidar_in = torch::rand({1, 1, 64, 128});
  const auto f = net.lidar->features(lidar_in);
  const auto stem = net.lidar->conv1->forward(lidar_in);
  EXPECT_TRUE(torch::allclose(f[0], torch::leaky_relu(stem, 0.1)));
  EXPECT_LT(f[0].min().item<float>(), 0.0f);
  EXPECT_GE(f[1].min().item<float>(), 0.0f);
  // RGB: torchvision's ResNet-18 on (x - 0.45) / 0.225 of the normalised input.
  const auto rgb_in = torch::randn({1, 3, 64, 128});
  const auto g = net.rgb->features(rgb_in);
  const auto expected =
      torch::relu(net.rgb->bn1->forward(net.rgb->conv1->forward((rgb_in - 0.45) / 0.225)));
  EXPECT_TRUE(torch::allclose(g[0], expected, 1e-5, 1e-5));
}

TEST(LCCNet, OfficialOutputIsTheInverseOfTheCorrection) {
  // The public code moves the points by M^-1 with M = [R(q) | t] of its heads
  // (utils.rotate_forward): with official_io the network returns T_corr = M^-1.
  LCCNetConfig c = LCCNetConfig::preset_config("tiny");
  c.official_io = true;
  LCCNetImpl net(c);
  net.eval();
  const double theta = 0.3;
  {
    torch::NoGradGuard g;
    net.fc_translation2->weight.zero_();
    net.fc_rotation2->weight.zero_();
    net.fc_translation2->bias.copy_(torch::tensor({0.1f, -0.2f, 0.3f}));
    net.fc_rotation2->bias.copy_(torch::tensor({static_cast<float>(std::cos(theta / 2)), 0.0f, 0.0f,
                                                static_cast<float>(std::sin(theta / 2))}));
  }
  const Prediction p = net.forward(torch::randn({1, 3, 64, 128}), torch::rand({1, 1, 64, 128}));
  const SE3 got = correction_to_se3(p.translation[0], p.rotation[0]);
  SE3 M = SE3::Identity();
  M.linear() = Eigen::AngleAxisd(theta, Vec3::UnitZ()).toRotationMatrix();
  M.translation() = Vec3(0.1, -0.2, 0.3);
  EXPECT_TRUE(got.matrix().isApprox(M.inverse().matrix(), 1e-5)) << got.matrix();
}

TEST(LCCNet, ImportWeightsWritesCheckpointsAndALadder) {
  register_lccnet_once();
  torch::manual_seed(5);
  const fs::path dir = temp_dir("lccnet", "import");
  const StateDict s1 = official_tiny_state();
  const StateDict s2 = official_tiny_state();
  write_state_dict(dir / "kitti_iter1.tar", s1, "state_dict");
  write_state_dict(dir / "kitti_iter2.tar", s2, "state_dict");
  ImportJob job;
  job.architecture = "lccnet";
  job.preset = "tiny";
  job.files = {dir / "kitti_iter1.tar", dir / "kitti_iter2.tar"};
  job.out_dir = dir / "out";
  const ImportResult r = import_official_weights(job);
  ASSERT_EQ(r.stages.size(), 2u);
  const LadderManifest m = LadderManifest::read(r.manifest);
  ASSERT_EQ(m.stages.size(), 2u);
  EXPECT_EQ(m.stages[0].range.label(), DecalibRange::from_deg_m(20, 1.5).label());
  EXPECT_EQ(m.stages[1].range.label(), DecalibRange::from_deg_m(10, 1.0).label());

  // Loaded as any calibench ladder: the official pipeline and output, the file's weights.
  const Estimator e = Estimator::load(r.manifest, torch::Device(torch::kCPU), "lccnet", "tiny");
  ASSERT_EQ(e.n_stages(), 2u);
  EXPECT_EQ(e.preprocess(0).resize, ResizeMode::kOfficialLCCNet);
  EXPECT_TRUE(YAML::Load(e.meta(1).architecture_options)["official_io"].as<bool>());
  const LoadedNetwork stage2 = load_network(dir / "out" / m.stages[1].checkpoint,
                                            torch::Device(torch::kCPU), "lccnet", "tiny");
  auto& l = static_cast<LCCNetImpl&>(*stage2.net);
  EXPECT_TRUE(l.config().official_io);
  EXPECT_TRUE(torch::equal(l.fc1->weight, get(s2, "fc1.weight")));
  EXPECT_NE(stage2.meta.training_data.at(0).find("kitti_iter2.tar"), std::string::npos);
  const Frame frame = synthetic::make_frame(3, 0);
  const auto stages = e.run(frame, frame.T_cam_lidar);
  ASSERT_EQ(stages.size(), 2u);
  EXPECT_TRUE(stages[1].T_est.matrix().allFinite());

  // An existing output folder needs --force; a wrong count of ranges is refused.
  EXPECT_THROW(import_official_weights(job), ConfigError);
  job.force = true;
  job.ranges = {DecalibRange::from_deg_m(20, 1.5)};
  EXPECT_THROW(import_official_weights(job), ConfigError);
  job.ranges.clear();
  EXPECT_NO_THROW(import_official_weights(job));
  fs::remove_all(dir);
}

TEST(LCCNet, RegisteredMethodEstimatesFromACheckpoint) {
  register_lccnet_once();
  const fs::path dir = temp_dir("lccnet", "method");
  auto net = ArchitectureRegistry::instance().get("lccnet").create("tiny");
  CheckpointMeta meta;
  meta.architecture = "lccnet";
  meta.preset = "tiny";
  meta.input_width = 128;
  meta.input_height = 64;
  meta.range = DecalibRange::from_deg_m(10, 1.0);
  save_checkpoint(dir / "w.pt", *net, meta);
  YAML::Node config;
  config["weights"] = (dir / "w.pt").string();
  config["device"] = "cpu";
  auto method = methods::MethodRegistry::instance().create("lccnet", config);
  const Frame frame = synthetic::make_frame(3, 0);
  const methods::Estimate e = methods::run_method(*method, frame, frame.T_cam_lidar, {});
  ASSERT_TRUE(e.ok) << e.failure_reason;
  ASSERT_EQ(e.stages.size(), 1u);
  EXPECT_TRUE(e.T_est.matrix().allFinite());
  // A checkpoint of another preset is refused.
  config["preset"] = "small";
  EXPECT_THROW(methods::MethodRegistry::instance().create("lccnet", config), DataError);
  fs::remove_all(dir);
}

TEST(LCCNet, ArchitectureSettingsAreStrictRecordedAndRebuilt) {
  register_lccnet_once();
  const Architecture& arch = ArchitectureRegistry::instance().get("lccnet");
  // Every key resolved, defaults filled in.
  const auto resolved =
      YAML::Load(resolve_architecture_options(arch, YAML::Load("{lambda_T: 1.5, dropout: 0.1}")));
  EXPECT_DOUBLE_EQ(resolved["lambda_T"].as<double>(), 1.5);
  EXPECT_DOUBLE_EQ(resolved["lambda_P"].as<double>(), 0.5);
  EXPECT_DOUBLE_EQ(resolved["translation_weight"].as<double>(), 2.0);
  EXPECT_DOUBLE_EQ(resolved["dropout"].as<double>(), 0.1);
  // Unknown keys, bad types and bad values are errors that name the key.
  try {
    resolve_architecture_options(arch, YAML::Load("{lamda_T: 1.0}"));
    ADD_FAILURE() << "unknown key accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("lamda_T"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("lambda_T"), std::string::npos) << e.what();
  }
  EXPECT_THROW(resolve_architecture_options(arch, YAML::Load("{lambda_P: abc}")), ConfigError);
  EXPECT_THROW(resolve_architecture_options(arch, YAML::Load("{lambda_P: -1}")), ConfigError);
  EXPECT_THROW(resolve_architecture_options(arch, YAML::Load("[1, 2]")), ConfigError);

  // The file, then --set overrides in order, values typed by YAML.
  const fs::path dir = temp_dir("lccnet", "options");
  write_file_atomic(dir / "lccnet.yaml", "lambda_T: 1.0\nlambda_P: 0.25\n");
  const YAML::Node merged =
      merge_options((dir / "lccnet.yaml").string(), {"lambda_T=3", "lambda_T=2", "dropout=0.2"});
  EXPECT_DOUBLE_EQ(merged["lambda_T"].as<double>(), 2.0);
  EXPECT_DOUBLE_EQ(merged["lambda_P"].as<double>(), 0.25);
  EXPECT_THROW(merge_options("", {"lambda_T"}), ConfigError);
  EXPECT_THROW(merge_options((dir / "missing.yaml").string(), {}), ConfigError);

  // The loss uses them: with lambda_P = 0 only L_T is left, scaled by lambda_T.
  auto net = std::dynamic_pointer_cast<LCCNetImpl>(
      create_network(arch, "tiny", YAML::Load("{lambda_T: 2.0, lambda_P: 0.0}")));
  ASSERT_TRUE(net);
  EXPECT_DOUBLE_EQ(net->loss_settings().lambda_T, 2.0);
  LossTarget target;
  torch::Tensor t, q;
  se3_to_correction(make_transform(Vec3(0.05, -0.1, 0.02), Vec3(0.3, -0.1, 0.2)), t, q);
  target.translation = t.to(torch::kFloat).view({1, 3});
  target.rotation = q.to(torch::kFloat).view({1, 4});
  target.points = {torch::randn({50, 3}) + torch::tensor({0.0f, 0.0f, 10.0f})};
  Prediction zero{torch::zeros({1, 3}), torch::tensor({1.0f, 0.0f, 0.0f, 0.0f}).view({1, 4}), {}};
  const LossTerms terms = net->loss(zero, target);
  EXPECT_NEAR(terms.total.item<double>(),
              2.0 * (2.0 * terms.parts.at("translation").item<double>() +
                     terms.parts.at("rotation").item<double>()),
              1e-5);

  // Training records them resolved in the metadata; loading rebuilds the network with them;
  // resuming with other settings is refused.
  TrainJob job;
  job.architecture = "lccnet";
  job.preset = "tiny";
  job.train = {std::make_shared<FrameListDataset>(synthetic::make_frames(21, 4, 4), "train")};
  job.range = DecalibRange::from_deg_m(5, 0.1);
  job.settings.epochs = 1;
  job.settings.batch_size = 4;
  job.settings.device = "cpu";
  job.settings.workers = 1;
  job.settings.loss_points = 64;
  job.options = YAML::Load("{lambda_T: 2.0, lambda_P: 0.0}");
  job.out = dir / "opt.pt";
  train_network(job, {});
  const auto recorded = YAML::Load(read_checkpoint_meta(job.out).architecture_options);
  EXPECT_DOUBLE_EQ(recorded["lambda_T"].as<double>(), 2.0);
  EXPECT_DOUBLE_EQ(recorded["lambda_P"].as<double>(), 0.0);
  EXPECT_DOUBLE_EQ(recorded["rotation_weight"].as<double>(), 1.0);
  const LoadedNetwork loaded = load_network(job.out, torch::Device(torch::kCPU), "lccnet");
  auto rebuilt = std::dynamic_pointer_cast<LCCNetImpl>(loaded.net);
  ASSERT_TRUE(rebuilt);
  EXPECT_DOUBLE_EQ(rebuilt->loss_settings().lambda_T, 2.0);
  EXPECT_DOUBLE_EQ(rebuilt->loss_settings().lambda_P, 0.0);
  job.resume = true;
  job.options = YAML::Load("{lambda_T: 1.0}");
  EXPECT_THROW(train_network(job, {}), ConfigError);
  job.options = YAML::Load("{lambda_P: 0.0, lambda_T: 2.0}");  // the same settings
  EXPECT_TRUE(train_network(job, {}).already_complete);
  fs::remove_all(dir);
}
