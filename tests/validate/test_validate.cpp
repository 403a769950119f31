// Tests of the validator: metrics, statistics, the reference methods and sweeps.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <set>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>
#include <opencv2/imgproc.hpp>

#include "../learning/checkpoint_round_trip.hpp"
#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/random.hpp"
#include "calibench/methods/builtin.hpp"
#include "calibench/methods/reference.hpp"
#include "calibench/validate/generation.hpp"
#include "calibench/validate/metrics.hpp"
#include "calibench/validate/record.hpp"
#include "calibench/validate/robustness.hpp"
#include "calibench/validate/spec.hpp"
#include "calibench/validate/stats.hpp"
#include "calibench/validate/summary.hpp"
#include "calibench/validate/sweep.hpp"

namespace calibench::validate {
namespace {

constexpr double kDeg = M_PI / 180.0;

fs::path temp_dir(const std::string& name) {
  static std::atomic<int> counter{0};
  const fs::path p =
      fs::temp_directory_path() / ("calibench_validate_" + std::to_string(::getpid()) + "_" +
                                   std::to_string(counter++) + "_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

// --- an in-memory dataset: tiny frames with distinct, known ground truth ---------------

class MemoryDataset final : public Dataset {
 public:
  /// `one_rig`: every frame has frame 0's T_cam_lidar, as in one sequence.
  MemoryDataset(fs::path root, std::size_t n, std::uint64_t seed, bool one_rig = false)
      : root_(std::move(root)) {
    Rng rng(seed);
    for (std::size_t i = 0; i < n; ++i) {
      Frame f;
      f.id = OdometryWriter::frame_name(i);
      f.index = i;
      f.image = cv::Mat(8, 16, CV_8UC3, cv::Scalar(100, 120, 140));
      for (int k = 0; k < 40; ++k)
        f.cloud.points.push_back({static_cast<float>(rng.uniform(2, 30)),
                                  static_cast<float>(rng.uniform(-5, 5)),
                                  static_cast<float>(rng.uniform(-1, 2)), 0.5f});
      f.camera.width = 16;
      f.camera.height = 8;
      f.camera.fx = f.camera.fy = 10;
      f.camera.cx = 8;
      f.camera.cy = 4;
      // KITTI-like axes swap plus a frame-specific twist and lever arm.
      Mat3 R_axes;
      R_axes << 0, -1, 0, 0, 0, -1, 1, 0, 0;
      f.T_cam_lidar =
          make_transform(Mat3(so3_exp(0.05 * rng.unit_vector()) * R_axes),
                         Vec3(rng.uniform(-0.1, 0.1), -0.07 + rng.uniform(-0.1, 0.1), -0.3));
      if (one_rig && i > 0) f.T_cam_lidar = frames_.front().T_cam_lidar;
      frames_.push_back(f);
    }
  }
  DatasetLayout layout() const override { return DatasetLayout::kOdometry; }
  const fs::path& root() const override { return root_; }
  std::size_t size() const override { return frames_.size(); }
  std::string frame_id(std::size_t i) const override { return frames_.at(i).id; }
  Frame load(std::size_t i, const LoadOptions&) const override { return frames_.at(i); }
  std::vector<DatasetWarning> warnings() const override { return {}; }

 private:
  fs::path root_;
  std::vector<Frame> frames_;
};

// Paths "mem://NAME/N" open as N-frame memory datasets seeded by NAME, each frame with its own
// extrinsic; "memseq://NAME/N" as one sequence whose frames share one extrinsic.
std::unique_ptr<Dataset> open_memory(const fs::path& p) {
  const std::string s = p.string();
  const auto slash = s.rfind('/');
  if (s.rfind("mem", 0) != 0 || slash == std::string::npos)
    throw DataError(s, "not a memory dataset");
  const std::size_t n = std::stoul(s.substr(slash + 1));
  return std::make_unique<MemoryDataset>(p, n, std::hash<std::string>{}(s.substr(0, slash)) % 1000,
                                         s.rfind("memseq:", 0) == 0);
}

SweepSpec spec_from(const std::string& yaml) {
  methods::register_builtin_methods();
  return parse_sweep_spec(YAML::Load(yaml));
}

// Records without timing, for comparing runs.
std::vector<nlohmann::json> untimed(const std::vector<TrialRecord>& records) {
  std::vector<nlohmann::json> out;
  for (const auto& r : records) {
    nlohmann::json j = to_json(r);
    j.erase("seconds");
    for (auto& s : j["stages"]) s.erase("seconds");
    out.push_back(j);
  }
  return out;
}
nlohmann::json untimed(nlohmann::json summary) {
  for (auto& g : summary["groups"]) g.erase("seconds");
  summary.erase("provenance");
  return summary;
}

// Two-sided exact binomial test p-value of k successes in n at rate p.
double binomial_two_sided_p(int k, int n, double p) {
  auto logpmf = [&](int i) {
    return std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) +
           i * std::log(p) + (n - i) * std::log1p(-p);
  };
  const double pk = std::exp(logpmf(k));
  double total = 0;
  for (int i = 0; i <= n; ++i) {
    const double pi = std::exp(logpmf(i));
    if (pi <= pk * (1 + 1e-9)) total += pi;
  }
  return std::min(1.0, total);
}

// --- metrics ---------------------------------------------------------------------------

TEST(Metrics, HandComputedRotationAndTranslation) {
  const SE3 T_gt = make_transform(rotation_from_euler(0.1, -0.2, 0.3), Vec3(0.5, -0.2, 1.0));
  const SE3 T_est = make_transform(so3_exp(Vec3(0, 0, 30 * kDeg)), Vec3(0.03, 0.04, 0)) * T_gt;
  const PoseErrors e = pose_errors(T_est, T_gt);
  EXPECT_NEAR(e.rotation_deg, 30.0, 1e-9);
  EXPECT_NEAR(e.axis.yaw_deg, 30.0, 1e-9);
  EXPECT_NEAR(e.axis.roll_deg, 0.0, 1e-9);
  EXPECT_NEAR(e.axis.pitch_deg, 0.0, 1e-9);
  // E's translation is the (camera-frame) delta: the translation error |t(E)| is its norm;
  // |t_est - t_gt| also holds the rotated lever arm.
  EXPECT_NEAR(e.axis.x_cm, 3.0, 1e-9);
  EXPECT_NEAR(e.axis.y_cm, 4.0, 1e-9);
  EXPECT_NEAR(e.translation_cm, 5.0, 1e-9);
  const Vec3 dt = T_est.translation() - T_gt.translation();
  EXPECT_NEAR(e.translation_diff_cm, 100 * dt.norm(), 1e-9);
  EXPECT_GT(std::abs(e.translation_diff_cm - e.translation_cm), 1.0);
  // A pure translation error: both measures agree.
  SE3 T_t = T_gt;
  T_t.translation() += Vec3(-0.01, 0.02, -0.02);
  EXPECT_NEAR(pose_errors(T_t, T_gt).translation_cm, 3.0, 1e-9);
  EXPECT_NEAR(pose_errors(T_t, T_gt).translation_diff_cm, 3.0, 1e-9);
  EXPECT_NEAR(pose_errors(T_t, T_gt).rotation_deg, 0.0, 1e-9);
  EXPECT_NEAR(pose_errors(T_gt, T_gt).rotation_deg, 0.0, 1e-12);
}

TEST(Metrics, LeverArmSeparatesTheTwoTranslationDefinitions) {
  // T_est rotates about the camera origin while keeping T_gt's translation: |t_est - t_gt|
  // is 0, but the residual E = T_est T_gt^-1 = [R | (I - R) t_gt] moves the LiDAR by the
  // rotated lever arm. 90 deg about z with t_gt = (1, 0, 0) m: (I - R) t_gt = (1, -1, 0).
  const SE3 T_gt = make_transform(Mat3(Mat3::Identity()), Vec3(1.0, 0.0, 0.0));
  const SE3 T_est = make_transform(so3_exp(Vec3(0, 0, M_PI / 2)), Vec3(1.0, 0.0, 0.0));
  const PoseErrors e = pose_errors(T_est, T_gt);
  EXPECT_NEAR(e.rotation_deg, 90.0, 1e-9);
  EXPECT_NEAR(e.translation_diff_cm, 0.0, 1e-9);
  EXPECT_NEAR(e.translation_cm, 100.0 * std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(e.axis.x_cm, 100.0, 1e-9);
  EXPECT_NEAR(e.axis.y_cm, -100.0, 1e-9);
  // In general the two differ by exactly the rotated lever arm: t(E) = t_est - R_E t_gt.
  Rng rng(41);
  for (int i = 0; i < 50; ++i) {
    const SE3 gt = make_transform(Vec3(0.3 * rng.unit_vector()),
                                  Vec3(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)));
    const SE3 est = make_transform(Vec3(rng.uniform(0, 0.4) * rng.unit_vector()),
                                   Vec3(rng.uniform(-1, 1), rng.uniform(-1, 1), 0)) *
                    gt;
    const PoseErrors p = pose_errors(est, gt);
    const Mat3 R_E = est.linear() * gt.linear().transpose();
    const Vec3 lever = (R_E - Mat3::Identity()) * gt.translation();
    const Vec3 t_E = est.translation() - gt.translation() - lever;
    EXPECT_NEAR(p.translation_cm, 100.0 * t_E.norm(), 1e-9);
    EXPECT_NEAR(p.translation_diff_cm, 100.0 * (t_E + lever).norm(), 1e-9);
  }
}

TEST(Metrics, NonFiniteTransformsGiveNaNErrors) {
  SE3 bad = SE3::Identity();
  bad.matrix()(0, 3) = std::numeric_limits<double>::quiet_NaN();
  for (const PoseErrors& e : {pose_errors(bad, SE3::Identity()), pose_errors(SE3::Identity(), bad)}) {
    EXPECT_TRUE(std::isnan(e.rotation_deg));
    EXPECT_TRUE(std::isnan(e.translation_cm));
    EXPECT_TRUE(std::isnan(e.translation_diff_cm));
    EXPECT_TRUE(std::isnan(e.axis.yaw_deg));
  }
}

TEST(Metrics, IdentityUnderTheFixedProtocolGivesExactlyTheRange) {
  // The real KITTI calibration as ground truth (its Tr is orthonormal to ~1e-7 only), every
  // range of the seed study: the identity's errors are the range's angle and length to 1e-9.
  const fs::path calib = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object/calib/000001.txt";
  ASSERT_TRUE(fs::exists(calib)) << "missing the real KITTI calibration " << calib;
  const SE3 T_gt = kitti::read_object_calib(calib).T_cam_lidar;
  // The premise: this T_gt is not orthonormal to machine precision.
  EXPECT_GT((T_gt.linear() * T_gt.linear().transpose() - Mat3::Identity()).norm(), 1e-12);
  for (const auto& [deg, m] : std::vector<std::pair<double, double>>{
           {5, 0.2}, {10, 0.5}, {20, 1.5}, {25, 1.5}}) {
    const DecalibrationSampler sampler(DecalibRange::from_deg_m(deg, m),
                                       DecalibProtocol::kFixedMagnitude, 17);
    for (std::uint64_t k = 0; k < 20; ++k) {
      const PoseErrors e = pose_errors(sampler.perturb(T_gt, k), T_gt);
      EXPECT_NEAR(e.rotation_deg, deg, 1e-9);
      EXPECT_NEAR(e.translation_cm, 100.0 * m, 1e-9);
    }
  }
}

TEST(Records, OlderRecordsAreRecomputedFromTheirPoses) {
  const SE3 T_gt = make_transform(Mat3(Mat3::Identity()), Vec3(1.0, 0.0, 0.0));
  const SE3 T_est = make_transform(so3_exp(Vec3(0, 0, M_PI / 2)), Vec3(1.0, 0.0, 0.0));
  const SE3 T_init = make_transform(so3_exp(Vec3(0.1, 0, 0)), Vec3(1.2, 0.0, 0.0));
  TrialRecord r;
  r.key = "d|0|m|10deg/0.5m|uniform|-|0";
  r.T_gt = T_gt;
  r.T_est = T_est;
  r.T_init = T_init;
  nlohmann::json j = to_json(r);
  // As metrics version 1 wrote it: no version, trans_err_cm = |t_est - t_gt|, stages without
  // their pose.
  j.erase("metrics_version");
  j.erase("trans_diff_cm");
  j.erase("init_trans_diff_cm");
  j["trans_err_cm"] = 0.0;
  j["init_trans_err_cm"] = 20.0;
  j["stages"] = nlohmann::json::array({{{"name", "s1"}, {"seconds", 0.1},
                                        {"rot_err_deg", 1.0}, {"trans_err_cm", 7.0}}});
  const TrialRecord back = record_from_json(j);
  EXPECT_TRUE(back.recomputed);
  EXPECT_EQ(back.metrics_version, kMetricsVersion);
  EXPECT_NEAR(back.trans_err_cm, 100.0 * std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(back.trans_diff_cm, 0.0, 1e-9);
  EXPECT_NEAR(back.init_trans_err_cm, pose_errors(T_init, T_gt).translation_cm, 1e-9);
  EXPECT_NEAR(back.init_trans_diff_cm, 20.0, 1e-9);
  ASSERT_EQ(back.stages.size(), 1u);
  EXPECT_TRUE(std::isnan(back.stages[0].trans_err_cm));
  EXPECT_NEAR(back.stages[0].trans_diff_cm, 7.0, 1e-12);
  // A current record is read as written; a version from the future is refused.
  nlohmann::json now = to_json(r);
  EXPECT_FALSE(upgrade_record_json(now));
  now["metrics_version"] = kMetricsVersion + 1;
  EXPECT_THROW(record_from_json(now), DataError);
}

TEST(Summary, ConservativeMeanCountsFailuresAtTheirInitialError) {
  std::vector<TrialRecord> records;
  const double final_rot[4] = {1.0, 2.0, 3.0, 0.0}, final_trans[4] = {10, 20, 30, 0};
  for (int i = 0; i < 4; ++i) {
    TrialRecord r;
    r.key = fmt::format("d|{}|m|10deg/0.5m|uniform|-|0", i);
    r.dataset = "d";
    r.domain = "sim";
    r.method = "m";
    r.range = "10deg/0.5m";
    r.protocol = "uniform";
    r.rot_err_deg = final_rot[i];
    r.trans_err_cm = final_trans[i];
    r.init_rot_err_deg = 8.0;
    r.init_trans_err_cm = 40.0;
    r.ok = i < 3;  // the fourth failed: it counts with its initial 8 deg / 40 cm
    records.push_back(r);
  }
  const Summary s = compute_summary(records);
  ASSERT_EQ(s.groups.size(), 1u);
  const GroupSummary& g = s.groups[0];
  EXPECT_EQ(g.n_failed, 1u);
  EXPECT_NEAR(g.failure_rate(), 0.25, 1e-12);
  EXPECT_NEAR(g.rot_deg.mean, 2.0, 1e-12);  // successes only
  EXPECT_NEAR(g.trans_cm.mean, 20.0, 1e-12);
  EXPECT_NEAR(g.rot_deg_conservative.mean, (1 + 2 + 3 + 8) / 4.0, 1e-12);
  EXPECT_NEAR(g.trans_cm_conservative.mean, (10 + 20 + 30 + 40) / 4.0, 1e-12);
  const nlohmann::json j = to_json(s);
  EXPECT_NEAR(j["groups"][0]["failure_rate"].get<double>(), 0.25, 1e-12);
  EXPECT_NEAR(j["groups"][0]["trans_cm_conservative"]["mean"].get<double>(), 25.0, 1e-12);
}

TEST(Metrics, SignedEulerAxisErrors) {
  const SE3 T_gt = make_transform(rotation_from_euler(0.3, 0.1, -1.0), Vec3(0.1, 0.2, 0.3));
  const SE3 delta =
      make_transform(rotation_from_euler(2 * kDeg, -3 * kDeg, 4 * kDeg), Vec3(-0.05, 0.1, 0.2));
  const PoseErrors e = pose_errors(delta * T_gt, T_gt);
  EXPECT_NEAR(e.axis.roll_deg, 2.0, 1e-9);
  EXPECT_NEAR(e.axis.pitch_deg, -3.0, 1e-9);
  EXPECT_NEAR(e.axis.yaw_deg, 4.0, 1e-9);
  EXPECT_NEAR(e.axis.x_cm, -5.0, 1e-9);
  EXPECT_NEAR(e.axis.y_cm, 10.0, 1e-9);
  EXPECT_NEAR(e.axis.z_cm, 20.0, 1e-9);
}

TEST(Metrics, RotationsNear180Degrees) {
  const SE3 T_gt = make_transform(rotation_from_euler(0.2, 0.4, -0.6), Vec3(1, 2, 3));
  const Vec3 axis = Vec3(1, -2, 0.5).normalized();
  for (double deg : {179.0, 179.9, 179.999, 180.0}) {
    const SE3 T_est =
        make_transform(Mat3(so3_exp(deg * kDeg * axis) * T_gt.linear()), T_gt.translation());
    EXPECT_NEAR(pose_errors(T_est, T_gt).rotation_deg, deg, 1e-6) << deg;
  }
  // 181 degrees one way is 179 the other: the geodesic angle never exceeds 180.
  const SE3 T_181 =
      make_transform(Mat3(so3_exp(181 * kDeg * axis) * T_gt.linear()), T_gt.translation());
  EXPECT_NEAR(pose_errors(T_181, T_gt).rotation_deg, 179.0, 1e-6);
}

TEST(Metrics, QuaternionSignFlipGivesTheSameError) {
  const Eigen::Quaterniond q_gt(Eigen::AngleAxisd(0.7, Vec3(0, 1, 1).normalized()));
  const Eigen::Quaterniond q_est =
      Eigen::Quaterniond(Eigen::AngleAxisd(5 * kDeg, Vec3::UnitX())) * q_gt;
  Eigen::Quaterniond q_neg = q_est;
  q_neg.coeffs() = -q_neg.coeffs();
  const SE3 T_gt = make_transform(q_gt.toRotationMatrix(), Vec3(0.1, 0, 0));
  const double a =
      pose_errors(make_transform(q_est.toRotationMatrix(), Vec3(0.1, 0, 0)), T_gt).rotation_deg;
  const double b =
      pose_errors(make_transform(q_neg.toRotationMatrix(), Vec3(0.1, 0, 0)), T_gt).rotation_deg;
  EXPECT_NEAR(a, 5.0, 1e-9);
  EXPECT_NEAR(b, 5.0, 1e-9);
  EXPECT_NEAR(quaternion_angle(q_est, q_gt) / kDeg, 5.0, 1e-9);
  EXPECT_NEAR(quaternion_angle(q_neg, q_gt) / kDeg, 5.0, 1e-9);
}

// --- statistics ------------------------------------------------------------------------

TEST(Stats, HandComputedDescriptives) {
  const Stats s = compute_stats({5, 1, 4, 2, 3});
  EXPECT_EQ(s.n, 5u);
  EXPECT_DOUBLE_EQ(s.mean, 3.0);
  EXPECT_DOUBLE_EQ(s.median, 3.0);
  EXPECT_NEAR(s.std, std::sqrt(2.5), 1e-12);
  EXPECT_NEAR(s.rmse, std::sqrt(11.0), 1e-12);
  EXPECT_NEAR(s.p5, 1.2, 1e-12);  // type 7: 1 + 0.05 * 4 * (2 - 1)
  EXPECT_NEAR(s.p25, 2.0, 1e-12);
  EXPECT_NEAR(s.p75, 4.0, 1e-12);
  EXPECT_NEAR(s.p95, 4.8, 1e-12);
  EXPECT_DOUBLE_EQ(s.max, 5.0);
  EXPECT_LE(s.mean_ci.first, s.mean);
  EXPECT_GE(s.mean_ci.second, s.mean);
  EXPECT_DOUBLE_EQ(median({4, 1, 3, 2}), 2.5);
  const Stats empty = compute_stats({});
  EXPECT_EQ(empty.n, 0u);
  EXPECT_TRUE(std::isnan(empty.mean));
  // Same seed, same CI.
  const Stats again = compute_stats({5, 1, 4, 2, 3});
  EXPECT_EQ(again.median_ci, s.median_ci);
}

TEST(Stats, MannWhitneyAndKsHandCases) {
  // scipy.stats.mannwhitneyu([1,2,3],[4,5,6], method='asymptotic'): U = 0, p = 0.080856.
  const TestResult mw = mann_whitney_u({1, 2, 3}, {4, 5, 6});
  EXPECT_DOUBLE_EQ(mw.statistic, 0.0);
  EXPECT_NEAR(mw.p_value, 0.080856, 1e-5);
  // Ties: [1,2,2,3] vs [2,3,3,4]: ranks of a are 1, 3, 3, 6 (average ranks), so
  // U = 13 - 4 * 5 / 2 = 3 (pairs with a > b, ties counted one half).
  EXPECT_DOUBLE_EQ(mann_whitney_u({1, 2, 2, 3}, {2, 3, 3, 4}).statistic, 3.0);
  EXPECT_DOUBLE_EQ(mann_whitney_u({1, 1}, {1, 1}).p_value, 1.0);
  // Disjoint samples: D = 1; identical samples: D = 0, p = 1.
  EXPECT_DOUBLE_EQ(ks_two_sample({1, 2, 3}, {4, 5, 6}).statistic, 1.0);
  const TestResult same = ks_two_sample({1, 2, 3, 4}, {1, 2, 3, 4});
  EXPECT_DOUBLE_EQ(same.statistic, 0.0);
  EXPECT_DOUBLE_EQ(same.p_value, 1.0);
  // Kolmogorov distribution: Q(1.36) = 0.0505 (the 5% critical value), Q(1.63) = 0.0098.
  EXPECT_NEAR(kolmogorov_survival(1.36), 0.0495, 1e-3);
  EXPECT_NEAR(kolmogorov_survival(1.63), 0.0098, 1e-3);
}

TEST(Stats, GapTestsSameVersusShiftedDistributions) {
  // Same distribution: p-values are uniform, so about 5% fall below 0.05.
  Rng rng(7);
  int ks_reject = 0, mw_reject = 0;
  const int reps = 300;
  for (int r = 0; r < reps; ++r) {
    std::vector<double> a(60), b(60);
    for (double& v : a) v = rng.normal(1.0, 0.5);
    for (double& v : b) v = rng.normal(1.0, 0.5);
    ks_reject += ks_two_sample(a, b).p_value < 0.05;
    mw_reject += mann_whitney_u(a, b).p_value < 0.05;
  }
  // The asymptotic KS p-value is conservative for n = 60 (rejects somewhat less than 5%);
  // test that neither test rejects too often (binomial test at 0.001 against 5%).
  EXPECT_GT(binomial_two_sided_p(std::max(mw_reject, 15), reps, 0.05), 0.001) << mw_reject;
  EXPECT_GT(binomial_two_sided_p(std::max(ks_reject, 15), reps, 0.05), 0.001) << ks_reject;
  EXPECT_GT(mw_reject, 3);
  // Shifted by one sigma: both reject essentially always.
  std::vector<double> a(100), b(100);
  for (double& v : a) v = rng.normal(1.0, 0.5);
  for (double& v : b) v = rng.normal(1.5, 0.5);
  EXPECT_LT(ks_two_sample(a, b).p_value, 1e-4);
  EXPECT_LT(mann_whitney_u(a, b).p_value, 1e-4);

  // Through compute_summary: sim and real records of one method and range.
  auto record = [](const std::string& domain, int i, double rot, double trans) {
    TrialRecord r;
    r.dataset = domain == "sim" ? "synthetic" : "kitti";
    r.domain = domain;
    r.frame = std::to_string(i);
    r.method = "m";
    r.range = "10deg/0.5m";
    r.protocol = "uniform";
    r.rot_err_deg = rot;
    r.trans_err_cm = trans;
    r.key = trial_key(r.dataset, r.frame, r.method, r.range, r.protocol, "-", 0);
    return r;
  };
  for (double shift : {0.0, 2.0}) {
    std::vector<TrialRecord> records;
    Rng g(11);
    std::vector<double> rot_sim, rot_real, trans_sim, trans_real;
    for (int i = 0; i < 200; ++i) {
      rot_sim.push_back(g.uniform(0, 2));
      trans_sim.push_back(g.uniform(0, 4));
      records.push_back(record("sim", i, rot_sim.back(), trans_sim.back()));
    }
    for (int i = 0; i < 200; ++i) {
      rot_real.push_back(g.uniform(0, 2) + shift);
      trans_real.push_back(2 * g.uniform(0, 4));
      records.push_back(record("real", i, rot_real.back(), trans_real.back()));
    }
    const Summary s = compute_summary(records);
    ASSERT_EQ(s.groups.size(), 2u);
    ASSERT_EQ(s.gaps.size(), 2u);
    const GapSummary& rot = s.gaps[0].metric == "rot_deg" ? s.gaps[0] : s.gaps[1];
    const GapSummary& trans = s.gaps[0].metric == "rot_deg" ? s.gaps[1] : s.gaps[0];
    EXPECT_EQ(rot.n_sim, 200u);
    EXPECT_LE(rot.median_diff_ci.first, shift + 0.0);
    EXPECT_GE(rot.median_diff_ci.second, shift - 0.0);
    EXPECT_NEAR(rot.median_diff, shift, 0.3);
    EXPECT_NEAR(rot.ratio_of_means, mean(rot_real) / mean(rot_sim), 1e-12);
    EXPECT_NEAR(rot.ratio_of_means, (1.0 + shift) / 1.0, 0.4);
    EXPECT_NEAR(rot.median_diff, median(rot_real) - median(rot_sim), 1e-12);
    if (shift == 0.0) {
      EXPECT_GT(rot.ks_p, 0.001);
      EXPECT_GT(rot.mannwhitney_p, 0.001);
    } else {
      EXPECT_LT(rot.ks_p, 1e-6);
      EXPECT_LT(rot.mannwhitney_p, 1e-6);
    }
    // Translation: real is the sim distribution scaled by 2 in both runs.
    EXPECT_NEAR(trans.ratio_of_means, mean(trans_real) / mean(trans_sim), 1e-12);
    EXPECT_NEAR(trans.ratio_of_means, 2.0, 0.4);
    EXPECT_NEAR(trans.median_sim, median(trans_sim), 1e-12);
    EXPECT_LT(trans.mannwhitney_p, 1e-6);
  }
}

TEST(Stats, BootstrapIntervalsCoverTheTruthAtTheirNominalRate) {
  // Exponential(1) samples of n = 80: true mean 1, true median ln 2. Over 300 seeds each 95%
  // interval should cover the truth about 285 times. The percentile bootstrap undercovers a
  // little at this n for a skewed law, so the test is two-sided at significance 0.001
  // against 93% (a real defect, e.g. a 68% interval, fails by a wide margin).
  const int reps = 300;
  int cover_mean = 0, cover_median = 0;
  StatsSettings settings;
  settings.bootstrap_resamples = 400;
  for (int r = 0; r < reps; ++r) {
    Rng rng(1000 + r);
    std::vector<double> x(80);
    for (double& v : x) v = -std::log(1.0 - rng.uniform());
    settings.seed = 77 + r;
    const Stats s = compute_stats(x, settings);
    cover_mean += s.mean_ci.first <= 1.0 && 1.0 <= s.mean_ci.second;
    cover_median += s.median_ci.first <= std::log(2.0) && std::log(2.0) <= s.median_ci.second;
  }
  EXPECT_GT(binomial_two_sided_p(cover_mean, reps, 0.93), 0.001) << cover_mean;
  EXPECT_GT(binomial_two_sided_p(cover_median, reps, 0.93), 0.001) << cover_median;
  EXPECT_GE(cover_mean, 270);
  EXPECT_GE(cover_median, 270);
}

TEST(Stats, HistogramAndEcdf) {
  const Histogram h = histogram({0.1, 0.2, 0.6, 0.9, 1.0, 5.0}, 0.0, 1.0, 2);
  ASSERT_EQ(h.counts.size(), 2u);
  EXPECT_EQ(h.counts[0], 2u);
  EXPECT_EQ(h.counts[1], 4u);  // 1.0 and the clamped 5.0 land in the last bin
  const auto c = ecdf({3, 1, 2, 4}, 200);
  ASSERT_EQ(c.size(), 4u);
  EXPECT_DOUBLE_EQ(c.front().first, 1.0);
  EXPECT_DOUBLE_EQ(c.front().second, 0.25);
  EXPECT_DOUBLE_EQ(c.back().second, 1.0);
}

// --- reference methods -----------------------------------------------------------------

TEST(BuiltinMethods, TheFourMethodsComeThroughTheValidatorsRegistry) {
  // The path the CLI and the validator take: register_builtin_methods, then a method entry
  // with its settings. Each learned method loads a checkpoint written here (an untrained tiny
  // network of its architecture, saved and checked by the round-trip helper).
  methods::register_builtin_methods();
  auto& reg = methods::MethodRegistry::instance();
  ASSERT_TRUE(reg.has("calib-anything"));
  const fs::path dir = temp_dir("builtin");
  for (const std::string name : {"lccnet", "regnet", "calibnet"}) {
    ASSERT_TRUE(reg.has(name)) << name;
    const fs::path file = dir / (name + ".pt");
    test_support::expect_checkpoint_round_trip(name, "tiny", file);
    YAML::Node settings;
    settings["weights"] = file.string();
    settings["device"] = "cpu";
    const auto method = reg.create(name, settings);
    EXPECT_EQ(method->name(), name);
    // A checkpoint of another architecture is refused.
    const fs::path other = dir / (name == "regnet" ? "calibnet.pt" : "regnet.pt");
    if (fs::exists(other)) {
      settings["weights"] = other.string();
      EXPECT_ANY_THROW(reg.create(name, settings)) << name;
    }
  }
  fs::remove_all(dir);
}

TEST(ReferenceMethods, RejectUnknownKeysAndReturnWhatTheyPromise) {
  methods::register_builtin_methods();
  auto& reg = methods::MethodRegistry::instance();
  ASSERT_TRUE(reg.has("identity"));
  ASSERT_TRUE(reg.has("perturbed-oracle"));
  EXPECT_THROW(reg.create("identity", YAML::Load("{foo: 1}")), ConfigError);
  EXPECT_THROW(reg.create("perturbed-oracle", YAML::Load("{rotation: 1}")), ConfigError);
  EXPECT_THROW(reg.create("perturbed-oracle",
                          YAML::Load("{rotation_deg: {distribution: uniform, sigma: 1}}")),
               ConfigError);
  EXPECT_THROW(reg.create("perturbed-oracle", YAML::Load("{rotation_deg: {distribution: cauchy}}")),
               ConfigError);
  MemoryDataset ds("mem://x", 1, 3);
  const Frame f = ds.load(0, {});
  const SE3 T_init = make_transform(Vec3(0.1, 0, 0), Vec3(0, 0.2, 0)) * f.T_cam_lidar;
  auto id = reg.create("identity");
  EXPECT_TRUE(methods::run_method(*id, f, T_init, {}).T_est.isApprox(T_init));
  auto oracle =
      reg.create("perturbed-oracle",
                 YAML::Load("{rotation_deg: {distribution: fixed, value: 1.5}, translation_cm: "
                            "{distribution: fixed, value: 4}}"));
  methods::Context ctx;
  ctx.seed = 99;
  const methods::Estimate est = methods::run_method(*oracle, f, T_init, ctx);
  const PoseErrors e = pose_errors(est.T_est, f.T_cam_lidar);
  EXPECT_NEAR(e.rotation_deg, 1.5, 1e-9);
  EXPECT_NEAR(e.translation_cm, 4.0, 1e-9);
  // Deterministic in the seed, different across seeds.
  EXPECT_TRUE(methods::run_method(*oracle, f, T_init, ctx).T_est.isApprox(est.T_est));
  ctx.seed = 100;
  EXPECT_FALSE(methods::run_method(*oracle, f, T_init, ctx).T_est.isApprox(est.T_est));
  // Settings round-trip through the factory.
  auto again = reg.create("perturbed-oracle", oracle->settings());
  EXPECT_EQ(YAML::Dump(again->settings()), YAML::Dump(oracle->settings()));
}

// --- sweeps ----------------------------------------------------------------------------

const char* kOracleSpec = R"(
seed: 5
trials_per_frame: 25
protocols: [uniform]
ranges: [10deg/0.5m]
datasets:
  - {label: mem-sim, domain: sim, path: "mem://a/20"}
methods:
  - name: perturbed-oracle
    settings:
      rotation_deg: {distribution: uniform, min: 0, max: 2}
      translation_cm: {distribution: halfnormal, sigma: 3}
      failure_rate: 0.1
)";

TEST(Sweep, PerturbedOracleGivesBackTheInjectedDistribution) {
  const fs::path out = temp_dir("oracle");
  SweepSettings settings;
  settings.threads = 2;
  const SweepResult r = run_sweep(spec_from(kOracleSpec), out, settings, {}, open_memory);
  ASSERT_TRUE(r.complete);
  ASSERT_EQ(r.n_expected, 500u);
  const Summary s = summarize_folder(out);
  ASSERT_EQ(s.groups.size(), 1u);
  const GroupSummary& g = s.groups[0];
  EXPECT_EQ(g.n, 500u);
  // Failures: Binomial(500, 0.1), mean 50, sd 6.7.
  EXPECT_NEAR(static_cast<double>(g.n_failed), 50.0, 27.0);
  const double n = static_cast<double>(g.rot_deg.n);
  // Rotation uniform on [0, 2] deg: mean = median = 1, p_q = 2q.
  EXPECT_LE(g.rot_deg.mean_ci.first, 1.0);
  EXPECT_GE(g.rot_deg.mean_ci.second, 1.0);
  EXPECT_LE(g.rot_deg.median_ci.first, 1.0);
  EXPECT_GE(g.rot_deg.median_ci.second, 1.0);
  // Quantiles within 4 asymptotic standard errors sqrt(q (1 - q) / n) / f(x_q).
  auto se = [&](double q, double density) { return 4 * std::sqrt(q * (1 - q) / n) / density; };
  EXPECT_NEAR(g.rot_deg.p5, 0.1, se(0.05, 0.5));
  EXPECT_NEAR(g.rot_deg.p25, 0.5, se(0.25, 0.5));
  EXPECT_NEAR(g.rot_deg.p75, 1.5, se(0.75, 0.5));
  EXPECT_NEAR(g.rot_deg.p95, 1.9, se(0.95, 0.5));
  EXPECT_LE(g.rot_deg.max, 2.0);
  // Translation half-normal, sigma 3 cm: mean sigma sqrt(2/pi), median 0.6745 sigma.
  const double sigma = 3.0;
  EXPECT_LE(g.trans_cm.mean_ci.first, sigma * std::sqrt(2 / M_PI));
  EXPECT_GE(g.trans_cm.mean_ci.second, sigma * std::sqrt(2 / M_PI));
  EXPECT_LE(g.trans_cm.median_ci.first, 0.67449 * sigma);
  EXPECT_GE(g.trans_cm.median_ci.second, 0.67449 * sigma);
  EXPECT_NEAR(g.trans_cm.rmse, sigma, 0.4);  // E[X^2] = sigma^2
  const double half_normal_pdf_at = [&] {
    const double x = 1.15035 * sigma;  // p75 of the half-normal
    return 2 * std::exp(-0.5 * x * x / (sigma * sigma)) / (sigma * std::sqrt(2 * M_PI));
  }();
  EXPECT_NEAR(g.trans_cm.p75, 1.15035 * sigma, se(0.75, half_normal_pdf_at));
  // Success at 1deg/2.5cm among all 500 (failures unsuccessful): 0.9 * 0.5 * P(|N| <= 2.5/3).
  const double p_trans = std::erf(2.5 / 3.0 / std::sqrt(2.0));
  const double expect = 0.9 * 0.5 * p_trans;
  ASSERT_EQ(g.success[0].first, "1deg/2.5cm");
  EXPECT_NEAR(g.success[0].second, expect, 4 * std::sqrt(expect * (1 - expect) / 500));
  // The written summary holds the same numbers.
  const nlohmann::json j = read_summary_json(out);
  EXPECT_NEAR(j["groups"][0]["rot_deg"]["median"].get<double>(), g.rot_deg.median, 1e-12);
  EXPECT_EQ(j["groups"][0]["n_failed"].get<std::size_t>(), g.n_failed);
}

TEST(Sweep, IdentityReproducesTheSamplerInitialErrorDistribution) {
  const fs::path out = temp_dir("identity");
  const SweepSpec spec = spec_from(R"(
seed: 9
trials_per_frame: 30
protocols: [uniform, magnitude, fixed]
ranges: [10deg/0.5m]
datasets: [{label: d, domain: sim, path: "mem://b/8"}]
methods: [identity, {name: perturbed-oracle, label: exact}]
)");
  SweepSettings settings;
  settings.threads = 2;
  ASSERT_TRUE(run_sweep(spec, out, settings, {}, open_memory).complete);
  const auto records = read_records(out);
  ASSERT_EQ(records.size(), 3u * 240u * 2u);
  const double R = 10.0, T = 50.0;  // deg, cm
  std::map<std::string, std::vector<double>> rot, tnorm, roll, pitch, yaw, x, y, z;
  std::map<std::string, SE3> init_by_input;
  for (const auto& r : records) {
    // Every method sees the same T_init for the same input.
    const std::string input = r.dataset + r.frame + r.range + r.protocol + std::to_string(r.trial);
    if (init_by_input.count(input)) {
      EXPECT_TRUE(init_by_input[input].isApprox(r.T_init, 1e-12)) << r.key;
    } else {
      init_by_input[input] = r.T_init;
    }
    EXPECT_NEAR(r.init_rot_err_deg, pose_errors(r.T_init, r.T_gt).rotation_deg, 1e-9);
    if (r.method == "exact") {
      EXPECT_NEAR(r.rot_err_deg, 0.0, 1e-9);
      EXPECT_NEAR(r.trans_err_cm, 0.0, 1e-9);
      continue;
    }
    EXPECT_DOUBLE_EQ(r.rot_err_deg, r.init_rot_err_deg);
    EXPECT_DOUBLE_EQ(r.trans_err_cm, r.init_trans_err_cm);
    const auto& a = r.axis_err;
    rot[r.protocol].push_back(r.rot_err_deg);
    tnorm[r.protocol].push_back(std::sqrt(a.x_cm * a.x_cm + a.y_cm * a.y_cm + a.z_cm * a.z_cm));
    roll[r.protocol].push_back(a.roll_deg);
    pitch[r.protocol].push_back(a.pitch_deg);
    yaw[r.protocol].push_back(a.yaw_deg);
    x[r.protocol].push_back(a.x_cm);
    y[r.protocol].push_back(a.y_cm);
    z[r.protocol].push_back(a.z_cm);
  }
  auto uniform_cdf = [](double lo, double hi) {
    return [lo, hi](double v) { return std::clamp((v - lo) / (hi - lo), 0.0, 1.0); };
  };
  // (a) uniform per axis: every Euler angle uniform in [-R, R], every axis in [-T, T].
  for (auto* sample : {&roll, &pitch, &yaw})
    EXPECT_GT(ks_one_sample((*sample)["uniform"], uniform_cdf(-R, R)).p_value, 0.001);
  for (auto* sample : {&x, &y, &z})
    EXPECT_GT(ks_one_sample((*sample)["uniform"], uniform_cdf(-T, T)).p_value, 0.001);
  // (b) magnitude then direction: angle uniform in [0, R], translation norm uniform in [0, T].
  EXPECT_GT(ks_one_sample(rot["magnitude"], uniform_cdf(0, R)).p_value, 0.001);
  EXPECT_GT(ks_one_sample(tnorm["magnitude"], uniform_cdf(0, T)).p_value, 0.001);
  // ... and not the per-axis law (a sanity check that the test can fail).
  EXPECT_LT(ks_one_sample(roll["magnitude"], uniform_cdf(-R, R)).p_value, 0.001);
  // (c) fixed magnitude: exactly R and T, and so are the recorded errors.
  for (double v : rot["fixed"]) EXPECT_NEAR(v, R, 1e-9);
  for (double v : tnorm["fixed"]) EXPECT_NEAR(v, T, 1e-9);
  for (const auto& r : records)
    if (r.method == "identity" && r.protocol == "fixed") {
      EXPECT_NEAR(r.rot_err_deg, R, 1e-9) << r.key;
      EXPECT_NEAR(r.trans_err_cm, T, 1e-9) << r.key;
    }
  // The summary's initial-error statistics agree with the records.
  for (const auto& g : summarize_folder(out).groups) {
    if (g.method != "identity") continue;
    EXPECT_NEAR(g.rot_deg.median, g.init_rot_deg.median, 1e-12);
    if (g.protocol == "fixed") {
      EXPECT_NEAR(g.rot_deg.mean, R, 1e-9);
    }
    if (g.protocol == "magnitude") {
      EXPECT_LE(g.rot_deg.mean_ci.first, R / 2);
      EXPECT_GE(g.rot_deg.mean_ci.second, R / 2);
    }
  }
}

// Reports in its diagnostics the decalibration range the context gave it.
class RangeProbe final : public methods::Method {
 public:
  std::string name() const override { return "range-probe"; }
  YAML::Node settings() const override { return YAML::Node(YAML::NodeType::Map); }
  methods::Estimate estimate(const Frame&, const SE3& T_init,
                             const methods::Context& context) override {
    methods::Estimate est;
    est.T_est = T_init;
    est.diagnostics["seen_rotation_rad"] = context.max_rotation_rad;
    est.diagnostics["seen_translation_m"] = context.max_translation_m;
    return est;
  }
};

TEST(Sweep, AMethodSeesTheRangeOnlyWhereTheSpecSaysSo) {
  methods::register_builtin_methods();
  auto& registry = methods::MethodRegistry::instance();
  if (!registry.has("range-probe"))
    registry.add("range-probe", "test: reports the range it sees",
                 [](const YAML::Node&) { return std::make_unique<RangeProbe>(); });
  const SweepSpec spec = spec_from(R"(
seed: 5
trials_per_frame: 2
ranges: [10deg/0.5m]
datasets: [{label: d, domain: sim, path: "mem://k/2"}]
methods:
  - range-probe
  - {name: range-probe, label: told, knows_range: true}
  - {name: range-probe, label: told-other, knows_range: true, ranges: [25deg/1.5m]}
)");
  EXPECT_FALSE(spec.methods[0].knows_range);
  EXPECT_TRUE(spec.methods[1].knows_range);
  const fs::path out = temp_dir("knows_range");
  SweepSettings settings;
  settings.threads = 1;
  ASSERT_TRUE(run_sweep(spec, out, settings, {}, open_memory).complete);
  const auto records = read_records(out);
  ASSERT_EQ(records.size(), 3u * 2u * 2u);
  for (const auto& r : records) {
    const double rot = r.diagnostics.at("seen_rotation_rad");
    const double trans = r.diagnostics.at("seen_translation_m");
    if (r.method == "range-probe") {
      EXPECT_EQ(rot, 0.0) << r.key;
      EXPECT_EQ(trans, 0.0) << r.key;
    } else {
      EXPECT_NEAR(rot, r.range_rot_deg * kDeg, 1e-12) << r.key;
      EXPECT_NEAR(trans, r.range_trans_m, 1e-12) << r.key;
      EXPECT_EQ(r.range, r.method == "told" ? "10deg/0.5m" : "25deg/1.5m") << r.key;
    }
  }
  // The manifest says which setting ran.
  const Manifest m = read_manifest(out);
  EXPECT_EQ(m.spec["methods"][0]["knows_range"], false);
  EXPECT_EQ(m.spec["methods"][1]["knows_range"], true);
}

TEST(Spec, WeightsPathsAreTakenFromTheSpecsFolderAndReferenceIsAName) {
  const SweepSpec spec = parse_sweep_spec(YAML::Load(R"(
ranges: [10deg/0.5m]
datasets: [{label: d, domain: sim, path: data}]
methods:
  - {name: lccnet, label: a, weights: reference}
  - {name: lccnet, label: b, settings: {weights: reference}}
  - {name: lccnet, label: c, weights: w/ladder.json}
  - {name: lccnet, label: d, settings: {weights: /abs/stage1.pt}}
)"),
                                          "/specs/sweep.yaml");
  ASSERT_EQ(spec.methods.size(), 4u);
  EXPECT_EQ(spec.methods[0].config["weights"].as<std::string>(), "reference");
  EXPECT_EQ(spec.methods[1].config["weights"].as<std::string>(), "reference");
  EXPECT_EQ(spec.methods[2].config["weights"].as<std::string>(), "/specs/w/ladder.json");
  EXPECT_EQ(spec.methods[3].config["weights"].as<std::string>(), "/abs/stage1.pt");
}

TEST(Spec, PerMethodRangesRunEachMethodAtItsOwnRanges) {
  const SweepSpec spec = spec_from(R"(
trials_per_frame: 3
protocols: [uniform]
datasets: [{label: d, domain: sim, path: "mem://p/2"}]
methods:
  - {name: identity, ranges: [25deg/1.5m, 10deg/0.5m]}
  - {name: perturbed-oracle, ranges: [10deg/0.5m]}
)");
  ASSERT_EQ(spec.ranges.size(), 2u);
  EXPECT_EQ(spec.ranges[0].label(), "25deg/1.5m");
  EXPECT_EQ(spec.ranges[1].label(), "10deg/0.5m");
  EXPECT_TRUE(spec.methods[0].runs_at(0));
  EXPECT_TRUE(spec.methods[0].runs_at(1));
  EXPECT_FALSE(spec.methods[1].runs_at(0));
  EXPECT_TRUE(spec.methods[1].runs_at(1));
  const fs::path out = temp_dir("method_ranges");
  SweepSettings settings;
  settings.threads = 1;
  ASSERT_TRUE(run_sweep(spec, out, settings, {}, open_memory).complete);
  std::map<std::string, std::set<std::string>> ranges_of;
  std::size_t n = 0;
  for (const auto& r : read_records(out)) {
    ranges_of[r.method].insert(r.range);
    ++n;
  }
  EXPECT_EQ(n, 2u * 3u * 3u);
  EXPECT_EQ(ranges_of["identity"], (std::set<std::string>{"25deg/1.5m", "10deg/0.5m"}));
  EXPECT_EQ(ranges_of["perturbed-oracle"], (std::set<std::string>{"10deg/0.5m"}));
  // Without top-level ranges, every method needs its own.
  EXPECT_THROW(spec_from("datasets: [{label: d, domain: sim, path: x}]\n"
                         "methods: [identity, {name: perturbed-oracle, ranges: [1deg/0.1m]}]\n"),
               ConfigError);
}

TEST(Spec, TheShippedSeedTable2SpecRunsTheStudysRanges) {
  const fs::path file = fs::path(CALIBENCH_SOURCE_DIR) / "validate/specs/seed-table2.yaml";
  const SweepSpec spec = load_sweep_spec(file);
  ASSERT_EQ(spec.protocols.size(), 1u);
  EXPECT_EQ(spec.protocols[0], DecalibProtocol::kUniformPerAxis);
  std::map<std::string, std::set<std::string>> ranges_of;
  for (const MethodSpec& m : spec.methods) {
    EXPECT_FALSE(m.knows_range) << m.label;
    for (std::size_t k = 0; k < spec.ranges.size(); ++k)
      if (m.runs_at(k)) ranges_of[m.name].insert(spec.ranges[k].label());
  }
  for (const char* learned : {"regnet", "calibnet", "lccnet"})
    EXPECT_EQ(ranges_of[learned], (std::set<std::string>{"25deg/1.5m"})) << learned;
  EXPECT_EQ(ranges_of["calib-anything"], (std::set<std::string>{"10deg/0.5m"}));
  EXPECT_EQ(ranges_of["identity"], (std::set<std::string>{"25deg/1.5m", "10deg/0.5m"}));
  std::set<std::string> domains;
  std::size_t frames = 0;
  for (const DatasetSpec& d : spec.datasets) {
    domains.insert(d.domain);
    if (d.domain == "sim") {
      ASSERT_FALSE(d.generate.is_null()) << d.label;
      frames += d.generate.value("frames", std::size_t{0});
    }
  }
  EXPECT_EQ(domains, (std::set<std::string>{"sim", "real"}));
  // Enough trials for a bootstrap CI of the mean: at least 100 sim trials per method.
  EXPECT_GE(frames * static_cast<std::size_t>(spec.trials_per_frame), 100u);
}

const char* kSmallSpec = R"(
seed: 3
trials_per_frame: 3
protocols: [uniform, fixed]
ranges: [lccnet-ladder]
datasets:
  - {label: sim, domain: sim, path: "mem://s/4"}
  - {label: real, domain: real, path: "mem://r/3", frames: [0, 2]}
methods:
  - identity
  - name: perturbed-oracle
    settings: {rotation_deg: {distribution: gaussian3d, sigma: 0.5}, failure_rate: 0.2}
)";

TEST(Sweep, InterruptAndResumeEqualsUninterrupted) {
  const SweepSpec spec = spec_from(kSmallSpec);
  const fs::path whole = temp_dir("whole"), resumed = temp_dir("resumed");
  SweepSettings settings;
  settings.threads = 2;
  const SweepResult full = run_sweep(spec, whole, settings, {}, open_memory);
  ASSERT_TRUE(full.complete);
  EXPECT_EQ(full.n_expected, 6u * 5u * 2u * 3u * 2u);

  SweepSettings abort = settings;
  abort.abort_after_trials = 37;
  const SweepResult first = run_sweep(spec, resumed, abort, {}, open_memory);
  EXPECT_FALSE(first.complete);
  EXPECT_EQ(first.n_run, 37u);
  EXPECT_EQ(read_records(resumed).size(), 37u);
  EXPECT_FALSE(read_manifest(resumed).complete);
  // A second interruption, then a torn last line as a kill mid-write leaves it.
  const SweepResult second = run_sweep(spec, resumed, abort, {}, open_memory);
  EXPECT_EQ(second.n_skipped, 37u);
  append_line(resumed / "records.jsonl", "");
  { std::ofstream(resumed / "records.jsonl", std::ios::app) << "{\"key\": \"sim|0000"; }
  const SweepResult last = run_sweep(spec, resumed, settings, {}, open_memory);
  EXPECT_TRUE(last.complete);
  EXPECT_EQ(last.n_skipped, 74u);
  EXPECT_EQ(last.n_run, full.n_expected - 74u);
  EXPECT_TRUE(read_manifest(resumed).complete);
  EXPECT_EQ(untimed(read_records(resumed)), untimed(read_records(whole)));
  EXPECT_EQ(untimed(read_summary_json(resumed)), untimed(read_summary_json(whole)));
  // A rerun of a complete folder does nothing.
  EXPECT_EQ(run_sweep(spec, resumed, settings, {}, open_memory).n_run, 0u);
  // A folder of a different spec is refused.
  SweepSpec other = spec;
  other.seed = 4;
  EXPECT_THROW(run_sweep(other, resumed, settings, {}, open_memory), ConfigError);
}

TEST(Sweep, ShardsMergeIntoTheUnshardedResult) {
  const SweepSpec spec = spec_from(kSmallSpec);
  const fs::path whole = temp_dir("unsharded");
  SweepSettings settings;
  settings.threads = 1;
  ASSERT_TRUE(run_sweep(spec, whole, settings, {}, open_memory).complete);
  std::vector<fs::path> shards;
  std::size_t total = 0;
  for (int k = 3; k >= 1; --k) {  // any order
    SweepSettings s = settings;
    s.threads = 2;
    s.shard = Shard::parse(std::to_string(k) + "/3");
    shards.push_back(temp_dir("shard" + std::to_string(k)));
    const SweepResult r = run_sweep(spec, shards.back(), s, {}, open_memory);
    EXPECT_TRUE(r.complete);
    EXPECT_GT(r.n_expected, 0u);
    total += r.n_expected;
  }
  EXPECT_EQ(total, read_records(whole).size());
  // An incomplete set is refused, naming the missing shard (shards[2] is shard 1/3), unless
  // asked for: then it merges what is there and says it is incomplete.
  const fs::path partial = temp_dir("partial");
  try {
    merge_sweeps({shards[0], shards[1]}, partial);
    ADD_FAILURE() << "an incomplete set of shards was merged";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("shard 1/3 is missing"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(partial / "records.jsonl"));
  MergeSettings partial_ok;
  partial_ok.allow_incomplete = true;
  EXPECT_FALSE(merge_sweeps({shards[0], shards[1]}, partial, partial_ok).complete);
  // A folder the shard never wrote to is named; so is a set of another size than expected.
  try {
    merge_sweeps({shards[0], shards[1], temp_dir("never-started")}, partial);
    ADD_FAILURE() << "a set with a never-started shard was merged";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("never-started holds no shard"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("shard 1/3 is missing"), std::string::npos) << e.what();
  }
  MergeSettings four;
  four.expected_shards = 4;
  EXPECT_THROW(merge_sweeps(shards, temp_dir("four"), four), ConfigError);
  // An unfinished shard (stopped after 2 trials) is named with its count.
  {
    SweepSettings s = settings;
    s.shard = Shard::parse("2/3");
    s.abort_after_trials = 2;
    const fs::path cut = temp_dir("shard2-cut");
    ASSERT_FALSE(run_sweep(spec, cut, s, {}, open_memory).complete);
    try {
      merge_sweeps({shards[0], cut, shards[2]}, temp_dir("cut-merge"));
      ADD_FAILURE() << "a set with an unfinished shard was merged";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("shard 2/3 (" + cut.string() + ") is unfinished: 2 of"),
                std::string::npos)
          << e.what();
    }
  }
  const fs::path merged = temp_dir("merged");
  const MergeResult m = merge_sweeps(shards, merged);
  EXPECT_TRUE(m.complete);
  EXPECT_EQ(m.n_records, total);
  EXPECT_EQ(untimed(read_records(merged)), untimed(read_records(whole)));
  EXPECT_EQ(untimed(read_summary_json(merged)), untimed(read_summary_json(whole)));
  const Manifest mm = read_manifest(merged);
  EXPECT_TRUE(mm.complete);
  EXPECT_FALSE(mm.shard.has_value());
  EXPECT_EQ(mm.n_trials_expected, total);
  EXPECT_THROW(merge_sweeps({shards[0], shards[0]}, temp_dir("dup")), ConfigError);
  EXPECT_THROW(Shard::parse("4/3"), ConfigError);
  EXPECT_THROW(Shard::parse("0/3"), ConfigError);
}

// Per-stage statistics of a ladder, and initial errors of the successful trials alone, from
// hand-made records whose medians are known.
TEST(Summary, StagesInRunOrderAndInitialErrorsOfTheSuccessfulTrials) {
  std::vector<TrialRecord> records;
  for (int i = 0; i < 5; ++i) {
    TrialRecord r;
    r.key = fmt::format("d|{:06d}|ladder|20deg/1.5m|uniform|-|0", i);
    r.dataset = "d";
    r.domain = "sim";
    r.method = "ladder";
    r.range = "20deg/1.5m";
    r.protocol = "uniform";
    r.init_rot_err_deg = 10.0 + i;    // 10 .. 14
    r.init_trans_err_cm = 100.0 + i;  // 100 .. 104
    r.ok = i != 4;                    // the largest initial error fails
    r.rot_err_deg = 1.0 + i;
    r.trans_err_cm = 20.0 + i;
    // Stage names deliberately not in alphabetical order: the summary keeps the run order.
    r.stages = {{"stage1-20deg/1.5m", 0.1, 3.0 + i, 50.0 + 2 * i, 50.0 + 2 * i, std::nullopt},
                {"stage0-late", 0.2, 1.0 + i, 20.0 + i, 20.0 + i, std::nullopt}};
    records.push_back(r);
  }
  const Summary summary = compute_summary(records);
  ASSERT_EQ(summary.groups.size(), 1u);
  const GroupSummary& g = summary.groups[0];
  EXPECT_EQ(g.n, 5u);
  EXPECT_EQ(g.n_failed, 1u);
  EXPECT_DOUBLE_EQ(g.init_rot_deg.median, 12.0);     // all five trials
  EXPECT_DOUBLE_EQ(g.init_rot_deg_ok.median, 11.5);  // 10 .. 13
  EXPECT_DOUBLE_EQ(g.init_trans_cm_ok.median, 101.5);
  EXPECT_DOUBLE_EQ(g.rot_deg.median, 2.5);
  ASSERT_EQ(g.stages.size(), 2u);
  EXPECT_EQ(g.stages[0].name, "stage1-20deg/1.5m");
  EXPECT_EQ(g.stages[1].name, "stage0-late");
  EXPECT_EQ(g.stages[0].rot_deg.n, 4u);
  EXPECT_DOUBLE_EQ(g.stages[0].rot_deg.median, 4.5);    // 3, 4, 5, 6
  EXPECT_DOUBLE_EQ(g.stages[0].trans_cm.median, 53.0);  // 50, 52, 54, 56
  EXPECT_DOUBLE_EQ(g.stages[1].trans_cm.mean, 21.5);
  EXPECT_DOUBLE_EQ(g.stages[1].seconds.median, 0.2);
  const nlohmann::json j = to_json(summary);
  const auto& jg = j["groups"][0];
  ASSERT_EQ(jg["stages"].size(), 2u);
  EXPECT_EQ(jg["stages"][1]["name"], "stage0-late");
  EXPECT_DOUBLE_EQ(jg["stages"][0]["rot_deg"]["median"].get<double>(), 4.5);
  EXPECT_DOUBLE_EQ(jg["init_trans_cm_ok"]["median"].get<double>(), 101.5);
  // A single-stage method has no stage list.
  for (auto& r : records) r.stages.clear();
  EXPECT_TRUE(compute_summary(records).groups[0].stages.empty());
}

TEST(Sweep, SummaryHasGapsForSimAndRealAndBinsByInitialError) {
  const fs::path out = temp_dir("gap");
  SweepSettings settings;
  settings.threads = 2;
  ASSERT_TRUE(run_sweep(spec_from(kSmallSpec), out, settings, {}, open_memory).complete);
  const Summary s = summarize_folder(out);
  // 2 datasets x 2 methods x 5 ranges x 2 protocols.
  EXPECT_EQ(s.groups.size(), 40u);
  // Gaps: 2 methods x 5 ranges x 2 protocols x 2 metrics.
  EXPECT_EQ(s.gaps.size(), 40u);
  for (const auto& g : s.groups) {
    EXPECT_EQ(g.n, g.dataset == "sim" ? 12u : 6u);
    std::size_t binned = 0;
    for (const auto& b : g.rot_by_init) binned += b.n;
    EXPECT_EQ(binned, g.n - g.n_failed);
    EXPECT_EQ(g.domain, g.dataset == "sim" ? "sim" : "real");
  }
}

TEST(Sweep, LoadTimeRobustnessAxis) {
  const fs::path out = temp_dir("robust");
  const SweepSpec spec = spec_from(R"(
trials_per_frame: 2
ranges: [5deg/0.2m]
datasets: [{label: d, domain: sim, path: "mem://c/3"}, {label: e, domain: real, path: "mem://e/2"}]
methods: [identity]
robustness: {parameter: intrinsics_error, values: [0, 0.05], datasets: [d]}
)");
  ASSERT_TRUE(run_sweep(spec, out, {}, {}, open_memory).complete);
  const auto records = read_records(out);
  EXPECT_EQ(records.size(), 3u * 2u * 2u + 2u * 2u);
  std::size_t varied = 0;
  for (const auto& r : records) {
    if (r.dataset == "d") {
      ASSERT_TRUE(r.varied_param.has_value());
      EXPECT_EQ(*r.varied_param, "intrinsics_error");
      ++varied;
    } else {
      EXPECT_FALSE(r.varied_param.has_value());
    }
  }
  EXPECT_EQ(varied, 12u);

  MemoryDataset ds("mem://x", 1, 1);
  const Frame f = ds.load(0, {});
  const Frame k = apply_load_time_param(f, RobustnessParam::kIntrinsicsError, 0.05, 1);
  EXPECT_NEAR(k.camera.fx, 10.5, 1e-12);
  EXPECT_TRUE(k.T_cam_lidar.isApprox(f.T_cam_lidar));
  Frame big = f;
  for (int i = 0; i < 5000; ++i) big.cloud.points.push_back({10, 0, 0, 0});
  const Frame dropped = apply_load_time_param(big, RobustnessParam::kRayDropRate, 0.3, 2);
  EXPECT_NEAR(static_cast<double>(dropped.cloud.size()) / big.cloud.size(), 0.7, 0.03);
  const Frame noisy = apply_load_time_param(big, RobustnessParam::kRangeNoiseSigma, 0.05, 3);
  std::vector<double> dr;
  for (std::size_t i = 40; i < noisy.cloud.size(); ++i)
    dr.push_back(noisy.cloud.points[i].x - 10.0);
  EXPECT_NEAR(compute_stats(dr).std, 0.05, 0.004);
  EXPECT_NEAR(mean(dr), 0.0, 0.004);
}

TEST(Sweep, BadSpecsFailBeforeAnyWork) {
  methods::register_builtin_methods();
  const fs::path out = temp_dir("bad") / "never";
  auto expect_config = [&](const std::string& yaml, const std::string& needle) {
    try {
      SweepSpec spec = parse_sweep_spec(YAML::Load(yaml), "bad.yaml");
      run_sweep(spec, out, {}, {}, open_memory);
      ADD_FAILURE() << "no error for: " << yaml;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    } catch (const DataError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(out)) << "work started for: " << yaml;
  };
  const std::string ok_tail =
      "datasets: [{label: d, domain: sim, path: \"mem://a/2\"}]\nmethods: [identity]\n";
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: sim, path: \"mem://a/2\"}]\n"
      "methods: [nonsense]\n",
      "unknown method 'nonsense'");
  expect_config("ranges: []\n" + ok_tail, "empty");
  expect_config("ranges: [0deg/0m]\n" + ok_tail, "empty");
  expect_config("ranges: [10deg/0.5m]\ntrials: 3\n" + ok_tail, "'trials': unknown key");
  expect_config("ranges: [10deg/0.5m]\nprotocols: [gaussian]\n" + ok_tail, "protocol");
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: sim, path: \"/no/such\"}]\n"
      "methods: [identity]\n",
      "/no/such");
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: sim, path: \"mem://a/2\", "
      "frames: [5]}]\nmethods: [identity]\n",
      "frame index 5");
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: moon, path: \"mem://a/2\"}]\n"
      "methods: [identity]\n",
      "sim or real");
  expect_config("ranges: [10deg/0.5m]\n" + ok_tail + "robustness: {parameter: fog, values: [1]}\n",
                "unknown robustness parameter 'fog'");
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: sim, path: \"mem://a/2\"}]\n"
      "methods: [{name: perturbed-oracle, settings: {rotation_deg: {value: -1}}}]\n",
      "non-negative");
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: sim, path: \"mem://a/2\"}]\n"
      "methods: [{name: identity, settings: {speed: 2}}]\n",
      "'speed': unknown key");
  expect_config("ranges: [10deg/0.5m]\nmethods: [identity]\n", "datasets");
  expect_config(
      "ranges: [10deg/0.5m]\ndatasets: [{label: d, domain: sim, path: \"mem://a/2\"}, "
      "{label: d, domain: real, path: \"mem://b/2\"}]\nmethods: [identity]\n",
      "used twice");
}

