#pragma once
// A small analytic scene for learning tests: a ground plane, a wall and boxes, seen by a
// 32-beam LiDAR and a KITTI-sized camera with a known T_cam_lidar. Image and scan come from
// the same geometry, so the decalibration is observable (horizon, wall and box edges).
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <opencv2/core.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/core/frame.hpp"
#include "calibench/core/random.hpp"
#include "calibench/core/transform.hpp"

namespace calibench::synthetic {

struct Box {
  Eigen::Vector3d lo, hi;
  cv::Vec3b colour;
};

struct Scene {
  double ground_z = -1.73;
  double wall_x = 18.0;
  std::vector<Box> boxes;
};

/// Ray (origin o, direction d) against the scene: distance and BGR colour, or +inf.
inline double intersect(const Scene& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                        cv::Vec3b* colour) {
  double best = std::numeric_limits<double>::infinity();
  if (d.z() < -1e-9) {
    const double t = (s.ground_z - o.z()) / d.z();
    if (t > 0 && t < best) {
      best = t;
      if (colour) {
        const Eigen::Vector3d p = o + t * d;
        const bool check =
            (static_cast<int>(std::floor(p.x())) + static_cast<int>(std::floor(p.y()))) % 2 == 0;
        *colour = check ? cv::Vec3b(90, 90, 90) : cv::Vec3b(140, 140, 140);
      }
    }
  }
  if (d.x() > 1e-9) {
    const double t = (s.wall_x - o.x()) / d.x();
    if (t > 0 && t < best) {
      best = t;
      if (colour) {
        const Eigen::Vector3d p = o + t * d;
        const bool stripe = static_cast<int>(std::floor(p.y() * 0.5 + 100)) % 2 == 0;
        *colour = stripe ? cv::Vec3b(200, 120, 40) : cv::Vec3b(60, 160, 220);
      }
    }
  }
  for (const auto& b : s.boxes) {
    double t0 = 0.0, t1 = best;
    bool hit = true;
    for (int a = 0; a < 3 && hit; ++a) {
      if (std::abs(d[a]) < 1e-12) {
        if (o[a] < b.lo[a] || o[a] > b.hi[a]) hit = false;
        continue;
      }
      double ta = (b.lo[a] - o[a]) / d[a], tb = (b.hi[a] - o[a]) / d[a];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
      if (t0 > t1) hit = false;
    }
    if (hit && t0 > 0 && t0 < best) {
      best = t0;
      if (colour) *colour = b.colour;
    }
  }
  return best;
}

/// KITTI-like T_cam_lidar: camera z = LiDAR x, camera x = -LiDAR y, camera y = -LiDAR z.
inline SE3 kitti_like_extrinsic() {
  Mat3 R;
  R << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  return make_transform(R, Vec3(0.0, -0.08, -0.27));
}

/// Frame `index` of a scene family drawn with `seed`, seen through `T_cam_lidar`.
inline Frame make_frame_with_extrinsic(std::uint64_t seed, std::size_t index,
                                       const SE3& T_cam_lidar, int image_scale_div = 1) {
  Rng rng(seed * 7919 + index);
  Scene scene;
  scene.wall_x = rng.uniform(14.0, 24.0);
  const int n_boxes = 3;
  for (int k = 0; k < n_boxes; ++k) {
    const double x = rng.uniform(5.0, 13.0), y = rng.uniform(-6.0, 6.0);
    const double w = rng.uniform(0.8, 2.5), h = rng.uniform(0.8, 2.5);
    Box b{
        {x, y - w / 2, scene.ground_z},
        {x + rng.uniform(1.0, 3.0), y + w / 2, scene.ground_z + h},
        cv::Vec3b(static_cast<uchar>(rng.below(200) + 30), static_cast<uchar>(rng.below(200) + 30),
                  static_cast<uchar>(rng.below(200) + 30))};
    scene.boxes.push_back(b);
  }
  Frame f;
  f.dataset = "synthetic-test";
  f.index = index;
  f.id = std::to_string(index);
  f.camera = camera_preset("kitti-p2");
  if (image_scale_div > 1) f.camera = f.camera.scaled(1.0 / image_scale_div);
  f.T_cam_lidar = T_cam_lidar;
  // LiDAR: 32 beams from -24 to +2 degrees, 0.4 degree azimuth steps over the front 110 degrees.
  const Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  for (int beam = 0; beam < 32; ++beam) {
    const double el = (-24.0 + 26.0 * beam / 31.0) * M_PI / 180.0;
    for (double az = -55.0; az <= 55.0; az += 0.4) {
      const double a = az * M_PI / 180.0;
      const Eigen::Vector3d d(std::cos(el) * std::cos(a), std::cos(el) * std::sin(a), std::sin(el));
      const double t = intersect(scene, origin, d, nullptr);
      if (!std::isfinite(t) || t > 80.0) continue;
      const Eigen::Vector3d p = origin + t * d;
      f.cloud.points.push_back(
          {static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()), 0.5f});
    }
  }
  // Camera image by ray casting each pixel (the camera centre in LiDAR coordinates).
  const SE3 T_lidar_cam = f.T_cam_lidar.inverse();
  f.image = cv::Mat(f.camera.height, f.camera.width, CV_8UC3, cv::Scalar(235, 206, 135));
  const Eigen::Vector3d cam_origin = T_lidar_cam * f.camera.center();
  for (int v = 0; v < f.camera.height; ++v) {
    auto* row = f.image.ptr<cv::Vec3b>(v);
    for (int u = 0; u < f.camera.width; ++u) {
      const Eigen::Vector3d d = T_lidar_cam.linear() * f.camera.ray_direction(u, v);
      cv::Vec3b c;
      if (std::isfinite(intersect(scene, cam_origin, d, &c))) row[u] = c;
    }
  }
  return f;
}

/// Frame `index` of a scene family drawn with `seed`, with the KITTI-like extrinsic.
inline Frame make_frame(std::uint64_t seed, std::size_t index, int image_scale_div = 1) {
  return make_frame_with_extrinsic(seed, index, kitti_like_extrinsic(), image_scale_div);
}

inline std::vector<Frame> make_frames(std::uint64_t seed, std::size_t n, int image_scale_div = 1) {
  std::vector<Frame> out;
  for (std::size_t i = 0; i < n; ++i) out.push_back(make_frame(seed, i, image_scale_div));
  return out;
}

}  // namespace calibench::synthetic
