// Transform algebra and the decalibration sampler.
#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/random.hpp"
#include "calibench/core/transform.hpp"

using namespace calibench;

namespace {
constexpr double kDeg = M_PI / 180.0;

SE3 random_transform(Rng& rng, double max_angle = M_PI) {
  return make_transform(Vec3(rng.uniform(0, max_angle) * rng.unit_vector()),
                        Vec3(rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-5, 5)));
}

// Kolmogorov-Smirnov statistic of samples against U(lo, hi).
double ks_uniform(std::vector<double> x, double lo, double hi) {
  std::sort(x.begin(), x.end());
  const double n = static_cast<double>(x.size());
  double d = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double F = (x[i] - lo) / (hi - lo);
    d = std::max({d, std::abs(F - i / n), std::abs((i + 1) / n - F)});
  }
  return d;
}
}  // namespace

TEST(Transform, InverseComposesToIdentity) {
  Rng rng(1);
  for (int i = 0; i < 200; ++i) {
    const SE3 T = random_transform(rng);
    EXPECT_TRUE((T * T.inverse()).matrix().isApprox(Eigen::Matrix4d::Identity(), 1e-12));
  }
}

TEST(Transform, ExpLogRoundTrip) {
  Rng rng(2);
  for (int i = 0; i < 500; ++i) {
    Vec6 xi;
    xi.head<3>() = Vec3(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3));
    xi.tail<3>() = rng.uniform(0, M_PI - 1e-3) * rng.unit_vector();
    const Vec6 back = se3_log(se3_exp(xi));
    EXPECT_LT((back - xi).norm(), 1e-9) << "i=" << i;
  }
  // so3 near pi and near zero.
  for (double angle : {0.0, 1e-10, 1e-5, M_PI - 1e-6, M_PI}) {
    const Vec3 phi = angle * Vec3(1, 2, 3).normalized();
    const Mat3 R = so3_exp(phi);
    EXPECT_LT(rotation_distance(so3_exp(so3_log(R)), R), 1e-7) << angle;
    EXPECT_NEAR(so3_log(R).norm(), angle, 1e-6);
  }
}

TEST(Transform, GeodesicDistanceIsRotationAngle) {
  Rng rng(3);
  for (int i = 0; i < 500; ++i) {
    const double angle = rng.uniform(0, M_PI);
    const Vec3 axis = rng.unit_vector();
    const Mat3 R_b = random_transform(rng).linear();
    const Mat3 R_a = so3_exp(angle * axis) * R_b;
    EXPECT_NEAR(rotation_distance(R_a, R_b), angle, 1e-9);
    EXPECT_NEAR(rotation_distance(R_b, R_a), angle, 1e-9);
  }
  EXPECT_NEAR(rotation_angle(so3_exp(Vec3(0, 0, 1e-9))), 1e-9, 1e-15);
}

TEST(Transform, EulerConventionMatchesDocumentedAxes) {
  // Yaw of 90 degrees turns x into y; roll of 90 degrees turns y into z.
  EXPECT_TRUE((rotation_from_euler(0, 0, M_PI / 2) * Vec3::UnitX()).isApprox(Vec3::UnitY(), 1e-12));
  EXPECT_TRUE((rotation_from_euler(M_PI / 2, 0, 0) * Vec3::UnitY()).isApprox(Vec3::UnitZ(), 1e-12));
  EXPECT_TRUE((rotation_from_euler(0, M_PI / 2, 0) * Vec3::UnitZ()).isApprox(Vec3::UnitX(), 1e-12));
  Rng rng(4);
  for (int i = 0; i < 500; ++i) {
    const Vec3 rpy(rng.uniform(-M_PI, M_PI), rng.uniform(-M_PI / 2 + 1e-3, M_PI / 2 - 1e-3),
                   rng.uniform(-M_PI, M_PI));
    EXPECT_LT((euler_from_rotation(rotation_from_euler(rpy.x(), rpy.y(), rpy.z())) - rpy).norm(),
              1e-9);
  }
}

TEST(Transform, QuaternionSignHandling) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.3, Vec3(0, 1, 0)));
  Eigen::Quaterniond neg = q;
  neg.coeffs() = -q.coeffs();
  EXPECT_NEAR(quaternion_angle(q, neg), 0.0, 1e-12);
  EXPECT_TRUE(canonical_quaternion(neg).coeffs().isApprox(q.coeffs()));
  EXPECT_GE(canonical_quaternion(neg).w(), 0.0);
  const Eigen::Quaterniond r(Eigen::AngleAxisd(0.5, Vec3(0, 1, 0)));
  EXPECT_NEAR(quaternion_angle(q, r), 0.2, 1e-12);
  Eigen::Quaterniond rn = r;
  rn.coeffs() = -r.coeffs();
  EXPECT_NEAR(quaternion_angle(q, rn), 0.2, 1e-12);
}

