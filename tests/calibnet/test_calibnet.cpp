// CalibNet: exp map against core, the 3D spatial transformer against the camera model, loss
// gradients against finite differences, shapes, a short training run, checkpoints and the
// method registration.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>

#include "../learning/checkpoint_round_trip.hpp"
#include "../regnet/synthetic_frames.hpp"
#include "calibench/calibnet/calibnet.hpp"
#include "calibench/calibnet/lie.hpp"
#include "calibench/calibnet/losses.hpp"
#include "calibench/calibnet/spatial_transformer.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/projection.hpp"
#include "calibench/learning/learning.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::calibnet;

namespace {

torch::Tensor to_tensor(const Vec3& v) {
  return torch::tensor({v.x(), v.y(), v.z()}, torch::kDouble).view({1, 3});
}

Eigen::Matrix4d to_matrix(const torch::Tensor& T) {
  const auto c = T.to(torch::kDouble).contiguous();
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int k = 0; k < 4; ++k) M(r, k) = c[r][k].item<double>();
  return M;
}

TensorCamera tensor_camera(const CameraModel& c, torch::Dtype dtype = torch::kDouble) {
  TensorCamera t;
  t.K = torch::tensor({c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0}, dtype).view({1, 3, 3});
  t.offset = torch::tensor({c.offset.x(), c.offset.y(), c.offset.z()}, dtype).view({1, 3});
  return t;
}

fs::path temp_dir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() /
      ("calibench-test-calibnet-" + name + "-" +
       std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()));
  fs::create_directories(dir);
  return dir;
}

}  // namespace

TEST(CalibNetLie, ExpMapMatchesCore) {
  const std::vector<Vec3> phis = {Vec3(0, 0, 0),           Vec3(1e-9, -2e-9, 3e-9),
                                  Vec3(1e-5, 2e-5, -1e-5), Vec3(0.1, -0.2, 0.3),
                                  Vec3(1.0, 0.5, -2.0),    Vec3(0, 0, M_PI - 1e-3)};
  const Vec3 t(0.3, -1.2, 2.5);
  for (const auto& phi : phis) {
    const Eigen::Matrix4d T = to_matrix(make_transform(to_tensor(phi), to_tensor(t))[0]);
    EXPECT_LT((T - make_transform(phi, t).matrix()).cwiseAbs().maxCoeff(), 1e-12)
        << phi.transpose();
    Vec6 xi;
    xi << t, phi;
    const auto xi_t = torch::cat({to_tensor(t), to_tensor(phi)}, 1);
    const Eigen::Matrix4d E = to_matrix(calibnet::se3_exp(xi_t)[0]);
    // 1e-10: core's left Jacobian uses its closed form down to 1e-6 rad, where
    // (1 - cos t) / t^2 has lost about 8 digits to cancellation; ours switches at 1e-4.
    EXPECT_LT((E - calibench::se3_exp(xi).matrix()).cwiseAbs().maxCoeff(), 1e-10)
        << phi.transpose();
    // The quaternion head agrees with the rotation matrix.
    const auto q = rotation_vector_to_quaternion(to_tensor(phi));
    const Eigen::Quaterniond qe(q[0][0].item<double>(), q[0][1].item<double>(),
                                q[0][2].item<double>(), q[0][3].item<double>());
    EXPECT_LT(rotation_distance(qe.toRotationMatrix(), so3_exp(phi)), 1e-9);
  }
}

TEST(CalibNetLie, ExpMapGradientIsFiniteAtZero) {
  auto phi = torch::zeros({1, 3}, torch::kDouble).requires_grad_(true);
  const auto R = calibnet::so3_exp(phi);
  R[0][1][0].backward();  // d R_10 / d phi_z = 1 at zero
  EXPECT_TRUE(torch::isfinite(phi.grad()).all().item<bool>());
  EXPECT_NEAR(phi.grad()[0][2].item<double>(), 1.0, 1e-12);
}

