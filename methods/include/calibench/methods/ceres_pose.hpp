#pragma once
// The pose parametrisation the Ceres-based methods (edges, mutual_info) optimise: a twist
// x = (rho, phi) applied on the left of T_init, T(x) = [R(phi) | rho] * T_init, so a LiDAR
// point p seen at p0 = T_init * p in the camera frame moves to R(phi) p0 + rho. Templated for
// ceres::Jet. Only targets that link Ceres include this header.
#include <ceres/rotation.h>

#include <Eigen/Core>

#include "calibench/core/transform.hpp"

namespace calibench::methods {

/// R(phi) p0 + rho for x = (rho, phi); p0 of doubles or of the Jet type (a point that depends
/// on other parameters, such as the edge fit's sweep correction).
template <typename T, typename Derived>
Eigen::Matrix<T, 3, 1> apply_twist(const T* x, const Eigen::MatrixBase<Derived>& p0) {
  const T p[3] = {T(p0.x()), T(p0.y()), T(p0.z())};
  T q[3];
  ceres::AngleAxisRotatePoint(x + 3, p, q);
  return Eigen::Matrix<T, 3, 1>(q[0] + x[0], q[1] + x[1], q[2] + x[2]);
}

/// T(x) = [R(phi) | rho] * T_init.
inline SE3 pose_from_twist(const double* x, const SE3& T_init) {
  return make_transform(so3_exp(Vec3(x[3], x[4], x[5])), Vec3(x[0], x[1], x[2])) * T_init;
}

/// The twist x with pose_from_twist(x, T_init) = T.
inline void twist_from_pose(const SE3& T, const SE3& T_init, double* x) {
  const SE3 D = T * T_init.inverse();
  const Vec3 phi = so3_log(D.linear());
  for (int i = 0; i < 3; ++i) {
    x[i] = D.translation()[i];
    x[3 + i] = phi[i];
  }
}

}  // namespace calibench::methods