TEST(Transform, NearestRotationAndThreeByFour) {
  Rng rng(5);
  const SE3 T = random_transform(rng);
  const Mat3 noisy = T.linear() + 1e-4 * Mat3::Random();
  const Mat3 R = nearest_rotation(noisy);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_TRUE((R * R.transpose()).isApprox(Mat3::Identity(), 1e-12));
  EXPECT_TRUE(from_3x4(to_3x4(T)).isApprox(T));
}

TEST(Decalibration, RangeParsing) {
  const DecalibRange r = DecalibRange::parse("10,0.5");
  EXPECT_NEAR(r.max_rotation_rad, 10 * kDeg, 1e-15);
  EXPECT_DOUBLE_EQ(r.max_translation_m, 0.5);
  EXPECT_EQ(DecalibRange::parse("20deg/1.5m").label(), "20deg/1.5m");
  EXPECT_THROW(DecalibRange::parse("ten"), ConfigError);
  EXPECT_THROW(DecalibRange::parse("-1,0.5"), ConfigError);
  EXPECT_THROW(parse_protocol("gaussian"), ConfigError);
  EXPECT_EQ(parse_protocol("uniform"), DecalibProtocol::kUniformPerAxis);
}

TEST(Decalibration, ReproducibleAndOrderIndependent) {
  const DecalibrationSampler a(DecalibRange::from_deg_m(10, 0.5), DecalibProtocol::kUniformPerAxis,
                               42);
  const DecalibrationSampler b(DecalibRange::from_deg_m(10, 0.5), DecalibProtocol::kUniformPerAxis,
                               42);
  const DecalibrationSampler c(DecalibRange::from_deg_m(10, 0.5), DecalibProtocol::kUniformPerAxis,
                               43);
  EXPECT_TRUE(a.sample(7).isApprox(b.sample(7), 0));
  EXPECT_FALSE(a.sample(7).isApprox(c.sample(7), 1e-6));
  EXPECT_FALSE(a.sample(7).isApprox(a.sample(8), 1e-6));
  const SE3 T_gt = make_transform(Vec3(0.1, -0.2, 0.3), Vec3(0.27, -0.08, -0.06));
  EXPECT_TRUE(a.perturb(T_gt, 3).isApprox(a.sample(3) * T_gt));
}

// (a): each Euler angle and translation axis is U(-R, R) / U(-T, T). Two-sided KS at
// alpha = 0.001 per axis (Bonferroni over 6 axes gives a family-wise 0.006): with n = 4000 the
// critical value is 1.95 / sqrt(n).
TEST(Decalibration, UniformPerAxisIsUniform) {
  const double R = 10 * kDeg, T = 0.5;
  const DecalibrationSampler s({R, T}, DecalibProtocol::kUniformPerAxis, 2024);
  const int n = 4000;
  std::vector<std::vector<double>> axes(6);
  for (int i = 0; i < n; ++i) {
    const SE3 d = s.sample(i);
    const Vec3 rpy = euler_from_rotation(d.linear());
    for (int k = 0; k < 3; ++k) axes[k].push_back(rpy[k]);
    for (int k = 0; k < 3; ++k) axes[3 + k].push_back(d.translation()[k]);
  }
  const double critical = 1.95 / std::sqrt(static_cast<double>(n));
  for (int k = 0; k < 3; ++k)
    EXPECT_LT(ks_uniform(axes[k], -R, R), critical) << "rotation axis " << k;
  for (int k = 0; k < 3; ++k)
    EXPECT_LT(ks_uniform(axes[3 + k], -T, T), critical) << "translation axis " << k;
  // A wrong distribution is rejected by the same test: the squares of uniform draws are not
  // uniform.
  std::vector<double> squared;
  for (double v : axes[3]) squared.push_back(v * v / T);
  EXPECT_GT(ks_uniform(squared, 0, T), critical);
}

TEST(Decalibration, MagnitudeThenDirectionHasUniformMagnitudes) {
  const double R = 10 * kDeg, T = 0.5;
  const DecalibrationSampler s({R, T}, DecalibProtocol::kMagnitudeThenDirection, 7);
  const int n = 4000;
  std::vector<double> angles, norms, zs;
  for (int i = 0; i < n; ++i) {
    const SE3 d = s.sample(i);
    angles.push_back(rotation_angle(d.linear()));
    norms.push_back(d.translation().norm());
    zs.push_back(d.translation().normalized().z());  // uniform on the sphere => z ~ U(-1, 1)
  }
  const double critical = 1.95 / std::sqrt(static_cast<double>(n));
  EXPECT_LT(ks_uniform(angles, 0, R), critical);
  EXPECT_LT(ks_uniform(norms, 0, T), critical);
  EXPECT_LT(ks_uniform(zs, -1, 1), critical);
}

TEST(Decalibration, FixedMagnitude) {
  const DecalibrationSampler s(DecalibRange::from_deg_m(5, 0.2), DecalibProtocol::kFixedMagnitude,
                               9);
  for (int i = 0; i < 100; ++i) {
    const SE3 d = s.sample(i);
    EXPECT_NEAR(rotation_angle(d.linear()), 5 * kDeg, 1e-12);
    EXPECT_NEAR(d.translation().norm(), 0.2, 1e-12);
  }
}