TEST(SpatialTransformer, IdentityReproducesTheInputDepthMap) {
  const Frame frame = synthetic::make_frame(3);
  const CameraModel cam = frame.camera.scaled(0.25);
  const SparseImages img = project_to_images(frame.cloud, cam, frame.T_cam_lidar);
  ASSERT_GT(img.n_pixels, 200u);
  const auto depth = torch::from_blob(img.depth.data, {1, 1, cam.height, cam.width}, torch::kFloat)
                         .to(torch::kDouble);
  const auto out =
      transform_depth_map(depth, tensor_camera(cam), torch::eye(4, torch::kDouble).unsqueeze(0));
  EXPECT_LT((out - depth).abs().max().item<double>(), 1e-6);
  // Rounding in back-projection and re-projection may leave a 1e-12 share of a point on a
  // neighbour; no pixel gains a visible depth.
  EXPECT_EQ((out > 1e-6).sum().item<int64_t>(), (depth > 0).sum().item<int64_t>());
}

TEST(SpatialTransformer, MovesPointsWhereTheCameraModelSays) {
  // A camera with KITTI's baseline offset, so the offset handling is exercised too.
  const CameraModel cam = camera_preset("kitti-p2").scaled(0.1);
  ASSERT_GT(cam.offset.norm(), 0.01);
  const SE3 T = make_transform(Vec3(0.02, -0.03, 0.01), Vec3(0.1, -0.05, 0.2));
  const std::vector<std::array<double, 3>> pixels = {{40, 12, 8.0}, {90, 30, 15.0}, {20, 25, 5.5}};
  for (const auto& [u, v, z] : pixels) {
    auto depth = torch::zeros({1, 1, cam.height, cam.width}, torch::kDouble);
    depth[0][0][static_cast<int64_t>(v)][static_cast<int64_t>(u)] = z;
    const auto out = transform_depth_map(
        depth, tensor_camera(cam),
        torch::from_blob(const_cast<double*>(T.matrix().data()), {4, 4}, torch::kDouble)
            .t()
            .contiguous()
            .unsqueeze(0))[0][0];
    // Where the camera model puts the moved point.
    const Vec3 X = cam.ray_direction(u, v);  // unit ray from the camera centre
    const Vec3 p_offset = X / X.z() * z;     // point in the offset camera frame, depth z
    const Vec3 p0 = p_offset - cam.offset;   // camera-0 frame
    Eigen::Vector2d uv;
    ASSERT_TRUE(cam.project(Vec3(T * p0), uv));
    const double z_expected = (T * p0 + cam.offset).z();
    // A single point spreads bilinear weights w with sum 1: out = w z', so sum(out) = z' and
    // the weighted centroid of the pixels is its sub-pixel position.
    const auto nz = out.nonzero();
    ASSERT_GE(nz.size(0), 1);
    ASSERT_LE(nz.size(0), 4);
    double sum = 0, su = 0, sv = 0;
    for (int64_t k = 0; k < nz.size(0); ++k) {
      const auto vi = nz[k][0].item<int64_t>(), ui = nz[k][1].item<int64_t>();
      const double value = out[vi][ui].item<double>();
      sum += value;
      su += value * static_cast<double>(ui);
      sv += value * static_cast<double>(vi);
    }
    EXPECT_NEAR(sum, z_expected, 1e-9);
    EXPECT_NEAR(su / sum, uv.x(), 1e-9);
    EXPECT_NEAR(sv / sum, uv.y(), 1e-9);
  }
}

