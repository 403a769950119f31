#include "calibench/validate/metrics.hpp"

#include <cmath>

namespace calibench::validate {

namespace {
constexpr double kRadToDeg = 180.0 / M_PI;
}

PoseErrors pose_errors(const SE3& T_est, const SE3& T_gt) {
  PoseErrors e;
  // rotation_distance uses atan2(|sin|, cos) of R_est R_gt^T: accurate at 0 and at 180 deg,
  // and independent of any quaternion sign.
  e.rotation_deg = rotation_distance(T_est.linear(), T_gt.linear()) * kRadToDeg;
  e.translation_cm = (T_est.translation() - T_gt.translation()).norm() * 100.0;
  // E = T_est * T_gt^-1: the residual decalibration in the camera frame, the same frame as
  // the sampler's T_delta (T_init = T_delta * T_gt), so identity gives back T_delta exactly.
  const SE3 E = T_est * T_gt.inverse();
  const Vec3 rpy = euler_from_rotation(E.linear());
  e.axis.x_cm = E.translation().x() * 100.0;
  e.axis.y_cm = E.translation().y() * 100.0;
  e.axis.z_cm = E.translation().z() * 100.0;
  e.axis.roll_deg = rpy.x() * kRadToDeg;
  e.axis.pitch_deg = rpy.y() * kRadToDeg;
  e.axis.yaw_deg = rpy.z() * kRadToDeg;
  return e;
}

}  // namespace calibench::validate