TEST(Sweep, GeneratedDatasetAndRegenerateRobustnessAxis) {
  if (!generator_available()) GTEST_SKIP() << "this build has no render module";
  methods::register_builtin_methods();
  const fs::path dir = temp_dir("generate");
  write_file_atomic(dir / "spec.yaml", R"(
seed: 2
trials_per_frame: 2
ranges: [5deg/0.2m]
datasets:
  - {label: sim, domain: sim, path: seq, generate: {preset: fixture, frames: 2}}
methods: [identity, perturbed-oracle]
robustness: {parameter: ray_drop_rate, values: [0, 0.5], mode: regenerate}
)");
  SweepSpec spec = load_sweep_spec(dir / "spec.yaml");
  SweepSettings settings;
  settings.threads = 2;
  const SweepResult r = run_sweep(spec, dir / "out", settings);
  ASSERT_TRUE(r.complete);
  EXPECT_EQ(r.n_expected, 2u * 2u * 2u * 2u);
  // The base sequence and one sequence per value exist; the extrinsic is the same in all, and
  // dropping half the rays halves the points.
  const auto base = open_dataset(dir / "seq");
  const auto v0 = open_dataset(robustness_cache_dir(dir / "seq", RobustnessParam::kRayDropRate, 0));
  const auto v5 =
      open_dataset(robustness_cache_dir(dir / "seq", RobustnessParam::kRayDropRate, 0.5));
  const Frame f0 = v0->load(0), f5 = v5->load(0);
  EXPECT_TRUE(base->load(0).T_cam_lidar.isApprox(f0.T_cam_lidar, 1e-12));
  EXPECT_TRUE(f5.T_cam_lidar.isApprox(f0.T_cam_lidar, 1e-12));
  ASSERT_GT(f0.cloud.size(), 100u);
  EXPECT_NEAR(static_cast<double>(f5.cloud.size()) / static_cast<double>(f0.cloud.size()), 0.5,
              0.1);
  for (const auto& rec : read_records(dir / "out")) {
    EXPECT_TRUE(rec.T_gt.isApprox(f0.T_cam_lidar, 1e-9)) << rec.key;
    ASSERT_TRUE(rec.varied_param.has_value());
  }
  // A rerun regenerates nothing and runs nothing.
  EXPECT_EQ(run_sweep(load_sweep_spec(dir / "spec.yaml"), dir / "out", settings).n_run, 0u);
  // A parameter without a generator field is refused before any work, and so is a generator
  // parameter applied to loaded frames or a value out of its range.
  auto expect_refused = [&](const std::string& robustness, const std::string& needle) {
    write_file_atomic(dir / "bad.yaml",
                      "ranges: [5deg/0.2m]\n"
                      "datasets: [{label: sim, domain: sim, path: seq2, generate: {preset: "
                      "fixture, frames: 2}}]\nmethods: [identity]\nrobustness: " +
                          robustness + "\n");
    try {
      load_sweep_spec(dir / "bad.yaml");
      ADD_FAILURE() << "accepted: " << robustness;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_refused("{parameter: intrinsics_error, values: [0, 0.01], mode: regenerate}",
                 "no field in the generator's settings");
  expect_refused("{parameter: time_offset_s, values: [0, 0.01], mode: load}",
                 "cannot be applied to loaded frames");
  expect_refused("{parameter: scene_density, values: [1, 4]}", "scene density must be in [0, 3]");
  expect_refused("{parameter: time_offset_s, values: [0, 2]}", "within [-1, 1] s");
  EXPECT_FALSE(fs::exists(dir / "seq2"));
}

// Runs a one-dataset regenerate sweep of `identity` over `values` of `param` on a 1-frame
// fixture sequence, and returns frame 0 of each value's sequence.
std::vector<Frame> regenerated_frames(
    const fs::path& dir, const std::string& param, const std::vector<double>& values,
    const std::string& generate = "{preset: fixture, frames: 1}") {
  std::string list;
  for (double v : values) list += (list.empty() ? "" : ", ") + fmt::format("{:g}", v);
  write_file_atomic(dir / "spec.yaml",
                    fmt::format("seed: 3\nranges: [2deg/0.1m]\n"
                                "datasets: [{{label: sim, domain: sim, path: seq, generate: {}}}]\n"
                                "methods: [identity]\n"
                                "robustness: {{parameter: {}, values: [{}], mode: regenerate}}\n",
                                generate, param, list));
  SweepSettings settings;
  settings.threads = 2;
  const SweepResult r = run_sweep(load_sweep_spec(dir / "spec.yaml"), dir / "out", settings);
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(r.n_expected, values.size());
  std::vector<Frame> frames;
  for (double v : values)
    frames.push_back(
        open_dataset(robustness_cache_dir(dir / "seq", parse_robustness_param(param), v))->load(0));
  for (const auto& rec : read_records(dir / "out")) {
    EXPECT_TRUE(rec.T_gt.isApprox(frames.front().T_cam_lidar, 1e-9)) << rec.key;
    EXPECT_EQ(rec.varied_param.value_or(""), param);
  }
  return frames;
}

TEST(Sweep, RegenerateAxisTimeOffsetShiftsTheImageAlongTheEgoMotion) {
  if (!generator_available()) GTEST_SKIP() << "this build has no render module";
  methods::register_builtin_methods();
  // Analytic case: the ego car drives straight at 8 m/s toward a wall facing it. An image
  // taken dt late is taken 8 dt closer to the wall, so the rendered depth at the image centre
  // is 8 dt smaller, while calib.txt and the sweep stay nominal.
  const fs::path dir = temp_dir("time_offset");
  write_file_atomic(dir / "wall.yaml", R"(
name: wall
objects:
  - {name: wall, primitive: {type: box, size: [1, 80, 40]}, position: [40, 0, 0], material: brick,
     class: building}
materials: [{name: brick, albedo: [0.6, 0.3, 0.2], reflectivity: 0.4}]
trajectory: {type: spline, speed_mps: 8, points: [[-10, 0, 0], [0, 0, 0], [10, 0, 0]]}
)");
  constexpr double kDt = 0.05;
  const auto frames = regenerated_frames(
      dir, "time_offset_s", {0, kDt},
      "{preset: fixture, frames: 1, scene: " + (dir / "wall.yaml").string() + "}");
  auto centre_depth = [](const Frame& f) {
    const int u = static_cast<int>(std::lround(f.camera.cx)),
              v = static_cast<int>(std::lround(f.camera.cy));
    return static_cast<double>(f.depth.at<float>(v, u));
  };
  ASSERT_FALSE(frames[0].depth.empty());
  ASSERT_GT(centre_depth(frames[0]), 20.0);
  EXPECT_NEAR(centre_depth(frames[0]) - centre_depth(frames[1]), 8.0 * kDt, 1e-3);
  EXPECT_EQ(frames[0].cloud.size(), frames[1].cloud.size());
  EXPECT_TRUE(frames[1].T_cam_lidar.isApprox(frames[0].T_cam_lidar, 1e-12));
  // The scan is the same; only the image moved.
  for (std::size_t i = 0; i < frames[0].cloud.size(); i += 97)
    EXPECT_EQ(frames[0].cloud.points[i].x, frames[1].cloud.points[i].x);
}

TEST(Sweep, RegenerateAxisSceneDensityChangesTheProps) {
  if (!generator_available()) GTEST_SKIP() << "this build has no render module";
  methods::register_builtin_methods();
  const auto frames = regenerated_frames(temp_dir("density"), "scene_density", {0, 3});
  auto count = [](const Frame& f, std::uint16_t cls) {
    return std::count(f.cloud.label.begin(), f.cloud.label.end(), cls);
  };
  auto instances = [](const Frame& f) {
    return std::set<std::uint32_t>(f.cloud.instance.begin(), f.cloud.instance.end()).size();
  };
  ASSERT_FALSE(frames[0].cloud.label.empty());
  constexpr std::uint16_t kCar = 10, kTrunk = 71;  // SemanticKITTI ids (scenes/scene.hpp)
  EXPECT_EQ(count(frames[0], kCar), 0);
  EXPECT_EQ(count(frames[0], kTrunk), 0);
  EXPECT_GT(count(frames[1], kCar), 100);
  EXPECT_GT(instances(frames[1]), instances(frames[0]) + 5);
}

TEST(Sweep, RegenerateAxisImageBlurBlursBeforeTheSensorNoise) {
  if (!generator_available()) GTEST_SKIP() << "this build has no render module";
  methods::register_builtin_methods();
  const auto frames = regenerated_frames(temp_dir("blur"), "image_blur_sigma", {0, 2},
                                         "{preset: fixture, frames: 1, render: {sensor_noise: "
                                         "false}}");
  auto sharpness = [](const cv::Mat& bgr) {
    cv::Mat grey, lap;
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    cv::Laplacian(grey, lap, CV_64F);
    cv::Scalar m, sd;
    cv::meanStdDev(lap, m, sd);
    return sd[0] * sd[0];
  };
  ASSERT_EQ(frames[0].image.size(), frames[1].image.size());
  EXPECT_LT(sharpness(frames[1].image), 0.3 * sharpness(frames[0].image));
  // The ground truth is not blurred: depth maps agree exactly.
  EXPECT_EQ(cv::norm(frames[0].depth, frames[1].depth, cv::NORM_INF), 0.0);
}

// A method that reports which frames it was given, to check the validator's joint frames.
class FramesSeen final : public methods::Method {
 public:
  std::string name() const override { return "frames-seen"; }
  YAML::Node settings() const override { return YAML::Node(YAML::NodeType::Map); }
  methods::Estimate estimate(const Frame& frame, const SE3& T_init,
                             const methods::Context& context) override {
    methods::Estimate e;
    e.T_est = T_init;
    e.diagnostics["frame"] = static_cast<double>(frame.index);
    e.diagnostics["extra"] = static_cast<double>(context.extra_frames.size());
    for (std::size_t i = 0; i < context.extra_frames.size(); ++i)
      e.diagnostics[fmt::format("extra_{}", i)] =
          static_cast<double>(context.extra_frames[i]->index);
    return e;
  }
};

TEST(Sweep, JointFramesFillTheContextWithTheFollowingFrames) {
  methods::register_builtin_methods();
  methods::MethodRegistry::instance().add(
      "frames-seen", "test: reports its frames",
      [](const YAML::Node&) { return std::make_unique<FramesSeen>(); });
  const SweepSpec spec = spec_from(R"(
ranges: [2deg/0.1m]
datasets: [{label: s, domain: sim, path: "memseq://s/4"}]
methods: [{name: frames-seen, label: single}, {name: frames-seen, label: joint, joint_frames: 3}]
)");
  EXPECT_EQ(spec.methods[1].joint_frames, 3);
  EXPECT_EQ(spec_to_json(spec)["methods"][1]["joint_frames"], 3);
  const fs::path out = temp_dir("joint");
  ASSERT_TRUE(run_sweep(spec, out, {}, {}, open_memory).complete);
  const std::map<int, std::vector<int>> expected{
      {0, {1, 2}}, {1, {2, 3}}, {2, {3, 1}}, {3, {2, 1}}};
  std::size_t joint = 0;
  for (const auto& r : read_records(out)) {
    const int f = static_cast<int>(r.diagnostics.at("frame"));
    if (r.method == "single") {
      EXPECT_EQ(r.diagnostics.at("extra"), 0.0);
      continue;
    }
    ++joint;
    ASSERT_EQ(r.diagnostics.at("extra"), 2.0) << r.key;
    EXPECT_EQ(r.diagnostics.at("extra_0"), expected.at(f)[0]) << r.key;
    EXPECT_EQ(r.diagnostics.at("extra_1"), expected.at(f)[1]) << r.key;
  }
  EXPECT_EQ(joint, 4u);
  // Frames with different extrinsics cannot be fitted jointly: a clear error.
  const SweepSpec bad = spec_from(R"(
ranges: [2deg/0.1m]
datasets: [{label: s, domain: sim, path: "mem://s/3"}]
methods: [{name: frames-seen, joint_frames: 2}]
)");
  try {
    run_sweep(bad, temp_dir("joint_bad"), {}, {}, open_memory);
    ADD_FAILURE() << "joint frames with different extrinsics were accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("joint_frames"), std::string::npos) << e.what();
  }
  EXPECT_THROW(spec_from(R"(
ranges: [2deg/0.1m]
datasets: [{label: s, domain: sim, path: "memseq://s/3"}]
methods: [{name: frames-seen, joint_frames: 0}]
)"),
               ConfigError);
}

// --- real KITTI frames -----------------------------------------------------------------

TEST(Sweep, RealKittiObjectFramesKeepTheirCalibration) {
  const fs::path kitti = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";
  ASSERT_TRUE(fs::exists(kitti)) << "missing the shared KITTI samples " << kitti
                                 << " (README: ../shared/data, or CALIBENCH_SHARED)";
  methods::register_builtin_methods();
  const fs::path dir = temp_dir("kitti");
  write_file_atomic(dir / "spec.yaml",
                    "seed: 1\ntrials_per_frame: 2\nranges: [5deg/0.5m]\nprotocols: [fixed]\n"
                    "datasets: [{label: kitti, domain: real, path: " +
                        kitti.string() +
                        ", frames: {count: 2}}]\nmethods: [identity, perturbed-oracle]\n");
  const SweepSpec spec = load_sweep_spec(dir / "spec.yaml");
  SweepSettings settings;
  settings.threads = 2;
  ASSERT_TRUE(run_sweep(spec, dir / "out", settings).complete);
  const auto records = read_records(dir / "out");
  ASSERT_EQ(records.size(), 8u);
  const auto ds = open_dataset(kitti);
  for (const auto& r : records) {
    const auto calib = kitti::read_object_calib(kitti / "calib" / (r.frame + ".txt"));
    EXPECT_TRUE(r.T_gt.isApprox(calib.T_cam_lidar, 1e-9)) << r.key;
    // KITTI's Tr is orthonormal only to ~1e-7, yet the identity's errors under the fixed
    // protocol are exactly the range (E is formed with the general inverse of T_gt).
    EXPECT_NEAR(r.init_rot_err_deg, 5.0, 1e-9);
    EXPECT_NEAR(r.init_trans_err_cm, 50.0, 1e-9);
    if (r.method == "identity") {
      EXPECT_NEAR(r.rot_err_deg, 5.0, 1e-9);
      EXPECT_NEAR(r.trans_err_cm, 50.0, 1e-9);
    }
    if (r.method == "perturbed-oracle") {
      EXPECT_NEAR(r.rot_err_deg, 0.0, 1e-5);
    }
  }
}

TEST(Sweep, RealKittiObjectFramesCanBeFittedJointly) {
  // The object frames' calib files print one calibration with different digits (~3e-8 apart):
  // the same extrinsic, so a joint method may fit them together.
  const fs::path kitti = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";
  ASSERT_TRUE(fs::exists(kitti)) << "missing the shared KITTI samples " << kitti
                                 << " (README: ../shared/data, or CALIBENCH_SHARED)";
  methods::register_builtin_methods();
  const fs::path dir = temp_dir("kitti_joint");
  write_file_atomic(dir / "spec.yaml",
                    "ranges: [5deg/0.2m]\ndatasets: [{label: kitti, domain: "
                    "real, path: " +
                        kitti.string() + "}]\nmethods: [{name: identity, joint_frames: 3}]\n");
  ASSERT_TRUE(run_sweep(load_sweep_spec(dir / "spec.yaml"), dir / "out").complete);
  EXPECT_EQ(read_records(dir / "out").size(), 3u);
}

}  // namespace
}  // namespace calibench::validate