TEST(CalibNetLoss, GradientsMatchFiniteDifferences) {
  // A small case in double precision: 30 points in a 12 x 16 map, a transform near a
  // typical decalibration. Both loss terms and their sum are checked.
  const CameraModel cam = camera_preset("kitti-p0").scaled(16.0 / 1242.0);
  Rng rng(7);
  auto depth = torch::zeros({1, 1, cam.height, cam.width}, torch::kDouble);
  for (int k = 0; k < 30; ++k) {
    depth[0][0][static_cast<int64_t>(rng.below(static_cast<std::uint64_t>(cam.height)))]
         [static_cast<int64_t>(rng.below(static_cast<std::uint64_t>(cam.width)))] =
             rng.uniform(4, 20);
  }
  const auto camera = tensor_camera(cam);
  const auto T_true =
      make_transform(to_tensor(Vec3(0.01, 0.02, -0.015)), to_tensor(Vec3(0.05, -0.02, 0.03)));
  const Vec6 x0 = (Vec6() << 0.031, -0.017, 0.044, 0.12, -0.07, 0.09).finished();
  for (const std::string term : {"photometric", "chamfer", "emd", "total"}) {
    LossSettings settings;
    settings.earth_movers = term == "emd";
    settings.alpha = 0.7;
    settings.beta = 1.3;
    settings.photometric_depth_scale_m = 1.0;
    const auto eval = [&](const torch::Tensor& x) {
      const auto l = calibnet_loss(
          depth, camera, make_transform(x.narrow(1, 0, 3), x.narrow(1, 3, 3)), T_true, settings);
      return term == "photometric" ? l.photometric : term == "total" ? l.total : l.cloud;
    };
    auto x = torch::from_blob(const_cast<double*>(x0.data()), {1, 6}, torch::kDouble)
                 .clone()
                 .requires_grad_(true);
    const auto loss = eval(x);
    ASSERT_GT(loss.item<double>(), 0.0) << term;
    const auto grad = torch::autograd::grad({loss}, {x})[0];
    const double h = 1e-6;
    for (int i = 0; i < 6; ++i) {
      auto xp = x.detach().clone(), xm = x.detach().clone();
      xp[0][i] += h;
      xm[0][i] -= h;
      const double fd = (eval(xp).item<double>() - eval(xm).item<double>()) / (2 * h);
      const double g = grad[0][i].item<double>();
      EXPECT_NEAR(g, fd, 1e-5 * std::max(1.0, std::abs(fd))) << term << " parameter " << i;
    }
  }
}

TEST(CalibNetLoss, VanishesAtTheTrueCorrection) {
  const Frame frame = synthetic::make_frame(5);
  const CameraModel cam = frame.camera.scaled(0.125);
  const SparseImages img = project_to_images(frame.cloud, cam, frame.T_cam_lidar);
  const auto depth = torch::from_blob(img.depth.data, {1, 1, cam.height, cam.width}, torch::kFloat)
                         .to(torch::kDouble);
  const auto T = make_transform(to_tensor(Vec3(0.05, 0.0, -0.02)), to_tensor(Vec3(0.1, 0, 0)));
  LossSettings metres;
  metres.photometric_depth_scale_m = 1.0;
  const auto at_truth = calibnet_loss(depth, tensor_camera(cam), T, T, metres);
  EXPECT_NEAR(at_truth.total.item<double>(), 0.0, 1e-12);
  const auto off =
      calibnet_loss(depth, tensor_camera(cam), torch::eye(4, torch::kDouble).unsqueeze(0), T);
  EXPECT_GT(off.photometric.item<double>(), 1e-3);
  EXPECT_GT(off.cloud.item<double>(), 1e-3);
}

TEST(CalibNetLoss, EarthMoversSeesTranslationAlongASurfaceAndChamferBarelyDoes) {
  // A street-like cloud: a 20 m x 8 m ground grid at 0.25 m spacing (camera frame, y down).
  // Moved 0.5 m along the street (z), its Chamfer distance to itself is only the sampling
  // gap, while the Earth Mover's distance of a cloud and its translate by t is |t|^2
  // exactly (the identity plan is optimal for a translation).
  std::vector<double> xyz;
  for (int i = 0; i < 32; ++i)
    for (int k = 0; k < 8; ++k) xyz.insert(xyz.end(), {-4.0 + 0.25 * i, 1.7, 5.0 + 2.5 * k});
  const auto cloud =
      torch::from_blob(xyz.data(), {static_cast<int64_t>(xyz.size() / 3), 3}, torch::kDouble)
          .clone();
  for (const Vec3& t : {Vec3(0, 0, 0.5), Vec3(0.3, 0, 0), Vec3(0.2, -0.1, 0.4)}) {
    // In float, as training runs it.
    const auto a = (cloud + to_tensor(t).view({1, 3})).to(torch::kFloat);
    const auto b = cloud.to(torch::kFloat);
    const double emd = earth_movers_distance(a, b).item<double>();
    EXPECT_NEAR(emd, t.squaredNorm(), 0.02 * t.squaredNorm()) << t.transpose();
    EXPECT_NEAR(earth_movers_distance(b, b).item<double>(), 0.0, 1e-3);
  }
  // Slid 0.5 m along x (the grid's 0.25 m direction), every point but the two edge columns
  // lands on another grid point: Chamfer sees under a tenth of the slide's square.
  const auto slid = cloud + to_tensor(Vec3(0.5, 0, 0)).view({1, 3});
  const double chamfer = chamfer_distance(slid, cloud).item<double>();
  const double emd = earth_movers_distance(slid, cloud).item<double>();
  EXPECT_LT(chamfer, 0.1 * 0.25);
  EXPECT_NEAR(emd, 0.25, 0.005);
}

