// Tests of the shared learning layer with two small test architectures registered here:
// "test-net" (a few convs, trainable) and "const-test" (a constant correction, for ladders).
#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/projection.hpp"
#include "calibench/learning/learning.hpp"
#include "synthetic_scene.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::learning;

namespace {

fs::path temp_dir(const std::string& name) {
  static std::atomic<int> counter{0};
  const fs::path dir =
      fs::temp_directory_path() / ("calibench_learning_" + name + "_" + std::to_string(::getpid()) +
                                   "_" + std::to_string(counter++));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

LossTerms simple_loss(const Prediction& p, const LossTarget& t) {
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

PreprocessSettings test_preprocess() {
  PreprocessSettings s;
  s.input_width = 64;
  s.input_height = 32;
  return s;
}

void register_test_architectures() {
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

std::shared_ptr<const Dataset> memory_dataset(std::uint64_t seed, std::size_t n,
                                              const std::string& name) {
  return std::make_shared<FrameListDataset>(synthetic::make_frames(seed, n, 4), name);
}

}  // namespace

TEST(Quaternion, AngleAndMatrixAgreeWithEigen) {
  const Mat3 Ra = rotation_from_euler(0.1, -0.2, 0.3);
  const Mat3 Rb = rotation_from_euler(-0.05, 0.1, 0.25);
  torch::Tensor ta, qa, tb, qb;
  se3_to_correction(make_transform(Ra, Vec3(1, 2, 3)), ta, qa);
  se3_to_correction(make_transform(Rb, Vec3(0, 0, 0)), tb, qb);
  const double angle = quaternion_angle(qa.view({1, 4}), qb.view({1, 4})).item<double>();
  EXPECT_NEAR(angle, rotation_distance(Ra, Rb), 1e-5);  // epsilon-smoothed norm
  // Sign of q does not matter.
  EXPECT_NEAR(quaternion_angle(qa.view({1, 4}), -qb.view({1, 4})).item<double>(), angle, 1e-12);
  EXPECT_NEAR(quaternion_angle(qa.view({1, 4}), qa.view({1, 4})).item<double>(), 0.0, 1e-12);
  const auto R = quaternion_to_matrix(qa.view({1, 4}))[0];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(R[i][j].item<double>(), Ra(i, j), 1e-12);
  const SE3 back = correction_to_se3(ta, qa);
  EXPECT_LT(rotation_distance(back.rotation(), Ra), 1e-9);
  EXPECT_NEAR((back.translation() - Vec3(1, 2, 3)).norm(), 0.0, 1e-12);
  // Hamilton product matches Eigen's.
  const Eigen::Quaterniond ea(Ra), eb(Rb), eab = ea * eb;
  const auto prod = quaternion_multiply(
      torch::tensor({ea.w(), ea.x(), ea.y(), ea.z()}, torch::kDouble).view({1, 4}),
      torch::tensor({eb.w(), eb.x(), eb.y(), eb.z()}, torch::kDouble).view({1, 4}));
  EXPECT_NEAR(prod[0][0].item<double>(), eab.w(), 1e-12);
  EXPECT_NEAR(prod[0][3].item<double>(), eab.z(), 1e-12);
}

TEST(Preprocess, NetworkCameraMatchesCropPadResize) {
  const CameraModel cam = camera_preset("kitti-p2");  // 1242 x 375: padded to 1280 x 384
  PreprocessSettings s;                               // to 512 x 256
  const CameraModel net = network_camera(cam, s);
  EXPECT_EQ(net.width, 512);
  EXPECT_EQ(net.height, 256);
  const Eigen::Vector3d p(1.5, -0.4, 12.0);
  Eigen::Vector2d uv, uv_net;
  ASSERT_TRUE(cam.project(p, uv));
  ASSERT_TRUE(net.project(p, uv_net));
  // cv::resize maps pixel centres as u' = (u + 0.5) * s - 0.5.
  EXPECT_NEAR(uv_net.x(), (uv.x() + 0.5) * 512.0 / 1280.0 - 0.5, 1e-9);
  EXPECT_NEAR(uv_net.y(), (uv.y() + 0.5) * 256.0 / 384.0 - 0.5, 1e-9);
  // An image larger than the pad size is centre-cropped.
  CameraModel big = cam;
  big.width = 1400;
  big.cx += 60;  // (1400 - 1280) / 2 columns are cropped on the left
  const CameraModel net_big = network_camera(big, s);
  EXPECT_NEAR(net_big.cx, net.cx, 1e-9);
}

TEST(Preprocess, LidarImageHoldsNearestDepthOverScale) {
  const CameraModel cam = camera_preset("kitti-p2");
  PreprocessSettings s;
  PointCloud cloud;
  // Two points on the same camera ray, 20 m and 40 m away, and one within 3 m of the sensor.
  const SE3 T = synthetic::kitti_like_extrinsic();
  const Eigen::Vector3d d = cam.ray_direction(700.0, 200.0);
  const Eigen::Vector3d near_cam = cam.center() + 20.0 * d, far_cam = cam.center() + 40.0 * d;
  for (const Eigen::Vector3d& pc : {near_cam, far_cam}) {
    const Eigen::Vector3d pl = T.inverse() * pc;
    cloud.points.push_back(
        {static_cast<float>(pl.x()), static_cast<float>(pl.y()), static_cast<float>(pl.z()), 1.0f});
  }
  cloud.points.push_back({1.0f, 0.5f, 0.0f, 1.0f});  // within 3 m in x and y: dropped
  std::size_t n = 0;
  const auto img = prepare_lidar(cloud, cam, T, s, &n);
  ASSERT_EQ(img.sizes(), (std::vector<int64_t>{1, 256, 512}));
  EXPECT_EQ(n, 1u);  // the far point is hidden behind the near one
  const CameraModel net = network_camera(cam, s);
  Eigen::Vector2d uv;
  ASSERT_TRUE(net.project(near_cam, uv));
  const float z = static_cast<float>((near_cam + cam.offset).z());
  EXPECT_NEAR(img[0][std::lround(uv.y())][std::lround(uv.x())].item<float>(), z / 80.0f, 1e-5);
  EXPECT_NEAR(img.sum().item<float>(), z / 80.0f, 1e-5);
  EXPECT_EQ(kept_points(cloud, s).size(), 2u);
}

TEST(Preprocess, OfficialLCCNetPipelineFollowsThePublicCode) {
  // evaluate_calib.py: depth at pixel (floor u, floor v) of the full image, the last point in
  // scan order winning (no z-buffer), zero padding, then bilinear resizing; the image
  // normalised before it is padded with zeros.
  CameraModel cam;
  cam.width = 30;
  cam.height = 15;
  cam.fx = cam.fy = 10;
  cam.cx = 15;
  cam.cy = 8;
  PointCloud cloud;
  cloud.points = {{3.5f, 0.25f, 10.0f, 0.5f},  // u 18.5, v 8.25 -> pixel (18, 8), z 10
                  {7.0f, 0.5f, 20.0f, 0.5f},   // the same pixel, farther, later: it wins
                  {1.0f, 0.5f, 10.0f, 0.5f}};  // |x|, |y| < 3 m: dropped
  PreprocessSettings s;
  s.resize = ResizeMode::kOfficialLCCNet;
  s.pad_width = s.input_width = 40;
  s.pad_height = s.input_height = 20;
  std::size_t n = 0;
  const auto full = prepare_lidar(cloud, cam, SE3::Identity(), s, &n);
  EXPECT_EQ(n, 1u);
  EXPECT_FLOAT_EQ(full[0][8][18].item<float>(), 20.0f / 80.0f);
  EXPECT_FLOAT_EQ(full.sum().item<float>(), 20.0f / 80.0f);
  // calibench's own pipeline keeps the nearest point instead.
  PreprocessSettings ours = s;
  ours.resize = ResizeMode::kProjectIntoNetworkCamera;
  EXPECT_FLOAT_EQ(prepare_lidar(cloud, cam, SE3::Identity(), ours).max().item<float>(),
                  10.0f / 80.0f);
  // Half size: output (9, 4) samples the input at (18.5, 8.5), a quarter of each neighbour.
  s.input_width = 20;
  s.input_height = 10;
  const auto half = prepare_lidar(cloud, cam, SE3::Identity(), s);
  EXPECT_FLOAT_EQ(half[0][4][9].item<float>(), 0.25f * 20.0f / 80.0f);

  // RGB: a red image; inside it the ImageNet-normalised red, in the padding exactly zero.
  s.input_width = 40;
  s.input_height = 20;
  const cv::Mat red(cam.height, cam.width, CV_8UC3, cv::Scalar(0, 0, 255));
  const auto rgb = prepare_rgb(red, s);
  EXPECT_NEAR(rgb[0][3][3].item<float>(), (1.0 - 0.485) / 0.229, 1e-5);
  EXPECT_NEAR(rgb[1][3][3].item<float>(), (0.0 - 0.456) / 0.224, 1e-5);
  EXPECT_FLOAT_EQ(rgb[0][18][35].item<float>(), 0.0f);
  EXPECT_FLOAT_EQ(rgb[2][18][35].item<float>(), 0.0f);
  // calibench's pipeline pads with black before normalising.
  EXPECT_NEAR(prepare_rgb(red, ours)[0][18][35].item<float>(), -0.485 / 0.229, 1e-5);
}

TEST(Preprocess, RgbShapeNormalisationAndJitterDeterminism) {
  PreprocessSettings s = test_preprocess();
  cv::Mat img(375, 1242, CV_8UC3, cv::Scalar(255, 0, 0));  // pure blue (BGR)
  const auto t = prepare_rgb(img, s);
  ASSERT_EQ(t.sizes(), (std::vector<int64_t>{3, 32, 64}));
  // Top-left pixel is image: R = 0, B = 1, normalised with ImageNet statistics.
  EXPECT_NEAR(t[0][0][0].item<float>(), (0.0 - 0.485) / 0.229, 1e-4);
  EXPECT_NEAR(t[2][0][0].item<float>(), (1.0 - 0.406) / 0.225, 1e-4);
  // Bottom-right is padding (zeros before normalisation).
  EXPECT_NEAR(t[2][31][63].item<float>(), (0.0 - 0.406) / 0.225, 1e-4);
  cv::Mat noise(375, 1242, CV_8UC3);
  cv::randu(noise, 0, 255);
  Rng a(5), b(5), c(6);
  const auto ja = prepare_rgb(noise, s, &a), jb = prepare_rgb(noise, s, &b),
             jc = prepare_rgb(noise, s, &c);
  EXPECT_TRUE(torch::equal(ja, jb));
  EXPECT_FALSE(torch::equal(ja, jc));
  EXPECT_FALSE(torch::equal(ja, prepare_rgb(noise, s)));
}

TEST(TrainingData, SamplesArePureFunctionsOfSeedEpochIndexAndLabelsAreConsistent) {
  TrainingDataSettings s;
  s.range = DecalibRange::from_deg_m(10, 0.5);
  s.seed = 42;
  s.preprocess = test_preprocess();
  s.loss_points = 100;
  const CalibrationDataset data({memory_dataset(1, 3, "a"), memory_dataset(2, 2, "b")}, s);
  ASSERT_EQ(data.size(), 5u);
  const auto x = data.get(3, 7), y = data.get(3, 7), z = data.get(3, 8);
  EXPECT_TRUE(x.T_init.isApprox(y.T_init, 0));
  EXPECT_TRUE(torch::equal(x.rgb, y.rgb));
  EXPECT_FALSE(x.T_init.isApprox(z.T_init, 1e-6));
  // The decalibration is the core sampler's, seeded with mix_seed(seed, epoch).
  const DecalibrationSampler sampler(s.range, s.protocol, mix_seed(42, 7));
  EXPECT_TRUE(x.T_init.isApprox(sampler.perturb(x.T_gt, 3), 1e-12));
  // The label is T_corr = T_gt T_init^-1, so T_corr * T_init = T_gt.
  const SE3 T_corr = correction_to_se3(x.translation, x.rotation);
  EXPECT_LT(rotation_distance((T_corr * x.T_init).rotation(), x.T_gt.rotation()), 1e-6);
  EXPECT_LT(((T_corr * x.T_init).translation() - x.T_gt.translation()).norm(), 1e-6);
  // Loss points are T_init * p, so the GT correction moves them to T_gt * p, in front.
  ASSERT_EQ(x.points.size(0), 100);
  const auto moved = transform_points(x.translation, x.rotation, x.points);
  EXPECT_GT(moved.select(1, 2).min().item<float>(), 0.5f);
  EXPECT_GT(x.n_lidar_pixels, 50u);
  // Sample 3 comes from the second dataset (frame 0 of seed 2): its image is that frame's, not
  // the first dataset's frame 0 or the second's frame 1.
  // (Colour jitter off, so the image tensor is the frame's own.)
  TrainingDataSettings plain_settings = s;
  plain_settings.augment = false;
  const CalibrationDataset plain({memory_dataset(1, 3, "a"), memory_dataset(2, 2, "b")},
                                 plain_settings);
  const torch::Tensor rgb3 = plain.get(3, 7).rgb;
  const Frame f = synthetic::make_frame(2, 0, 4);
  EXPECT_TRUE(torch::equal(rgb3, prepare_rgb(f.image, s.preprocess)));
  EXPECT_FALSE(torch::equal(rgb3, prepare_rgb(synthetic::make_frame(1, 0, 4).image, s.preprocess)));
  EXPECT_FALSE(torch::equal(rgb3, prepare_rgb(synthetic::make_frame(2, 1, 4).image, s.preprocess)));
  EXPECT_EQ(data.describe().size(), 2u);
}

TEST(TrainingData, LoaderOrderIsDeterministicAndCoversEveryIndex) {
  TrainingDataSettings s;
  s.range = DecalibRange::from_deg_m(5, 0.2);
  s.preprocess = test_preprocess();
  const CalibrationDataset data({memory_dataset(3, 7, "c")}, s);
  auto collect = [&](int workers, std::size_t queue) {
    LoaderSettings ls;
    ls.batch_size = 3;
    ls.workers = workers;
    ls.queue_batches = queue;
    BatchLoader loader(data, ls, 4);
    EXPECT_EQ(loader.batches(), 3u);
    std::vector<std::size_t> order;
    std::vector<std::size_t> sizes;
    while (auto b = loader.next()) {
      sizes.push_back(b->size());
      EXPECT_EQ(b->rgb.size(0), static_cast<int64_t>(b->size()));
      for (auto i : b->indices) order.push_back(i);
    }
    EXPECT_EQ(sizes.back(), 1u);
    return order;
  };
  const auto a = collect(1, 1), b = collect(3, 2);
  EXPECT_EQ(a, b);
  auto sorted = a;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(sorted, (std::vector<std::size_t>{0, 1, 2, 3, 4, 5, 6}));
}

TEST(TrainingData, LoaderRethrowsWorkerErrors) {
  class Broken : public FrameListDataset {
   public:
    using FrameListDataset::FrameListDataset;
    Frame load(std::size_t index, const LoadOptions& o) const override {
      if (index == 2) throw DataError("broken/000002.bin", "truncated scan");
      return FrameListDataset::load(index, o);
    }
  };
  TrainingDataSettings s;
  s.range = DecalibRange::from_deg_m(5, 0.2);
  s.preprocess = test_preprocess();
  const CalibrationDataset data({std::make_shared<Broken>(synthetic::make_frames(4, 4, 4), "x")},
                                s);
  LoaderSettings ls;
  ls.batch_size = 1;
  ls.shuffle = false;
  BatchLoader loader(data, ls, 0);
  EXPECT_THROW(
      {
        while (loader.next()) {
        }
      },
      DataError);
}

TEST(Checkpoint, SaveLoadRoundTripAndMismatchRefused) {
  register_test_architectures();
  const fs::path dir = temp_dir("ckpt");
  torch::manual_seed(3);
  auto net = std::make_shared<TestNet>("tiny");
  CheckpointMeta meta;
  meta.architecture = "test-net";
  meta.preset = "tiny";
  meta.input_width = 64;
  meta.input_height = 32;
  meta.range = DecalibRange::from_deg_m(10, 1.0);
  meta.seed = 9;
  meta.epochs_planned = 3;
  meta.epochs_done = 2;
  meta.final_errors.rot_deg_median = 1.25;
  meta.training_data = {"memory"};
  const fs::path file = dir / "w.pt";
  save_checkpoint(file, *net, meta);
  ASSERT_TRUE(fs::exists(file));
  ASSERT_TRUE(fs::exists(metadata_path(file)));

  const LoadedNetwork loaded = load_network(file, torch::kCPU, "test-net", "tiny");
  EXPECT_EQ(loaded.meta.epochs_done, 2);
  EXPECT_EQ(loaded.meta.seed, 9u);
  EXPECT_DOUBLE_EQ(loaded.meta.final_errors.rot_deg_median, 1.25);
  EXPECT_EQ(loaded.meta.range.label(), meta.range.label());
  auto a = module_state(*net), b = module_state(*loaded.net);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(torch::equal(a[i].second, b[i].second));

  // A different preset, architecture or input size is refused with the field named.
  TestNet other("tiny2");
  try {
    load_checkpoint(file, other, 64, 32);
    FAIL() << "preset mismatch accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("preset"), std::string::npos) << e.what();
  }
  ConstNet c;
  EXPECT_THROW(load_checkpoint(file, c, 64, 32), DataError);
  try {
    load_checkpoint(file, *net, 128, 64);
    FAIL() << "input size mismatch accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("input size"), std::string::npos) << e.what();
  }
  EXPECT_THROW(load_network(file, torch::kCPU, "lccnet"), DataError);
  // A broken sidecar names the file.
  write_file_atomic(metadata_path(file), "{\"format\": 1}");
  try {
    read_checkpoint_meta(file);
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("w.pt.json"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

TEST(Trainer, ResumeContinuesExactly) {
  register_test_architectures();
  const fs::path dir = temp_dir("resume");
  torch::set_num_threads(1);
  TrainJob job;
  job.architecture = "test-net";
  job.preset = "tiny";
  job.train = {memory_dataset(5, 6, "train")};
  job.val = {memory_dataset(6, 3, "val")};
  job.range = DecalibRange::from_deg_m(10, 0.5);
  job.settings.epochs = 3;
  job.settings.batch_size = 3;
  job.settings.workers = 2;
  job.settings.device = "cpu";
  job.settings.loss_points = 64;
  job.settings.milestones = {1};
  job.out = dir / "straight.pt";
  std::size_t progress_calls = 0;
  TrainCallbacks cb;
  cb.progress = [&](std::size_t done, std::size_t total, const std::string& what) {
    ++progress_calls;
    EXPECT_LE(done, total);
    EXPECT_NE(what.find("loss"), std::string::npos);
  };
  const TrainResult straight = train_network(job, cb);
  EXPECT_EQ(straight.epochs.size(), 3u);
  EXPECT_EQ(progress_calls, 6u);
  EXPECT_NEAR(straight.epochs[1].learning_rate, 3e-4 * 0.5, 1e-12);

  TrainJob part = job;
  part.out = dir / "resumed.pt";
  part.settings.epochs = 1;
  train_network(part, {});
  part.settings.epochs = 3;
  part.resume = true;
  const TrainResult resumed = train_network(part, {});
  EXPECT_EQ(resumed.start_epoch, 1);
  EXPECT_EQ(resumed.epochs.size(), 2u);
  const auto a = load_network(straight.checkpoint, torch::kCPU);
  const auto b = load_network(resumed.checkpoint, torch::kCPU);
  auto sa = module_state(*a.net), sb = module_state(*b.net);
  for (std::size_t i = 0; i < sa.size(); ++i) {
    EXPECT_TRUE(torch::allclose(sa[i].second, sb[i].second, 0, 1e-7)) << sa[i].first;
  }
  EXPECT_DOUBLE_EQ(straight.meta.final_errors.rot_deg_mean, resumed.meta.final_errors.rot_deg_mean);
  EXPECT_EQ(b.meta.epochs_done, 3);
  // The CSV has one row per epoch plus the header.
  std::ifstream csv(resumed.checkpoint.string() + ".csv");
  int lines = 0;
  for (std::string l; std::getline(csv, l);) ++lines;
  EXPECT_EQ(lines, 4);

  // A kill between the files of one epoch's save. FILE.optim is written first and is what a
  // resume continues from: (a) killed after FILE.optim of epoch 2, before FILE and FILE.json
  // (they still hold epoch 1) and with a row cut short in the CSV; (b) killed after the CSV
  // row of epoch 2, before any state file. Both resume to the uninterrupted weights.
  const auto copy_set = [](const fs::path& from, const fs::path& to) {
    for (const char* ext : {"", ".json", ".optim", ".csv"}) {
      fs::copy_file(from.string() + ext, to.string() + ext, fs::copy_options::overwrite_existing);
    }
  };
  TrainJob killed = job;
  killed.out = dir / "killed.pt";
  killed.settings.epochs = 1;
  train_network(killed, {});
  copy_set(killed.out, dir / "epoch1.pt");
  killed.resume = true;
  killed.settings.epochs = 2;
  train_network(killed, {});
  copy_set(killed.out, dir / "epoch2.pt");
  for (int kase = 0; kase < 2; ++kase) {
    SCOPED_TRACE(kase == 0 ? "killed before FILE and FILE.json" : "killed before FILE.optim");
    copy_set(dir / "epoch2.pt", killed.out);
    for (const char* ext : kase == 0 ? std::vector<const char*>{"", ".json"}
                                     : std::vector<const char*>{"", ".json", ".optim"}) {
      fs::copy_file((dir / "epoch1.pt").string() + ext, killed.out.string() + ext,
                    fs::copy_options::overwrite_existing);
    }
    if (kase == 0) {
      std::ofstream(killed.out.string() + ".csv", std::ios::app) << "1";
    }
    killed.settings.epochs = 3;
    const TrainResult r = train_network(killed, {});
    EXPECT_EQ(r.start_epoch, kase == 0 ? 2 : 1);
    const auto k = load_network(killed.out, torch::kCPU);
    EXPECT_EQ(k.meta.epochs_done, 3);
    auto sk = module_state(*k.net);
    ASSERT_EQ(sk.size(), sa.size());
    for (std::size_t i = 0; i < sa.size(); ++i) {
      EXPECT_TRUE(torch::allclose(sa[i].second, sk[i].second, 0, 1e-7)) << sa[i].first;
    }
    std::ifstream rows(killed.out.string() + ".csv");
    std::vector<int> epochs;
    std::string row;
    std::getline(rows, row);
    while (std::getline(rows, row)) epochs.push_back(std::atoi(row.c_str()));
    EXPECT_EQ(epochs, (std::vector<int>{1, 2, 3}));
  }

  // Resuming a finished run does nothing; resuming with another range is refused.
  EXPECT_TRUE(train_network(part, {}).already_complete);
  part.range = DecalibRange::from_deg_m(5, 0.5);
  EXPECT_THROW(train_network(part, {}), ConfigError);
  fs::remove_all(dir);
}

TEST(Trainer, ScheduleWeightDecayAndClippingReachTheOptimizer) {
  register_test_architectures();
  const fs::path dir = temp_dir("optim");
  torch::set_num_threads(1);
  TrainJob job;
  job.architecture = "test-net";
  job.preset = "tiny";
  job.train = {memory_dataset(5, 6, "train")};
  job.range = DecalibRange::from_deg_m(10, 0.5);
  job.settings.batch_size = 3;
  job.settings.workers = 1;
  job.settings.device = "cpu";
  job.settings.loss_points = 64;
  job.settings.augment = false;
  // Cosine: lr at epoch e of E is min + (lr - min) (1 + cos(pi e / (E - 1))) / 2.
  job.settings.epochs = 3;
  job.settings.learning_rate = 1e-3;
  job.settings.min_learning_rate = 1e-5;
  job.settings.schedule = LrSchedule::kCosine;
  job.out = dir / "cosine.pt";
  const TrainResult cosine = train_network(job, {});
  ASSERT_EQ(cosine.epochs.size(), 3u);
  EXPECT_NEAR(cosine.epochs[0].learning_rate, 1e-3, 1e-12);
  EXPECT_NEAR(cosine.epochs[1].learning_rate, 1e-5 + 0.5 * (1e-3 - 1e-5), 1e-12);
  EXPECT_NEAR(cosine.epochs[2].learning_rate, 1e-5, 1e-12);

  // One epoch each from the same initial weights (same seed): lr 1e-12 keeps them (Adam's
  // steps are about lr, and lr must be positive); a gradient
  // clipped to 1e-12 moves Adam's steps far below eps; weight decay changes the result.
  job.settings.epochs = 1;
  job.settings.schedule = LrSchedule::kConstant;
  auto weights_after = [&](double lr, double clip, double decay, const std::string& name) {
    TrainJob j = job;
    j.settings.learning_rate = lr;
    j.settings.grad_clip_norm = clip;
    j.settings.weight_decay = decay;
    j.out = dir / name;
    train_network(j, {});
    return module_state(*load_network(j.out, torch::kCPU).net);
  };
  const StateDict initial = weights_after(1e-12, 2.0, 0.0, "initial.pt");
  const StateDict clipped = weights_after(1e-2, 1e-12, 0.0, "clipped.pt");
  const StateDict plain = weights_after(1e-2, 2.0, 0.0, "plain.pt");
  const StateDict decayed = weights_after(1e-2, 2.0, 10.0, "decayed.pt");
  auto max_change = [](const StateDict& a, const StateDict& b) {
    double m = 0.0;
    for (std::size_t k = 0; k < a.size(); ++k) {
      m = std::max(m, (a[k].second - b[k].second).abs().max().item<double>());
    }
    return m;
  };
  EXPECT_LT(max_change(initial, clipped), 1e-4);
  EXPECT_GT(max_change(initial, plain), 1e-3);
  EXPECT_GT(max_change(plain, decayed), 1e-4);
  fs::remove_all(dir);
}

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
