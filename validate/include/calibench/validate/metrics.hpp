#pragma once
// Per-trial error metrics of an extrinsic estimate against the ground truth, from the residual
// E = T_est * T_gt^-1 (core's calibration_error):
//
//  * rotation error: geodesic angle of R_E, in [0, 180] degrees;
//  * translation error: |t(E)|, centimetres. The headline figure, as LCCNet's evaluation
//    script and the re-implementations the literature compares against report it;
//  * translation difference: |t_est - t_gt|, centimetres, a second, named figure. It differs
//    from |t(E)| by the rotated lever arm (R_E - I) t_gt (up to ~10 cm at 20 deg on KITTI);
//  * signed per-axis errors of E: its translation (x, y, z, cm, camera axes) and its Euler
//    angles (roll, pitch, yaw, degrees) in core's convention R = Rz(yaw) Ry(pitch) Rx(roll).
//    Each trial keeps its own components; statistics over axes are taken over all trials
//    (never one frame's components as LCCNet's script does).
#include "calibench/core/transform.hpp"

namespace calibench::validate {

/// Version of the metric definitions written into every record (`metrics_version`). Version
/// 1 (records without the field) had translation error |t_est - t_gt|; version 2 has |t(E)|
/// and keeps |t_est - t_gt| as `trans_diff_cm`.
inline constexpr int kMetricsVersion = 2;

struct AxisErrors {
  double x_cm = 0, y_cm = 0, z_cm = 0;
  double roll_deg = 0, pitch_deg = 0, yaw_deg = 0;
};

struct PoseErrors {
  double rotation_deg = 0;
  double translation_cm = 0;       ///< |t(E)|, E = T_est T_gt^-1 (the papers' metric)
  double translation_diff_cm = 0;  ///< |t_est - t_gt|
  AxisErrors axis;
};

/// Errors of T_est against T_gt (both T_cam_lidar). Robust near 180 degrees; every error is
/// NaN when either transform is not finite (a method that returned garbage).
PoseErrors pose_errors(const SE3& T_est, const SE3& T_gt);

}  // namespace calibench::validate