TEST(CalibNetNet, ShapesAtTinyPreset) {
  const auto config = CalibNetConfig::preset_config("tiny");
  CalibNetImpl net(config);
  const int B = 2;
  const auto rgb = torch::randn({B, 3, config.input_height, config.input_width});
  const auto lidar = torch::rand({B, 1, config.input_height, config.input_width});
  std::map<std::string, std::vector<int64_t>> expected = {
      {"depth_pooled", {B, 1, 48, 160}}, {"rgb_features", {B, 64, 2, 5}},
      {"depth_features", {B, 32, 2, 5}}, {"fused", {B, 96, 2, 5}},
      {"aggregated", {B, 48, 2, 4}},     {"fc", {B, 64}},
      {"translation", {B, 3}},           {"rotation_vector", {B, 3}}};
  for (const auto& [name, t] : net.trace(rgb, lidar)) {
    ASSERT_TRUE(expected.count(name)) << name;
    EXPECT_EQ(t.sizes().vec(), expected[name]) << name;
  }
  const auto p = net.forward(rgb, lidar);
  EXPECT_EQ(p.rotation.sizes().vec(), (std::vector<int64_t>{B, 4}));
  EXPECT_EQ(p.extras.at("transform").sizes().vec(), (std::vector<int64_t>{B, 4, 4}));
  EXPECT_LT((p.rotation.norm(2, 1) - 1).abs().max().item<float>(), 1e-5);
  // Full-width channel counts: 512 + 256 = 768 into the aggregation, 384 out of it.
  CalibNetImpl paper(CalibNetConfig::preset_config("paper"));
  EXPECT_EQ(paper.rgb->out_channels() + paper.depth->out_channels(), 768);
  EXPECT_EQ(paper.fc->options.in_features(), 384 * 2 * 4);
}

