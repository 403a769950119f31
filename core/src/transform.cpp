#include "calibench/core/transform.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/LU>
#include <Eigen/SVD>

namespace calibench {

Mat3 skew(const Vec3& v) {
  Mat3 S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

Mat3 so3_exp(const Vec3& phi) {
  const double theta = phi.norm();
  if (theta < 1e-12) return Mat3::Identity() + skew(phi);
  return Eigen::AngleAxisd(theta, phi / theta).toRotationMatrix();
}

double rotation_angle(const Mat3& R) {
  // atan2 of |sin| and cos is accurate near both 0 and pi, unlike acos of the trace.
  const Vec3 axis_sin(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  const double s = 0.5 * axis_sin.norm();
  const double c = 0.5 * (R.trace() - 1.0);
  return std::atan2(s, c);
}

Vec3 so3_log(const Mat3& R) {
  const double theta = rotation_angle(R);
  const Vec3 w(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  if (theta < 1e-7) return 0.5 * w;  // first order
  if (M_PI - theta > 1e-4) return theta / (2.0 * std::sin(theta)) * w;
  // Near pi: sym(R) = cos(theta) I + (1 - cos(theta)) a a^T gives the axis up to sign;
  // the (small) antisymmetric part w fixes the sign.
  const double c = std::cos(theta);
  const Mat3 A = (0.5 * (R + R.transpose()) - c * Mat3::Identity()) / (1.0 - c);
  int k = 0;
  A.diagonal().maxCoeff(&k);
  Vec3 axis = A.col(k) / std::sqrt(std::max(A(k, k), 1e-300));
  axis.normalize();
  if (axis.dot(w) < 0) axis = -axis;
  return theta * axis;
}

namespace {
// Left Jacobian of SO(3) and its inverse.
Mat3 left_jacobian(const Vec3& phi) {
  const double theta = phi.norm();
  const Mat3 S = skew(phi);
  if (theta < 1e-6) return Mat3::Identity() + 0.5 * S + S * S / 6.0;
  const double t2 = theta * theta;
  return Mat3::Identity() + (1 - std::cos(theta)) / t2 * S +
         (theta - std::sin(theta)) / (t2 * theta) * S * S;
}
}  // namespace

SE3 se3_exp(const Vec6& xi) {
  SE3 T = SE3::Identity();
  const Vec3 rho = xi.head<3>();
  const Vec3 phi = xi.tail<3>();
  T.linear() = so3_exp(phi);
  T.translation() = left_jacobian(phi) * rho;
  return T;
}

Vec6 se3_log(const SE3& T) {
  const Vec3 phi = so3_log(T.linear());
  Vec6 xi;
  xi.head<3>() = left_jacobian(phi).inverse() * T.translation();
  xi.tail<3>() = phi;
  return xi;
}

SE3 make_transform(const Vec3& rotation_vector, const Vec3& translation) {
  return make_transform(so3_exp(rotation_vector), translation);
}

SE3 make_transform(const Mat3& R, const Vec3& t) {
  SE3 T = SE3::Identity();
  T.linear() = R;
  T.translation() = t;
  return T;
}

Mat3 rotation_from_euler(double roll, double pitch, double yaw) {
  return (Eigen::AngleAxisd(yaw, Vec3::UnitZ()) * Eigen::AngleAxisd(pitch, Vec3::UnitY()) *
          Eigen::AngleAxisd(roll, Vec3::UnitX()))
      .toRotationMatrix();
}

Vec3 euler_from_rotation(const Mat3& R) {
  // R = Rz(y) Ry(p) Rx(r):  R(2,0) = -sin p, R(2,1) = cos p sin r, R(2,2) = cos p cos r,
  //                          R(1,0) = sin y cos p, R(0,0) = cos y cos p.
  const double sp = std::clamp(-R(2, 0), -1.0, 1.0);
  const double pitch = std::asin(sp);
  double roll, yaw;
  if (std::abs(sp) < 1.0 - 1e-12) {
    roll = std::atan2(R(2, 1), R(2, 2));
    yaw = std::atan2(R(1, 0), R(0, 0));
  } else {  // gimbal lock: put everything into yaw
    roll = 0.0;
    yaw = std::atan2(-R(0, 1), R(1, 1));
  }
  return {roll, pitch, yaw};
}

Eigen::Quaterniond canonical_quaternion(const Eigen::Quaterniond& q) {
  Eigen::Quaterniond n = q.normalized();
  if (n.w() < 0 || (n.w() == 0 && n.vec().x() < 0)) n.coeffs() = -n.coeffs();
  return n;
}

double quaternion_angle(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  // 2 * atan2(|vec part of a^-1 b|, |w|) is stable for small angles, unlike 2 acos(d).
  const Eigen::Quaterniond r = a.normalized().conjugate() * b.normalized();
  return 2.0 * std::atan2(r.vec().norm(), std::abs(r.w()));
}

double rotation_distance(const Mat3& R_a, const Mat3& R_b) {
  return rotation_angle(R_a * R_b.transpose());
}

CalibrationError calibration_error(const SE3& T_est, const SE3& T_gt) {
  CalibrationError e;
  // The general inverse, not the isometry's transpose: KITTI's Tr is orthonormal to ~1e-7
  // only, and R_gt^T would leave that much of T_gt in E (so an estimate of T_delta * T_gt
  // would not give back T_delta to machine precision).
  e.E.matrix() = T_est.matrix() * T_gt.matrix().inverse();
  e.rotation_rad = rotation_angle(e.E.linear());
  e.translation_m = e.E.translation().norm();
  e.translation_diff_m = (T_est.translation() - T_gt.translation()).norm();
  return e;
}

Mat3 nearest_rotation(const Mat3& M) {
  Eigen::JacobiSVD<Mat3> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 D = Mat3::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

Eigen::Matrix<double, 3, 4> to_3x4(const SE3& T) {
  return T.matrix().topRows<3>();
}

SE3 from_3x4(const Eigen::Matrix<double, 3, 4>& M) {
  SE3 T = SE3::Identity();
  T.linear() = M.leftCols<3>();
  T.translation() = M.col(3);
  return T;
}

}  // namespace calibench
