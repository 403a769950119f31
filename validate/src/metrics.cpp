#include "calibench/validate/metrics.hpp"

#include <cmath>
#include <limits>

namespace calibench::validate {

namespace {
constexpr double kRadToDeg = 180.0 / M_PI;
}

PoseErrors pose_errors(const SE3& T_est, const SE3& T_gt) {
  if (!T_est.matrix().allFinite() || !T_gt.matrix().allFinite()) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    PoseErrors e;
    e.rotation_deg = e.translation_cm = e.translation_diff_cm = nan;
    e.axis = {nan, nan, nan, nan, nan, nan};
    return e;
  }
  // E = T_est * T_gt^-1: the residual decalibration in the camera frame, the same frame as
  // the sampler's T_delta (T_init = T_delta * T_gt), so identity gives back T_delta exactly.
  const CalibrationError c = calibration_error(T_est, T_gt);
  PoseErrors e;
  e.rotation_deg = c.rotation_rad * kRadToDeg;
  e.translation_cm = c.translation_m * 100.0;
  e.translation_diff_cm = c.translation_diff_m * 100.0;
  const Vec3 rpy = euler_from_rotation(c.E.linear());
  e.axis.x_cm = c.E.translation().x() * 100.0;
  e.axis.y_cm = c.E.translation().y() * 100.0;
  e.axis.z_cm = c.E.translation().z() * 100.0;
  e.axis.roll_deg = rpy.x() * kRadToDeg;
  e.axis.pitch_deg = rpy.y() * kRadToDeg;
  e.axis.yaw_deg = rpy.z() * kRadToDeg;
  return e;
}

}  // namespace calibench::validate