TEST(CalibNetNet, TrainingLowersValidationErrorAndCheckpointRoundTrips) {
  register_calibnet_method(methods::MethodRegistry::instance());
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
  job.architecture = "calibnet";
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
  job.out = dir / "calibnet-tiny.pt";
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
  std::cout << "calibnet tiny (medians): initial " << initial.rot_deg_median << " deg / "
            << initial.trans_cm_median << " cm -> " << final_errors.rot_deg_median << " deg / "
            << final_errors.trans_cm_median << " cm\n";
  std::cout << "calibnet tiny, mean of the last " << recent << " epochs (medians): " << rot_recent
            << " deg / " << trans_recent << " cm\n";
  // Rotation must improve clearly on the held-out scenes. Measured (mean of the last 10 epochs
  // over the initial median, AVX-512 Xeon) with seeds 11 / 12 / 13: 0.74x / 0.69x / 0.71x. Adam
  // 1e-3: at 3e-3 seed 11 did not generalise (0.97x; 0.70x / 0.60x with seeds 12 / 13), nor with
  // batch 4 (0.89x), with the Earth Mover's term (0.91x) or at 5 deg / 0.5 m (0.90x); with the
  // four training scenes of before (at 3e-3) 0.90x / 0.75x / 0.83x. Translation (0.2 m) is
  // not learned in these 180 steps: 1.03x / 1.05x / 1.10x; the Earth Mover's term, which sees
  // translation (README), doubled it (2.1x) in this budget. So translation is held to "does
  // not diverge".
  EXPECT_LT(rot_recent, 0.85 * initial.rot_deg_median);
  EXPECT_LT(trans_recent, 1.2 * initial.trans_cm_median);

  // The checkpoint is this run's last epoch: its metadata records every epoch and the final
  // validation errors the trainer reported (the weights' own round trip, every weight and
  // buffer, is CheckpointRoundTripKeepsEveryWeightAndBuffer).
  const auto loaded = learning::load_network(job.out, torch::Device(torch::kCPU), "calibnet");
  EXPECT_EQ(loaded.meta.architecture, "calibnet");
  EXPECT_EQ(loaded.meta.preset, "tiny");
  EXPECT_EQ(loaded.meta.epochs_done, job.settings.epochs);
  EXPECT_DOUBLE_EQ(loaded.meta.final_errors.rot_deg_median, final_errors.rot_deg_median);
  EXPECT_DOUBLE_EQ(loaded.meta.final_errors.trans_cm_median, final_errors.trans_cm_median);
  EXPECT_THROW(learning::load_network(job.out, torch::Device(torch::kCPU), "regnet"), DataError);

  // The method through the registry, with two refinement passes, on a held-out frame.
  YAML::Node config_node;
  config_node["weights"] = job.out.string();
  config_node["device"] = "cpu";
  config_node["iterations"] = 2;
  auto method = methods::MethodRegistry::instance().create("calibnet", config_node);
  EXPECT_EQ(method->name(), "calibnet");
  EXPECT_EQ(method->settings()["iterations"].as<int>(), 2);
  const Frame frame = synthetic::make_frame(900, 1.0);
  const SE3 T_init = DecalibrationSampler(job.range, DecalibProtocol::kUniformPerAxis, 4)
                         .perturb(frame.T_cam_lidar, 0);
  const auto estimate = methods::run_method(*method, frame, T_init, methods::Context{});
  EXPECT_TRUE(estimate.ok) << estimate.failure_reason;
  EXPECT_EQ(estimate.stages.size(), 2u);
  EXPECT_EQ(estimate.iterations, 2);
  YAML::Node bad = YAML::Clone(config_node);
  bad["iteratons"] = 3;
  EXPECT_THROW(methods::MethodRegistry::instance().create("calibnet", bad), ConfigError);
  fs::remove_all(dir);
}

TEST(CalibNetNet, CheckpointRoundTripKeepsEveryWeightAndBuffer) {
  register_calibnet_method(methods::MethodRegistry::instance());
  const fs::path dir = temp_dir("roundtrip");
  test_support::expect_checkpoint_round_trip("calibnet", "tiny", dir / "w.pt");
  fs::remove_all(dir);
}

TEST(CalibNetNet, ArchitectureSettingsReachTheLossAndUnknownKeysAreRefused) {
  register_calibnet_method(methods::MethodRegistry::instance());
  const auto& arch = learning::ArchitectureRegistry::instance().get("calibnet");
  auto net = std::dynamic_pointer_cast<CalibNetImpl>(learning::create_network(
      arch, "tiny", YAML::Load("{alpha: 2.0, beta: 0.3, chamfer_max_points: 256}")));
  ASSERT_TRUE(net);
  EXPECT_DOUBLE_EQ(net->loss_settings().alpha, 2.0);
  EXPECT_DOUBLE_EQ(net->loss_settings().beta, 0.3);
  EXPECT_EQ(net->loss_settings().chamfer_max_points, 256);
  EXPECT_FALSE(net->loss_settings().earth_movers);
  const auto resolved =
      YAML::Load(learning::resolve_architecture_options(arch, YAML::Load("{beta: 0.3}")));
  EXPECT_DOUBLE_EQ(resolved["alpha"].as<double>(), 1.0);
  EXPECT_DOUBLE_EQ(resolved["min_depth_m"].as<double>(), 0.1);
  EXPECT_THROW(learning::resolve_architecture_options(arch, YAML::Load("{lambda_T: 1}")),
               ConfigError);
  EXPECT_THROW(learning::resolve_architecture_options(arch, YAML::Load("{chamfer_max_points: 0}")),
               ConfigError);
  EXPECT_THROW(learning::resolve_architecture_options(arch, YAML::Load("{alpha: x}")), ConfigError);
}
