#pragma once
// Rigid-body transforms on Eigen.
//
// Conventions (used everywhere in calibench):
//  * T_a_b maps points from frame b into frame a: p_a = T_a_b * p_b.
//    T_cam_lidar maps LiDAR points into the camera frame.
//  * Radians and metres inside; degrees and centimetres only at the reporting edge.
//  * Euler angles: roll about x, pitch about y, yaw about z, composed as
//      R = Rz(yaw) * Ry(pitch) * Rx(roll)
//    (intrinsic z-y'-x'', equivalently extrinsic x-y-z). This is the convention of KITTI's
//    devkit and of LCCNet's sampler. Recovered angles have pitch in [-pi/2, pi/2].
//  * Twists are ordered (rho, phi): translation part first, rotation part second.
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace calibench {

using SE3 = Eigen::Isometry3d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;

/// Skew-symmetric matrix [v]x such that [v]x * w = v x w.
Mat3 skew(const Vec3& v);

/// Rodrigues: rotation vector (axis * angle, rad) to rotation matrix.
Mat3 so3_exp(const Vec3& phi);
/// Inverse of so3_exp; the angle of the result lies in [0, pi].
Vec3 so3_log(const Mat3& R);

/// Exponential map of a twist (rho, phi) with the SO(3) left Jacobian for the translation.
SE3 se3_exp(const Vec6& xi);
/// Inverse of se3_exp.
Vec6 se3_log(const SE3& T);

/// Build a transform from a rotation vector and a translation (no Jacobian coupling).
SE3 make_transform(const Vec3& rotation_vector, const Vec3& translation);
SE3 make_transform(const Mat3& R, const Vec3& t);

/// Euler angles (roll, pitch, yaw) in calibench's convention, see the file comment.
Mat3 rotation_from_euler(double roll, double pitch, double yaw);
Vec3 euler_from_rotation(const Mat3& R);

/// Unit quaternion with a canonical sign (w >= 0), so q and -q compare equal.
Eigen::Quaterniond canonical_quaternion(const Eigen::Quaterniond& q);
/// Angle between two rotations given as quaternions, robust to the sign ambiguity (rad).
double quaternion_angle(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);

/// Geodesic distance on SO(3): the angle of R_a * R_b^T, in [0, pi] (rad).
double rotation_distance(const Mat3& R_a, const Mat3& R_b);
/// Angle of a single rotation (rad), numerically stable near 0 and pi.
double rotation_angle(const Mat3& R);

/// The error of an extrinsic estimate, as the literature measures it. E = T_est * T_gt^-1 is
/// the residual decalibration in the camera frame (the frame of the sampler's T_delta, so an
/// estimate equal to T_init = T_delta * T_gt gives E = T_delta exactly).
///  * rotation_rad: the geodesic angle of R_E, in [0, pi];
///  * translation_m: |t(E)|, the norm of the residual's translation. This is the headline
///    translation error: LCCNet's evaluate_calib.py and the re-implementations the literature
///    compares against report it;
///  * translation_diff_m: |t_est - t_gt|. It differs from |t(E)| by the rotated lever arm
///    (R_E - I) t_gt, since t(E) = t_est - R_E t_gt.
struct CalibrationError {
  SE3 E = SE3::Identity();
  double rotation_rad = 0.0;
  double translation_m = 0.0;
  double translation_diff_m = 0.0;
};
CalibrationError calibration_error(const SE3& T_est, const SE3& T_gt);

/// Re-orthonormalise a nearly orthonormal matrix (nearest rotation, via SVD).
Mat3 nearest_rotation(const Mat3& M);

/// 3x4 row-major [R | t] as KITTI writes it.
Eigen::Matrix<double, 3, 4> to_3x4(const SE3& T);
SE3 from_3x4(const Eigen::Matrix<double, 3, 4>& M);

}  // namespace calibench
