// The classical targetless baselines (methods/edges, methods/mutual_info) and the refinement
// stage (methods::RefinedMethod, `refine:` in sweep specs).
#include <gtest/gtest.h>

#include <cmath>

#include "analytic_scene.hpp"
#include "calibench/core/error.hpp"
#include "calibench/edges/edges.hpp"
#include "calibench/methods/builtin.hpp"
#include "calibench/methods/refined.hpp"
#include "calibench/mutual_info/mutual_info.hpp"
#include "calibench/render/generate.hpp"
#include "calibench/validate/spec.hpp"

namespace calibench {
namespace {

constexpr double kDeg = M_PI / 180.0;

struct Errors {
  double rot_deg, trans_cm;
};
Errors errors(const SE3& T, const SE3& T_gt) {
  return {rotation_distance(T.linear(), T_gt.linear()) / kDeg,
          (T.translation() - T_gt.translation()).norm() * 100};
}

// T_gt disturbed by a rotation of `deg` about a fixed mixed axis and `m` along another.
SE3 disturbed(const SE3& T_gt, double deg, double m, int variant = 0) {
  const Vec3 axes[4] = {Vec3(1, 2, -1), Vec3(-2, 1, 1), Vec3(1, -1, 2), Vec3(2, 2, 1)};
  const Vec3 dirs[4] = {Vec3(1, -1, 1), Vec3(1, 1, -2), Vec3(-1, 2, 1), Vec3(2, -1, -1)};
  const Vec3 axis = axes[variant % 4].normalized(), dir = dirs[variant % 4].normalized();
  return make_transform(so3_exp(deg * kDeg * axis), m * dir) * T_gt;
}

struct Scene {
  testing::AnalyticScene scene = testing::AnalyticScene::street();
  SE3 T_gt = testing::kitti_like_extrinsic();
  CameraModel camera = testing::analytic_camera();
  std::vector<Frame> frames;
  explicit Scene(int n = 3) {
    for (int k = 0; k < n; ++k) frames.push_back(scene.frame(-1.5 * k, T_gt, camera));
  }
  std::vector<const Frame*> all() const {
    std::vector<const Frame*> out;
    for (const Frame& f : frames) out.push_back(&f);
    return out;
  }
  methods::Context joint() const {
    methods::Context c;
    for (std::size_t k = 1; k < frames.size(); ++k) c.extra_frames.push_back(&frames[k]);
    return c;
  }
};

const Scene& shared_scene() {
  static const Scene scene(3);
  return scene;
}

// ---------------------------------------------------------------- edges: building blocks

TEST(EdgesFeatures, DepthEdgesLieOnTheForegroundSideOfEachDiscontinuity) {
  // One ring: a wall at 20 m with a board at 10 m in the middle of it (azimuths -2..2 deg).
  PointCloud cloud;
  for (int k = -50; k <= 50; ++k) {
    const double az = k * 0.2 * kDeg;
    const double r = std::abs(k) <= 10 ? 10.0 : 20.0;
    cloud.points.push_back({static_cast<float>(r * std::cos(az)),
                            static_cast<float>(r * std::sin(az)), 0.f, 0.5f});
  }
  // Between the rays (the default): the board's outline lies between its outermost return
  // (+-2.0 deg) and the wall's next one (+-2.2 deg), so the edge point is at +-2.1 deg, at
  // the board's range.
  const auto edges = edges::lidar_edge_points(cloud, edges::EdgeSettings{});
  ASSERT_EQ(edges.size(), 2u);
  for (const auto& e : edges) {
    EXPECT_NEAR(e.p_lidar.norm(), 10.0, 1e-4);
    EXPECT_NEAR(std::abs(std::atan2(e.p_lidar.y(), e.p_lidar.x())), 2.1 * kDeg, 1e-6);
    EXPECT_NEAR(e.weight, std::sqrt(10.0), 1e-4);  // L&T: step^0.5
  }
  // L&T's own placement: the outermost returns themselves.
  edges::EdgeSettings at_return;
  at_return.edge_between_rays = false;
  const auto returns = edges::lidar_edge_points(cloud, at_return);
  ASSERT_EQ(returns.size(), 2u);
  for (const auto& e : returns) {
    EXPECT_NEAR(e.p_lidar.norm(), 10.0, 1e-4);
    EXPECT_NEAR(std::abs(std::atan2(e.p_lidar.y(), e.p_lidar.x())), 2.0 * kDeg, 1e-6);
    EXPECT_NEAR(e.weight, std::sqrt(10.0), 1e-4);
  }
  // A one-return pole (both neighbours further): an outline on each side of it.
  PointCloud pole;
  for (int k = -5; k <= 5; ++k) {
    const double az = k * 0.2 * kDeg, r = k == 0 ? 5.0 : 15.0;
    pole.points.push_back({static_cast<float>(r * std::cos(az)),
                           static_cast<float>(r * std::sin(az)), 0.f, 0.5f});
  }
  EXPECT_EQ(edges::lidar_edge_points(pole, edges::EdgeSettings{}).size(), 2u);
  EXPECT_EQ(edges::lidar_edge_points(pole, at_return).size(), 1u);
}

TEST(EdgesFeatures, InverseDistanceTransformDecaysByGammaPerPixel) {
  cv::Mat e = cv::Mat::zeros(21, 21, CV_64F);
  e.at<double>(10, 10) = 1.0;
  const cv::Mat d = edges::inverse_distance_transform(e, 1.0 / 3, 0.9);
  EXPECT_NEAR(d.at<double>(10, 10), 1.0, 1e-12);
  EXPECT_NEAR(d.at<double>(10, 13), (2.0 / 3) * std::pow(0.9, 3), 1e-12);
  EXPECT_NEAR(d.at<double>(12, 13), (2.0 / 3) * std::pow(0.9, 5), 1e-12);  // L1 distance
}

// ---------------------------------------------------------------- edges: the objective

TEST(EdgesObjective, CostIsLowestAtGroundTruthOnTheAnalyticScene) {
  const Scene& s = shared_scene();
  const edges::EdgeObjective obj(s.all(), s.T_gt, edges::EdgeSettings{});
  ASSERT_TRUE(obj.failure().empty()) << obj.failure();
  const int fine = obj.levels() - 1;
  const double c_gt = obj.cost(s.T_gt, fine);
  for (int v = 0; v < 4; ++v) {
    EXPECT_LT(c_gt, obj.cost(disturbed(s.T_gt, 0.5, 0.0, v), fine)) << v;
    EXPECT_LT(c_gt, obj.cost(disturbed(s.T_gt, 0.0, 0.05, v), fine)) << v;
  }
}

TEST(EdgesObjective, DerivativesMatchFiniteDifferences) {
  const Scene& s = shared_scene();
  const edges::EdgeObjective obj(s.all(), disturbed(s.T_gt, 1.0, 0.1), edges::EdgeSettings{});
  ASSERT_TRUE(obj.failure().empty()) << obj.failure();
  for (int level : {0, obj.levels() - 2}) {
    const double x[6] = {0.01, -0.02, 0.015, 0.002, -0.003, 0.001};
    double g[6];
    obj.cost(x, level, g);
    for (int k = 0; k < 6; ++k) {
      const double h = k < 3 ? 1e-5 : 1e-6;
      double xp[6], xm[6];
      std::copy(x, x + 6, xp);
      std::copy(x, x + 6, xm);
      xp[k] += h;
      xm[k] -= h;
      const double fd = (obj.cost(xp, level) - obj.cost(xm, level)) / (2 * h);
      EXPECT_NEAR(g[k], fd, 1e-3 * std::max(1.0, std::abs(fd))) << "level " << level << " axis " << k;
    }
  }
}

TEST(EdgesMethod, RecoversTheAnalyticOptimumJointly) {
  const Scene& s = shared_scene();
  const SE3 T_init = disturbed(s.T_gt, 2.0, 0.2);
  // From 2 deg / 20 cm. The scene's camera is small (f = 240 px): a pixel is 0.24 deg, and 4
  // to 8 cm at the boards' 10 to 20 m. Reached: 0.37 deg / 6.1 cm with the edge points
  // between the rays (the default), 0.25 deg / 5.0 cm with L&T's points at the returns; on the
  // generated street the order is the other way round (0.14 deg / 4.2 cm against 0.20 deg /
  // 6.0 cm, methods/edges/README.md).
  for (const bool between : {true, false}) {
    edges::EdgeSettings settings;
    settings.edge_between_rays = between;
    edges::EdgeMethod method{settings};
    const methods::Estimate est = methods::run_method(method, s.frames[0], T_init, s.joint());
    ASSERT_TRUE(est.ok) << est.failure_reason;
    const Errors e = errors(est.T_est, s.T_gt);
    EXPECT_LT(e.rot_deg, between ? 0.45 : 0.35) << between;
    EXPECT_LT(e.trans_cm, 7.0) << between;
    ASSERT_EQ(est.stages.size(), 4u);  // one per level
    EXPECT_EQ(est.stages.back().name, "edges");
    EXPECT_EQ(est.diagnostics.at("frames"), 3.0);
  }
}

TEST(EdgesMethod, JointFitBeatsSingleFrameFits) {
  const Scene& s = shared_scene();
  edges::EdgeMethod method{edges::EdgeSettings{}};
  double single = 0, joint = 0;
  for (int v = 0; v < 4; ++v) {
    const SE3 T_init = disturbed(s.T_gt, 2.0, 0.2, v);
    const auto one = methods::run_method(method, s.frames[0], T_init, {});
    const auto all = methods::run_method(method, s.frames[0], T_init, s.joint());
    ASSERT_TRUE(all.ok) << all.failure_reason;
    const Errors e1 = one.ok ? errors(one.T_est, s.T_gt) : Errors{2.0, 20.0};
    const Errors ej = errors(all.T_est, s.T_gt);
    single += e1.rot_deg / 0.1 + e1.trans_cm;  // 0.1 deg weighs as 1 cm
    joint += ej.rot_deg / 0.1 + ej.trans_cm;
  }
  EXPECT_LT(joint, single);
}

TEST(EdgesFeatures, EdgePointsCarryTheirFiringTimeFromTheAzimuth) {
  // A clockwise head facing forward at the image time: points to the left (positive azimuth)
  // were fired before it, points to the right after, a quarter turn being a quarter period.
  edges::EdgeSettings settings;
  settings.sweep_period_s = 0.1;
  const auto points = edges::lidar_edge_points(shared_scene().frames[0].cloud, settings);
  ASSERT_GT(points.size(), 100u);
  for (const edges::EdgePoint& e : points) {
    const double az = std::atan2(e.p_lidar.y(), e.p_lidar.x());
    EXPECT_NEAR(e.dt, -az / (2 * M_PI) * 0.1, 1e-9);
  }
}

// Raw scans of the analytic street from a rig driving at 12 m/s (a point at the image's side
// was fired 12 ms from the image, 15 cm from where the head faced forward), with the dataset's
// ego velocity as an odometry sequence with poses gives it.
struct DrivingScene {
  static constexpr double kSpeed = 12.0;
  testing::AnalyticScene scene = testing::AnalyticScene::street();
  SE3 T_gt = testing::kitti_like_extrinsic();
  std::vector<Frame> frames;
  DrivingScene() {
    for (int k = 0; k < 3; ++k) {
      frames.push_back(scene.frame(-1.5 * k, T_gt, testing::analytic_camera(), kSpeed));
      frames.back().velocity_cam = T_gt.linear() * Vec3(kSpeed, 0, 0);
    }
  }
  methods::Context joint() const {
    methods::Context c;
    for (std::size_t k = 1; k < frames.size(); ++k) c.extra_frames.push_back(&frames[k]);
    return c;
  }
};

// Mean translation errors (cm) of `with` and `without` over `starts` starts 2 deg / 20 cm
// away on the driving scene; every fit must succeed. `check` sees each pair of estimates.
template <typename Check>
std::pair<double, double> mean_trans_cm(const DrivingScene& s, methods::Method& with,
                                        methods::Method& without, int starts, Check check) {
  double a_cm = 0, b_cm = 0;
  for (int v = 0; v < starts; ++v) {
    const SE3 T_init = disturbed(s.T_gt, 2.0, 0.2, v);
    const methods::Estimate a = methods::run_method(with, s.frames[0], T_init, s.joint());
    const methods::Estimate b = methods::run_method(without, s.frames[0], T_init, s.joint());
    EXPECT_TRUE(a.ok && b.ok) << a.failure_reason << " / " << b.failure_reason;
    check(a, b);
    a_cm += errors(a.T_est, s.T_gt).trans_cm / starts;
    b_cm += errors(b.T_est, s.T_gt).trans_cm / starts;
  }
  return {a_cm, b_cm};
}

TEST(EdgesMethod, TheKnownEgoVelocityUndoesTheRollingSweep) {
  const DrivingScene s;
  edges::EdgeSettings none;
  none.ego_motion = "none";
  edges::EdgeMethod with{edges::EdgeSettings{}}, without{none};
  const auto [known_cm, none_cm] =
      mean_trans_cm(s, with, without, 4, [](const methods::Estimate& a, const methods::Estimate& b) {
        EXPECT_NEAR(a.diagnostics.at("ego_speed_mps_2"), DrivingScene::kSpeed, 1e-9);
        EXPECT_EQ(b.diagnostics.count("ego_speed_mps_0"), 0u);
      });
  EXPECT_LT(known_cm, none_cm);
  EXPECT_LT(known_cm, 7.0);  // as the standing rig's bound (RecoversTheAnalyticOptimumJointly)
}

TEST(EdgesMethod, FittedEgoSpeedIsReportedPerFrame) {
  // "fit" with no ego velocity in the frames: one speed per frame, within its bound.
  const Scene& s = shared_scene();
  edges::EdgeSettings fit;
  fit.ego_motion = "fit";
  fit.max_ego_speed_mps = 5.0;
  edges::EdgeMethod method{fit};
  const methods::Estimate est =
      methods::run_method(method, s.frames[0], disturbed(s.T_gt, 1.0, 0.05), s.joint());
  ASSERT_TRUE(est.ok) << est.failure_reason;
  for (int k = 0; k < 3; ++k) {
    const double v = est.diagnostics.at("ego_speed_mps_" + std::to_string(k));
    EXPECT_LE(std::abs(v), 5.0 + 1e-9) << k;
  }
}

TEST(MutualInfoMethod, TheKnownEgoVelocityUndoesTheRollingSweep) {
  const DrivingScene s;
  mutual_info::MutualInfoSettings none;
  none.ego_motion = "none";
  mutual_info::MutualInfoMethod with{mutual_info::MutualInfoSettings{}}, without{none};
  const auto [known_cm, none_cm] =
      mean_trans_cm(s, with, without, 2, [](const methods::Estimate&, const methods::Estimate&) {});
  EXPECT_LT(known_cm, none_cm);
}

// ---------------------------------------------------------------- edges: failures

TEST(EdgesMethod, TooFewEdgePointsIsARecordedFailure) {
  const Scene& s = shared_scene();
  Frame flat = s.frames[0];
  flat.cloud = PointCloud{};
  for (int k = 0; k < 200; ++k)  // ground only: no depth discontinuity
    flat.cloud.points.push_back({static_cast<float>(5 + 0.05 * k), 0.f, -1.7f, 0.4f});
  edges::EdgeMethod method{edges::EdgeSettings{}};
  const auto est = methods::run_method(method, flat, s.T_gt, {});
  EXPECT_FALSE(est.ok);
  EXPECT_NE(est.failure_reason.find("too few edge points"), std::string::npos)
      << est.failure_reason;
}

TEST(EdgesMethod, ImageWithoutEdgesIsAFlatCost) {
  const Scene& s = shared_scene();
  Frame blank = s.frames[0];
  blank.image = cv::Mat(blank.image.size(), CV_8UC3, cv::Scalar(128, 128, 128));
  edges::EdgeMethod method{edges::EdgeSettings{}};
  const auto est = methods::run_method(method, blank, s.T_gt, {});
  EXPECT_FALSE(est.ok);
  EXPECT_NE(est.failure_reason.find("flat cost"), std::string::npos) << est.failure_reason;
}

TEST(EdgesMethod, UnconvergedSolveIsARecordedFailure) {
  const Scene& s = shared_scene();
  edges::EdgeSettings settings;
  settings.levels = 1;
  settings.max_iterations = 1;
  edges::EdgeMethod method{settings};
  const auto est = methods::run_method(method, s.frames[0], disturbed(s.T_gt, 2.0, 0.2), {});
  EXPECT_FALSE(est.ok);
  EXPECT_NE(est.failure_reason.find("did not converge"), std::string::npos)
      << est.failure_reason;
}

TEST(EdgesMethod, ACorrectionBeyondTheAcceptedRangeIsARecordedDivergence) {
  const Scene& s = shared_scene();
  edges::EdgeSettings settings;
  settings.max_correction_deg = 0.5;  // the start is 2 deg away: the fit must move further
  edges::EdgeMethod method{settings};
  const SE3 T_init = disturbed(s.T_gt, 2.0, 0.2);
  const auto est = methods::run_method(method, s.frames[0], T_init, s.joint());
  EXPECT_FALSE(est.ok);
  EXPECT_NE(est.failure_reason.find("diverged on level "), std::string::npos)
      << est.failure_reason;  // checked after every level, named in the reason
  EXPECT_TRUE(est.T_est.isApprox(T_init));
  // The failure keeps what was learnt: the levels it ran and the diagnostics.
  EXPECT_GE(est.stages.size(), 1u);
  EXPECT_GT(est.diagnostics.at("edge_points_in_view"), 60.0);
  EXPECT_EQ(est.diagnostics.count("correction_rot_deg"), 1u);
  // Told the range (knows_range), the bound is a multiple of it instead.
  methods::Context told = s.joint();
  told.max_rotation_rad = 2.0 * kDeg;
  told.max_translation_m = 0.2;
  const auto ok = methods::run_method(method, s.frames[0], T_init, told);
  EXPECT_TRUE(ok.ok) << ok.failure_reason;
}

TEST(EdgesSettings, UnknownKeysAndBadValuesAreRejected) {
  methods::register_builtin_methods();
  auto& reg = methods::MethodRegistry::instance();
  EXPECT_THROW(reg.create("edges", YAML::Load("{levles: 3}")), ConfigError);
  EXPECT_THROW(reg.create("edges", YAML::Load("{idt_gamma: 1.5}")), ConfigError);
  EXPECT_THROW(reg.create("edges", YAML::Load("{ego_motion: sometimes}")), ConfigError);
  EXPECT_THROW(reg.create("edges", YAML::Load("{sweep_period_s: 0}")), ConfigError);
  EXPECT_THROW(reg.create("mutual_info", YAML::Load("{ego_motion: fit}")), ConfigError);
  const auto m = reg.create("edges", YAML::Load("{levels: 2, ego_motion: fit}"));
  EXPECT_EQ(m->settings()["levels"].as<int>(), 2);
  EXPECT_EQ(m->settings()["ego_motion"].as<std::string>(), "fit");
}

// ---------------------------------------------------------------- mutual information

TEST(MutualInfoHistogram, AnalyticCasesAndDerivative) {
  // b a copy of a: MI = H(b); b independent of a: MI near 0.
  std::vector<double> a, b_same, b_indep;
  for (int i = 0; i < 4000; ++i) {
    a.push_back((i * 7 % 31) * 1.0);
    b_same.push_back(a.back());
    b_indep.push_back((i / 31 % 31) * 1.0);
  }
  const auto same = mutual_info::parzen_mutual_information(a, b_same, 32);
  const auto indep = mutual_info::parzen_mutual_information(a, b_indep, 32);
  EXPECT_GT(same.mi, 0.5 * same.entropy_b);
  EXPECT_LT(indep.mi, 0.05 * same.mi);
  EXPECT_NEAR(same.mi, same.entropy_a + same.entropy_b - same.joint_entropy, 1e-12);

  // d MI / d b_i and d H / d b_i against central differences, off the bin centres.
  std::vector<double> b;
  for (std::size_t i = 0; i < a.size(); ++i) b.push_back(std::fmod(a[i] * 0.7 + 0.37 * (i % 5), 30.0));
  std::vector<double> d_mi, d_h;
  mutual_info::parzen_mutual_information(a, b, 32, &d_mi, &d_h);
  for (std::size_t i : {3u, 100u, 2500u}) {
    const double h = 1e-5;
    auto bp = b, bm = b;
    bp[i] += h;
    bm[i] -= h;
    const auto sp = mutual_info::parzen_mutual_information(a, bp, 32);
    const auto sm = mutual_info::parzen_mutual_information(a, bm, 32);
    EXPECT_NEAR(d_mi[i], (sp.mi - sm.mi) / (2 * h), 1e-7);
    EXPECT_NEAR(d_h[i], (sp.joint_entropy - sm.joint_entropy) / (2 * h), 1e-7);
  }
}

TEST(MutualInfoObjective, CostIsLowestAtGroundTruthOnTheAnalyticScene) {
  const Scene& s = shared_scene();
  const mutual_info::MutualInfoObjective obj(s.all(), s.T_gt, mutual_info::MutualInfoSettings{});
  ASSERT_TRUE(obj.failure().empty()) << obj.failure();
  const int fine = obj.levels() - 1;
  const double c_gt = obj.cost(s.T_gt, fine);
  for (int v = 0; v < 4; ++v) {
    EXPECT_LT(c_gt, obj.cost(disturbed(s.T_gt, 0.5, 0.0, v), fine)) << v;
    EXPECT_LT(c_gt, obj.cost(disturbed(s.T_gt, 0.0, 0.05, v), fine)) << v;
  }
}

TEST(MutualInfoObjective, DerivativesMatchFiniteDifferences) {
  const Scene& s = shared_scene();
  for (const char* objective : {"mi", "nid"}) {
    const auto settings =
        mutual_info::mutual_info_settings_from_yaml(YAML::Load(std::string("{objective: ") +
                                                                objective + "}"));
    const mutual_info::MutualInfoObjective obj(s.all(), disturbed(s.T_gt, 1.0, 0.1), settings);
    ASSERT_TRUE(obj.failure().empty()) << obj.failure();
    const double x[6] = {0.01, -0.02, 0.015, 0.002, -0.003, 0.001};
    double g[6];
    obj.cost(x, 0, g);
    for (int k = 0; k < 6; ++k) {
      const double h = k < 3 ? 1e-5 : 1e-6;
      double xp[6], xm[6];
      std::copy(x, x + 6, xp);
      std::copy(x, x + 6, xm);
      xp[k] += h;
      xm[k] -= h;
      const double fd = (obj.cost(xp, 0) - obj.cost(xm, 0)) / (2 * h);
      EXPECT_NEAR(g[k], fd, 1e-3 * std::max(1.0, std::abs(fd))) << objective << " axis " << k;
    }
  }
}

TEST(MutualInfoMethod, RecoversTheAnalyticOptimumJointly) {
  const Scene& s = shared_scene();
  mutual_info::MutualInfoMethod method{mutual_info::MutualInfoSettings{}};
  const SE3 T_init = disturbed(s.T_gt, 2.0, 0.2);
  const auto est = methods::run_method(method, s.frames[0], T_init, s.joint());
  ASSERT_TRUE(est.ok) << est.failure_reason;
  const Errors e = errors(est.T_est, s.T_gt);  // reached: 0.16 deg / 3.8 cm (a pixel: 0.24 deg)
  EXPECT_LT(e.rot_deg, 0.3);
  EXPECT_LT(e.trans_cm, 5.0);
}

TEST(MutualInfoMethod, JointFitBeatsSingleFrameFits) {
  const Scene& s = shared_scene();
  mutual_info::MutualInfoMethod method{mutual_info::MutualInfoSettings{}};
  double single = 0, joint = 0;
  for (int v = 0; v < 4; ++v) {
    const SE3 T_init = disturbed(s.T_gt, 2.0, 0.2, v);
    const auto one = methods::run_method(method, s.frames[0], T_init, {});
    const auto all = methods::run_method(method, s.frames[0], T_init, s.joint());
    ASSERT_TRUE(all.ok) << all.failure_reason;
    const Errors e1 = one.ok ? errors(one.T_est, s.T_gt) : Errors{2.0, 20.0};
    const Errors ej = errors(all.T_est, s.T_gt);
    single += e1.rot_deg / 0.1 + e1.trans_cm;
    joint += ej.rot_deg / 0.1 + ej.trans_cm;
  }
  EXPECT_LT(joint, single);
}

TEST(MutualInfoMethod, ConstantReflectivityIsAFlatCost) {
  const Scene& s = shared_scene();
  Frame f = s.frames[0];
  for (auto& p : f.cloud.points) p.intensity = 0.5f;
  mutual_info::MutualInfoMethod method{mutual_info::MutualInfoSettings{}};
  const auto est = methods::run_method(method, f, s.T_gt, {});
  EXPECT_FALSE(est.ok);
  EXPECT_NE(est.failure_reason.find("flat cost"), std::string::npos) << est.failure_reason;
}

TEST(MutualInfoMethod, NoOverlapIsARecordedFailure) {
  const Scene& s = shared_scene();
  // Turned round: every point lies behind the camera.
  const SE3 T_away = make_transform(so3_exp(Vec3(0, M_PI, 0)), Vec3::Zero()) * s.T_gt;
  mutual_info::MutualInfoMethod method{mutual_info::MutualInfoSettings{}};
  const auto est = methods::run_method(method, s.frames[0], T_away, {});
  EXPECT_FALSE(est.ok);
  EXPECT_NE(est.failure_reason.find("too little overlap"), std::string::npos)
      << est.failure_reason;
}

TEST(MutualInfoMethod, UnconvergedSolveIsARecordedFailure) {
  const Scene& s = shared_scene();
  mutual_info::MutualInfoSettings settings;
  settings.levels = 1;
  settings.max_iterations = 1;
  mutual_info::MutualInfoMethod method{settings};
  const auto est = methods::run_method(method, s.frames[0], disturbed(s.T_gt, 2.0, 0.2), {});
  EXPECT_FALSE(est.ok);
  EXPECT_NE(est.failure_reason.find("did not converge"), std::string::npos)
      << est.failure_reason;
}

// ---------------------------------------------------------------- a generated frame

TEST(ClassicalOnGeneratedFrame, CostsAreLowestAtGroundTruth) {
  // Three frames of the generator's default street (KITTI-like camera and HDL-64E, raw scans
  // from a rig driving at 8 m/s), 0.3 s apart, with their ego velocity: the joint costs are
  // lower at the ground truth than at starts 2 deg / 20 cm and 2 deg away. (Without the
  // velocity, ego_motion "none", one 2 deg / 20 cm start had the lower edge cost: 404.3
  // against 406.0, the sweep's shear; methods/edges/README.md.)
  render::GenerateSettings gs = render::generate_preset("default");
  gs.frame_interval_s = 0.3;
  const render::SequenceGenerator generator(gs);
  std::vector<Frame> frames(3);
  std::vector<render::GeneratedFrame> generated;
  std::vector<const Frame*> all;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    generated.push_back(generator.frame(k, 2));
    frames[k].image = generated[k].image;
    frames[k].cloud = generated[k].cloud;
    frames[k].camera = generator.camera();
    frames[k].T_cam_lidar = generator.T_cam_lidar();
    all.push_back(&frames[k]);
  }
  // The ego velocity as the written sequence's poses.txt gives it (central differences).
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const render::GeneratedFrame& a = generated[k == 0 ? 0 : k - 1];
    const render::GeneratedFrame& b = generated[std::min(k + 1, frames.size() - 1)];
    const Vec3 v_world = (b.T_world_cam.translation() - a.T_world_cam.translation()) /
                         (b.image_time_s - a.image_time_s);
    frames[k].velocity_cam = generated[k].T_world_cam.linear().transpose() * v_world;
    EXPECT_NEAR(frames[k].velocity_cam->norm(), 8.0, 0.5);  // the street preset's 8 m/s
  }
  const Frame& f = frames[0];
  const SE3& T_gt = f.T_cam_lidar;
  const edges::EdgeObjective eo(all, T_gt, edges::EdgeSettings{});
  ASSERT_TRUE(eo.failure().empty()) << eo.failure();
  const mutual_info::MutualInfoObjective mo(all, T_gt, mutual_info::MutualInfoSettings{});
  ASSERT_TRUE(mo.failure().empty()) << mo.failure();
  const int ef = eo.levels() - 1, mf = mo.levels() - 1;
  const double e_gt = eo.cost(T_gt, ef), m_gt = mo.cost(T_gt, mf);
  for (int v = 0; v < 4; ++v) {
    EXPECT_LT(m_gt, mo.cost(disturbed(T_gt, 2.0, 0.2, v), mf)) << v;
    EXPECT_LT(e_gt, eo.cost(disturbed(T_gt, 2.0, 0.2, v), ef)) << v;
    EXPECT_LT(e_gt, eo.cost(disturbed(T_gt, 2.0, 0.0, v), ef)) << v;
  }
}

