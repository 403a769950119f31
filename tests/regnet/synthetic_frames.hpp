#pragma once
// In-memory synthetic frames for the RegNet and CalibNet tests: a street-like scene of planes
// and boxes, a LiDAR scan of it (a 32-beam fan over the camera's view) and a matching image
// rendered by ray casting the same geometry, with known T_cam_lidar. Cheap enough to make
// dozens of frames in a test. (Shared by tests/regnet and tests/calibnet.)
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/core/frame.hpp"
#include "calibench/core/random.hpp"
#include "calibench/core/transform.hpp"

namespace calibench::synthetic {

struct Box {
  Eigen::Vector3d lo, hi;  ///< LiDAR frame, metres
  Eigen::Vector3d colour;  ///< BGR in [0, 1]
};

struct Scene {
  double ground_z = -1.73;  ///< LiDAR frame ground height
  double wall_x = 30.0;     ///< back wall
  double left_y = 7.0, right_y = -7.0;
  std::vector<Box> boxes;
};

struct Hit {
  double distance;
  Eigen::Vector3d point;
  Eigen::Vector3d colour;
};

inline std::optional<Hit> cast(const Scene& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  std::optional<Hit> best;
  auto consider = [&](double t, const Eigen::Vector3d& colour) {
    if (t > 1e-6 && (!best || t < best->distance)) best = Hit{t, o + t * d, colour};
  };
  if (d.z() < 0) consider((s.ground_z - o.z()) / d.z(), {0.35, 0.35, 0.4});
  if (d.x() > 0) consider((s.wall_x - o.x()) / d.x(), {0.8, 0.6, 0.4});
  if (d.y() > 0) consider((s.left_y - o.y()) / d.y(), {0.3, 0.7, 0.3});
  if (d.y() < 0) consider((s.right_y - o.y()) / d.y(), {0.7, 0.3, 0.6});
  for (const auto& b : s.boxes) {  // slab test
    double t0 = 0, t1 = std::numeric_limits<double>::infinity();
    bool miss = false;
    for (int k = 0; k < 3 && !miss; ++k) {
      if (std::abs(d[k]) < 1e-12) {
        miss = o[k] < b.lo[k] || o[k] > b.hi[k];
        continue;
      }
      double a = (b.lo[k] - o[k]) / d[k], c = (b.hi[k] - o[k]) / d[k];
      if (a > c) std::swap(a, c);
      t0 = std::max(t0, a);
      t1 = std::min(t1, c);
      miss = t0 > t1;
    }
    if (!miss) consider(t0, b.colour);
  }
  return best;
}

/// A 1 m checker modulates the colour, so the image has texture tied to the geometry.
inline Eigen::Vector3d shade(const Hit& h) {
  const auto cell = [](double v) { return static_cast<long>(std::floor(v)); };
  const bool odd = ((cell(h.point.x()) + cell(h.point.y()) + cell(h.point.z())) & 1) != 0;
  return h.colour * (odd ? 1.0 : 0.55);
}

/// KITTI-like extrinsic: camera looks along LiDAR +x, 27 cm forward, 8 cm down, small tilt.
inline SE3 kitti_like_T_cam_lidar() {
  Mat3 axes;
  axes << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  return make_transform(Mat3(so3_exp(Vec3(0.01, -0.005, 0.004)) * axes), Vec3(0.02, -0.08, -0.27));
}

inline Scene random_scene(Rng& rng) {
  Scene s;
  s.wall_x = rng.uniform(18, 40);
  s.left_y = rng.uniform(4, 9);
  s.right_y = -rng.uniform(4, 9);
  s.ground_z = -1.73 + rng.uniform(-0.1, 0.1);
  const int n_boxes = 3 + static_cast<int>(rng.below(3));
  for (int i = 0; i < n_boxes; ++i) {
    const Eigen::Vector3d c(rng.uniform(6, 16), rng.uniform(-5, 5), 0);
    const Eigen::Vector3d half(rng.uniform(0.5, 1.5), rng.uniform(0.5, 1.5), 0);
    Box b;
    b.lo = Eigen::Vector3d(c.x() - half.x(), c.y() - half.y(), s.ground_z);
    b.hi = Eigen::Vector3d(c.x() + half.x(), c.y() + half.y(), s.ground_z + rng.uniform(1, 3));
    b.colour = Eigen::Vector3d(rng.uniform(0.2, 1), rng.uniform(0.2, 1), rng.uniform(0.2, 1));
    s.boxes.push_back(b);
  }
  return s;
}

/// One frame of a random scene. The camera is kitti-p2 scaled by `scale` (keeps P's offset).
inline Frame make_frame(std::uint64_t seed, double scale = 0.25, int beams = 32,
                        double azimuth_step_deg = 0.4) {
  Rng rng(seed);
  const Scene scene = random_scene(rng);
  Frame f;
  f.dataset = "synthetic-planes";
  f.index = static_cast<std::size_t>(seed);
  f.id = std::to_string(seed);
  f.camera = camera_preset("kitti-p2").scaled(scale);
  f.T_cam_lidar = kitti_like_T_cam_lidar();
  // LiDAR: beams from -20 to +3 degrees elevation, azimuth over +-55 degrees.
  for (int b = 0; b < beams; ++b) {
    const double el = (-20.0 + 23.0 * b / (beams - 1)) * M_PI / 180.0;
    for (double az = -55.0; az <= 55.0; az += azimuth_step_deg) {
      const double a = az * M_PI / 180.0;
      const Eigen::Vector3d d(std::cos(el) * std::cos(a), std::cos(el) * std::sin(a), std::sin(el));
      const auto hit = cast(scene, Eigen::Vector3d::Zero(), d);
      if (!hit || hit->distance > 80.0) continue;
      f.cloud.points.push_back({static_cast<float>(hit->point.x()),
                                static_cast<float>(hit->point.y()),
                                static_cast<float>(hit->point.z()), 0.5f});
    }
  }
  // Image: one ray per pixel from the camera centre, cast in the LiDAR frame.
  const SE3 T_lidar_cam = f.T_cam_lidar.inverse();
  const Eigen::Vector3d origin = T_lidar_cam * f.camera.center();
  f.image = cv::Mat(f.camera.height, f.camera.width, CV_8UC3);
  f.depth = cv::Mat(f.camera.height, f.camera.width, CV_32F, cv::Scalar(0));
  for (int v = 0; v < f.camera.height; ++v) {
    for (int u = 0; u < f.camera.width; ++u) {
      const Eigen::Vector3d dir = T_lidar_cam.linear() * f.camera.ray_direction(u, v);
      const auto hit = cast(scene, origin, dir);
      const Eigen::Vector3d c = hit ? shade(*hit) : Eigen::Vector3d(0.9, 0.8, 0.6);  // sky
      f.image.at<cv::Vec3b>(v, u) =
          cv::Vec3b(static_cast<unsigned char>(255 * c[0]), static_cast<unsigned char>(255 * c[1]),
                    static_cast<unsigned char>(255 * c[2]));
      if (hit) {
        const Eigen::Vector3d p_cam = f.T_cam_lidar * hit->point + f.camera.offset;
        f.depth.at<float>(v, u) = static_cast<float>(p_cam.z());
      }
    }
  }
  return f;
}

inline std::vector<Frame> make_frames(std::uint64_t first_seed, int n, double scale = 0.25) {
  std::vector<Frame> frames;
  for (int i = 0; i < n; ++i)
    frames.push_back(make_frame(first_seed + static_cast<std::uint64_t>(i), scale));
  return frames;
}

}  // namespace calibench::synthetic
