#include "calibench/core/camera.hpp"

#include <cmath>

#include <fmt/format.h>
#include <Eigen/LU>

#include "calibench/core/error.hpp"

namespace calibench {

CameraModel CameraModel::from_P(const Eigen::Matrix<double, 3, 4>& P, int width, int height) {
  CameraModel c;
  c.width = width;
  c.height = height;
  c.fx = P(0, 0);
  c.fy = P(1, 1);
  c.cx = P(0, 2);
  c.cy = P(1, 2);
  c.offset = c.K().inverse() * P.col(3);
  return c;
}

Eigen::Matrix3d CameraModel::K() const {
  Eigen::Matrix3d K;
  K << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return K;
}

Eigen::Matrix<double, 3, 4> CameraModel::P() const {
  Eigen::Matrix<double, 3, 4> P;
  P.leftCols<3>() = K();
  P.col(3) = K() * offset;
  return P;
}

bool CameraModel::has_distortion() const {
  for (double d : distortion)
    if (d != 0.0) return true;
  return false;
}

void CameraModel::validate() const {
  if (width <= 0 || height <= 0)
    throw ConfigError(fmt::format("camera: image size {}x{} must be positive", width, height));
  if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy))
    throw ConfigError(
        fmt::format("camera: focal lengths fx={} fy={} must be positive and finite", fx, fy));
  if (!std::isfinite(cx) || !std::isfinite(cy) || !offset.allFinite())
    throw ConfigError("camera: principal point and offset must be finite");
  for (double d : distortion)
    if (!std::isfinite(d)) throw ConfigError("camera: distortion coefficients must be finite");
}

CameraModel CameraModel::scaled(double s) const {
  CameraModel c = *this;
  c.width = static_cast<int>(std::lround(width * s));
  c.height = static_cast<int>(std::lround(height * s));
  c.fx *= s;
  c.fy *= s;
  // Pixel centres at integers: the image edge -0.5 maps to -0.5.
  c.cx = (cx + 0.5) * s - 0.5;
  c.cy = (cy + 0.5) * s - 0.5;
  return c;
}

void CameraModel::undistort(double xd, double yd, double& x, double& y, int iterations) const {
  x = xd;
  y = yd;
  if (!has_distortion()) return;
  // Newton's method on distort(x, y) = (xd, yd), with a numerical 2x2 Jacobian.
  constexpr double h = 1e-7;
  for (int i = 0; i < iterations; ++i) {
    double ex, ey, ax, ay, bx, by;
    distort(x, y, ex, ey);
    const double rx = ex - xd, ry = ey - yd;
    if (std::abs(rx) + std::abs(ry) < 1e-14) break;
    distort(x + h, y, ax, ay);
    distort(x, y + h, bx, by);
    const double j00 = (ax - ex) / h, j10 = (ay - ey) / h, j01 = (bx - ex) / h, j11 = (by - ey) / h;
    const double det = j00 * j11 - j01 * j10;
    if (std::abs(det) < 1e-12) break;
    x -= (j11 * rx - j01 * ry) / det;
    y -= (-j10 * rx + j00 * ry) / det;
  }
}

Eigen::Vector3d CameraModel::ray_direction(double u, double v) const {
  double x, y;
  undistort((u - cx) / fx, (v - cy) / fy, x, y);
  return Eigen::Vector3d(x, y, 1.0).normalized();
}

CameraModel camera_preset(const std::string& name) {
  Eigen::Matrix<double, 3, 4> P;
  if (name == "kitti-p2") {
    // KITTI 2011_09_26 P_rect_02 (1242x375).
    P << 721.5377, 0.0, 609.5593, 44.85728, 0.0, 721.5377, 172.854, 0.2163791, 0.0, 0.0, 1.0,
        0.002745884;
    return CameraModel::from_P(P, 1242, 375);
  }
  if (name == "kitti-p0") {
    P << 721.5377, 0.0, 609.5593, 0.0, 0.0, 721.5377, 172.854, 0.0, 0.0, 0.0, 1.0, 0.0;
    return CameraModel::from_P(P, 1242, 375);
  }
  if (name == "fixture") {
    // A quarter-size KITTI-like camera: small files for committed test fixtures.
    return camera_preset("kitti-p0").scaled(0.25);
  }
  if (name == "half") return camera_preset("kitti-p2").scaled(0.5);
  throw ConfigError(fmt::format(
      "unknown camera preset '{}': expected kitti-p2, kitti-p0, half or fixture", name));
}

}  // namespace calibench