// ---------------------------------------------------------------- the refinement stage

class FixedMethod final : public methods::Method {
 public:
  explicit FixedMethod(SE3 T) : T_(T) {}
  std::string name() const override { return "fixed"; }
  YAML::Node settings() const override { return YAML::Node(YAML::NodeType::Map); }
  methods::Estimate estimate(const Frame&, const SE3&, const methods::Context&) override {
    methods::Estimate e;
    e.T_est = T_;
    e.stages.push_back({"fixed-coarse", T_, 0.0});
    return e;
  }

 private:
  SE3 T_;
};

TEST(RefinedMethod, RefinementStageLowersTheErrorAndIsRecorded) {
  const Scene& s = shared_scene();
  const SE3 T_inner = disturbed(s.T_gt, 1.5, 0.15, 2);
  methods::register_builtin_methods();
  for (const char* refiner : {"edges", "mutual_info"}) {
    methods::RefinedMethod method(std::make_unique<FixedMethod>(T_inner),
                                  methods::MethodRegistry::instance().create(refiner));
    const auto est = methods::run_method(method, s.frames[0], s.T_gt, s.joint());
    ASSERT_TRUE(est.ok) << est.failure_reason;
    ASSERT_EQ(est.stages.size(), 3u);
    EXPECT_EQ(est.stages[0].name, "fixed-coarse");
    EXPECT_EQ(est.stages[1].name, "fixed");
    EXPECT_EQ(est.stages[2].name, std::string("refine:") + refiner);
    EXPECT_TRUE(est.stages[1].T_est.isApprox(T_inner));
    const Errors before = errors(T_inner, s.T_gt), after = errors(est.T_est, s.T_gt);
    EXPECT_LT(after.rot_deg, before.rot_deg) << refiner;
    EXPECT_LT(after.trans_cm, before.trans_cm) << refiner;
    EXPECT_EQ(method.name(), std::string("fixed+") + refiner);
  }
}

