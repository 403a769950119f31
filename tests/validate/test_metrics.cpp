// Tests of the validator's pose-error metrics against hand-computed cases, and of records
// written by an older metrics version, recomputed from their poses.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/random.hpp"
#include "calibench/core/transform.hpp"
#include "calibench/validate/metrics.hpp"
#include "calibench/validate/record.hpp"
#include "validate_fixtures.hpp"

namespace calibench::validate {
namespace {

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

}  // namespace
}  // namespace calibench::validate
