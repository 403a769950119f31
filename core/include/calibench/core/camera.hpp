#pragma once
// Pinhole camera with optional plumb-bob distortion and KITTI's rectified-P offset.
//
// One implementation, templated on the scalar, serves the projection code, the renderer,
// Ceres cost functions (Jets) and the validator, so they can never disagree.
//
// Frames: KITTI's `Tr` maps LiDAR points into rectified camera 0. Cameras 1-3 share its
// rectified orientation but sit at a baseline; KITTI folds that into the 4th column of P_i:
//   P_i = K [I | b_i],  b_i = K^-1 * P_i.col(3)   (b_i is in metres, in camera-0 axes).
// calibench keeps T_cam_lidar in the rectified camera-0 frame (exactly KITTI's Tr) and the
// camera model carries b_i as `offset`: a camera-frame point X is seen by camera i at X + b_i.
#include <array>
#include <optional>
#include <string>

#include <Eigen/Core>

namespace calibench {

struct CameraModel {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  /// Plumb-bob (OpenCV/ROS) coefficients k1, k2, p1, p2, k3. All zero for rectified images.
  std::array<double, 5> distortion{0, 0, 0, 0, 0};
  /// Baseline offset b (metres) from the 4th column of a rectified P; zero for camera 0.
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();

  /// From a KITTI rectified 3x4 P matrix (P_rect_02, or P2 in calib files).
  static CameraModel from_P(const Eigen::Matrix<double, 3, 4>& P, int width, int height);
  /// The 3x4 P matrix this model stands for (distortion aside).
  Eigen::Matrix<double, 3, 4> P() const;
  Eigen::Matrix3d K() const;
  bool has_distortion() const;
  /// Throws calibench::Error naming what is wrong (non-positive size or focal length, NaN).
  void validate() const;
  /// Camera with the image scaled by s (intrinsics scaled, size rounded).
  CameraModel scaled(double s) const;

  /// Camera-frame point -> pixel. Returns false when the point is not in front of the camera
  /// (z <= min_depth after the offset). Pixel centres are at integer coordinates (OpenCV).
  template <typename T>
  bool project(const Eigen::Matrix<T, 3, 1>& p_cam, Eigen::Matrix<T, 2, 1>& uv,
               double min_depth = 1e-6) const {
    const Eigen::Matrix<T, 3, 1> p = p_cam + offset.cast<T>();
    if (!(p.z() > T(min_depth))) return false;
    const T x = p.x() / p.z();
    const T y = p.y() / p.z();
    T xd = x, yd = y;
    if (has_distortion()) distort(x, y, xd, yd);
    uv.x() = T(fx) * xd + T(cx);
    uv.y() = T(fy) * yd + T(cy);
    return true;
  }

  /// Normalised image coordinates -> distorted normalised coordinates (plumb bob).
  template <typename T>
  void distort(const T& x, const T& y, T& xd, T& yd) const {
    const T k1(distortion[0]), k2(distortion[1]), p1(distortion[2]), p2(distortion[3]),
        k3(distortion[4]);
    const T r2 = x * x + y * y;
    const T radial = T(1) + r2 * (k1 + r2 * (k2 + r2 * k3));
    xd = x * radial + T(2) * p1 * x * y + p2 * (r2 + T(2) * x * x);
    yd = y * radial + p1 * (r2 + T(2) * y * y) + T(2) * p2 * x * y;
  }

  /// Inverse of distort(), by fixed-point iteration (converges for realistic lenses).
  void undistort(double xd, double yd, double& x, double& y, int iterations = 20) const;

  /// Pixel -> unit ray direction in the camera frame. The ray starts at `center()`.
  Eigen::Vector3d ray_direction(double u, double v) const;
  /// Optical centre of this camera in the camera-0 frame: -offset.
  Eigen::Vector3d center() const { return -offset; }

  bool in_image(double u, double v) const {
    return u >= -0.5 && v >= -0.5 && u < width - 0.5 && v < height - 0.5;
  }
};

/// Named presets, for example "kitti-p2" (1242x375, the 2011_09_26 P2) or "fixture" (a small
/// 16:5 image for test fixtures). Throws on an unknown name, listing the known ones.
CameraModel camera_preset(const std::string& name);

}  // namespace calibench