TEST(RefinedMethod, FailedRefinementIsAFailureThatKeepsTheInnerEstimate) {
  const Scene& s = shared_scene();
  Frame blank = s.frames[0];
  blank.image = cv::Mat(blank.image.size(), CV_8UC3, cv::Scalar(90, 90, 90));
  methods::register_builtin_methods();
  methods::RefinedMethod method(std::make_unique<FixedMethod>(s.T_gt),
                                methods::MethodRegistry::instance().create("edges"));
  const auto est = methods::run_method(method, blank, s.T_gt, {});
  EXPECT_FALSE(est.ok);
  EXPECT_NE(est.failure_reason.find("refinement by edges failed"), std::string::npos);
  EXPECT_TRUE(est.T_est.isApprox(s.T_gt));
}

TEST(RefinedMethod, SweepSpecsTakeARefineKey) {
  methods::register_builtin_methods();
  const auto spec = validate::parse_sweep_spec(YAML::Load(
      "ranges: [2deg/0.2m]\n"
      "datasets: [{label: sim, domain: sim, path: seq}]\n"
      "methods:\n"
      "  - {name: perturbed-oracle, label: oracle+edges, refine: edges,\n"
      "     refine_settings: {levels: 2}}\n"
      "  - identity\n"));
  ASSERT_EQ(spec.methods.size(), 2u);
  EXPECT_EQ(spec.methods[0].refine, "edges");
  EXPECT_EQ(spec.methods[0].refine_config["levels"].as<int>(), 2);
  EXPECT_TRUE(spec.methods[1].refine.empty());
  const auto m = methods::create_method(spec.methods[0].name, spec.methods[0].config,
                                        spec.methods[0].refine, spec.methods[0].refine_config);
  EXPECT_EQ(m->name(), "perturbed-oracle+edges");
  EXPECT_THROW(methods::create_method("identity", {}, "no-such-refiner"), ConfigError);
  EXPECT_THROW(methods::create_method("identity", {}, "edges", YAML::Load("{bogus: 1}")),
               ConfigError);
  EXPECT_THROW(validate::parse_sweep_spec(YAML::Load(
                   "ranges: [2deg/0.2m]\n"
                   "datasets: [{label: sim, domain: sim, path: seq}]\n"
                   "methods: [{name: identity, refine_settings: {levels: 2}}]\n")),
               ConfigError);
}

}  // namespace
}  // namespace calibench

