#pragma once
// Per-trial error metrics of an extrinsic estimate against the ground truth.
//
//  * rotation error: geodesic angle of R_est * R_gt^T, in [0, 180] degrees;
//  * translation error: |t_est - t_gt|, centimetres;
//  * signed per-axis errors of E = T_est * T_gt^-1: its translation (x, y, z, cm, camera axes)
//    and its Euler angles (roll, pitch, yaw, degrees) in core's convention
//    R = Rz(yaw) Ry(pitch) Rx(roll). Each trial keeps its own components; statistics over
//    axes are taken over all trials (never one frame's components as LCCNet's script does).
#include "calibench/core/transform.hpp"

namespace calibench::validate {

struct AxisErrors {
  double x_cm = 0, y_cm = 0, z_cm = 0;
  double roll_deg = 0, pitch_deg = 0, yaw_deg = 0;
};

struct PoseErrors {
  double rotation_deg = 0;
  double translation_cm = 0;
  AxisErrors axis;
};

/// Errors of T_est against T_gt (both T_cam_lidar). Robust near 180 degrees.
PoseErrors pose_errors(const SE3& T_est, const SE3& T_gt);

}  // namespace calibench::validate
