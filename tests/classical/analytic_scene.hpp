#pragma once
// A scene with exact answers for the classical methods' tests: axis-aligned boards and posts
// of known albedo in front of a wall, over a striped ground, seen by an ideal 48-ring LiDAR
// (points ring by ring, reflectivity = albedo) and an ideal pinhole camera (grey = albedo).
// Both sensors trace the same analytic geometry, so the ground truth T_cam_lidar is exact.
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "calibench/core/frame.hpp"
#include "calibench/core/transform.hpp"

namespace calibench::testing {

struct Box {
  Vec3 lo, hi;
  double albedo;
  double roll_deg = 0;  // tilted about the x axis through the box's bottom centre
};

struct AnalyticScene {
  std::vector<Box> boxes;
  double ground_z = -1.7;  // LiDAR frame
  double wall_x = 28.0;

  static AnalyticScene street() {
    AnalyticScene s;
    s.boxes = {{{8, -4.0, -1.7}, {8.4, -2.5, 0.8}, 0.90},   // board, right
               {{11, 1.5, -1.7}, {11.3, 3.5, 1.2}, 0.15},   // board, left
               {{14, -0.4, -1.7}, {14.3, -0.1, 3.0}, 0.95}, // post
               {{6, 3.0, -1.7}, {6.3, 3.3, 2.0}, 0.10},     // post, near left
               {{18, -6.0, -1.7}, {19, -3.0, 0.0}, 0.20},   // low block
               {{20, 4.0, -1.7}, {20.5, 7.0, 2.5}, 0.90},
               // Leaning boards: silhouettes slanted in the image, so that the vertical
               // position is fixed by more than the ends of upright outlines.
               {{10, -2.0, -1.7}, {10.2, -1.2, 1.5}, 0.10, 30.0},
               {{16, 1.0, -1.7}, {16.2, 1.6, 2.0}, 0.95, -35.0},
               {{24, -9.0, -1.7}, {24.2, -7.0, 1.0}, 0.15, 20.0}};
    return s;
  }

  // Albedo of the ground and of the wall (uniform: every image edge is an outline).
  double ground_albedo(const Vec3&) const { return 0.45; }
  double wall_albedo(const Vec3&) const { return 0.65; }

  /// Nearest hit of the ray o + t d (t > 0): distance and albedo.
  std::optional<std::pair<double, double>> trace(const Vec3& o_world, const Vec3& d_world) const {
    double best = std::numeric_limits<double>::infinity(), albedo = 0;
    for (const Box& box : boxes) {
      // The ray in the box's own (upright) frame.
      const Vec3 pivot(0.5 * (box.lo.x() + box.hi.x()), 0.5 * (box.lo.y() + box.hi.y()), box.lo.z());
      const Mat3 R = so3_exp(Vec3(box.roll_deg * M_PI / 180.0, 0, 0));
      const Vec3 o = R.transpose() * (o_world - pivot) + pivot, d = R.transpose() * d_world;
      const Box& b = box;
      double t0 = 0, t1 = best;
      bool hit = true;
      for (int k = 0; k < 3 && hit; ++k) {
        if (std::abs(d[k]) < 1e-12) {
          hit = o[k] >= b.lo[k] && o[k] <= b.hi[k];
          continue;
        }
        double ta = (b.lo[k] - o[k]) / d[k], tb = (b.hi[k] - o[k]) / d[k];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
        hit = t0 <= t1;
      }
      if (hit && t0 > 1e-6 && t0 < best) {
        best = t0;
        albedo = b.albedo;
      }
    }
    const Vec3& o = o_world;
    const Vec3& d = d_world;
    if (d.z() < -1e-9) {
      const double t = (ground_z - o.z()) / d.z();
      if (t > 0 && t < best) {
        best = t;
        albedo = ground_albedo(o + t * d);
      }
    }
    if (d.x() > 1e-9) {
      const double t = (wall_x - o.x()) / d.x();
      if (t > 0 && t < best) {
        best = t;
        albedo = wall_albedo(o + t * d);
      }
    }
    if (!std::isfinite(best)) return std::nullopt;
    return std::make_pair(best, albedo);
  }

  /// One frame with the rig at `x_offset` metres along the street (the LiDAR frame moves; the
  /// scene stays). 48 rings from -15 to +15 degrees, 0.2 degree azimuth steps over +-70 deg.
  /// With a `speed_mps`, the rig drives along x during a clockwise sweep of `sweep_period_s`
  /// and the scan is raw: the ray at azimuth a leaves from where the LiDAR was when the head
  /// pointed there, -a / (2 pi) * sweep_period_s after the image (taken facing forward at
  /// x_offset), and its point is stored in the LiDAR frame of that moment.
  Frame frame(double x_offset, const SE3& T_cam_lidar, const CameraModel& camera,
              double speed_mps = 0.0, double sweep_period_s = 0.1) const {
    Frame f;
    f.camera = camera;
    f.T_cam_lidar = T_cam_lidar;
    f.id = std::to_string(static_cast<int>(x_offset * 10));
    const Vec3 origin(x_offset, 0, 0);
    constexpr double kDeg = M_PI / 180.0;
    for (int ring = 0; ring < 48; ++ring) {
      const double el = (-15.0 + 30.0 * ring / 47.0) * kDeg;
      for (int k = 0; k <= 700; ++k) {
        const double az = (-70.0 + 0.2 * k) * kDeg;
        const Vec3 d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
        const double dt = -az / (2 * M_PI) * sweep_period_s;
        const auto hit = trace(origin + Vec3(speed_mps * dt, 0, 0), d);
        if (!hit) continue;
        const Vec3 p = hit->first * d;  // LiDAR frame
        f.cloud.points.push_back({static_cast<float>(p.x()), static_cast<float>(p.y()),
                                  static_cast<float>(p.z()), static_cast<float>(hit->second)});
      }
    }
    const SE3 T_lidar_cam = T_cam_lidar.inverse();
    const Vec3 c = T_lidar_cam * Vec3::Zero() + origin;
    f.image = cv::Mat(camera.height, camera.width, CV_8UC3);
    for (int v = 0; v < camera.height; ++v)
      for (int u = 0; u < camera.width; ++u) {
        const Vec3 ray_cam((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0);
        const Vec3 d = (T_lidar_cam.linear() * ray_cam).normalized();
        const auto hit = trace(c, d);
        const double g = hit ? hit->second : 0.95;  // sky
        const auto b = static_cast<unsigned char>(std::lround(255 * g));
        f.image.at<cv::Vec3b>(v, u) = cv::Vec3b(b, b, b);
      }
    return f;
  }
};

/// KITTI's axes: camera x right, y down, z forward; LiDAR x forward, y left, z up.
inline SE3 kitti_like_extrinsic() {
  Mat3 R;
  R << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  return make_transform(R, Vec3(0.02, -0.08, -0.27));
}

inline CameraModel analytic_camera() {
  CameraModel c;
  c.width = 480;
  c.height = 160;
  c.fx = c.fy = 240;
  c.cx = 239.5;
  c.cy = 79.5;
  return c;
}

}  // namespace calibench::testing
