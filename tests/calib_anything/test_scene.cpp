#include "test_scene.hpp"

#include <cmath>
#include <limits>
#include <vector>

#include "calibench/core/random.hpp"

namespace calibench::calib_anything {
namespace {

struct Box {
  Vec3 lo, hi;
  int id;
  float intensity;
  cv::Vec3b color;  // BGR
};

std::vector<Box> scene_boxes(double forward) {
  const Vec3 f(forward, 0, 0);
  std::vector<Box> b{
      {{-10, -40, -1.83}, {90, 40, -1.73}, 1, 0.15f, {90, 90, 90}},        // road
      {{4, 8.5, -1.73}, {70, 12, 9}, 2, 0.45f, {60, 110, 170}},            // left building
      {{6, -14, -1.73}, {48, -10, 6.5}, 3, 0.60f, {170, 150, 120}},        // right building
      {{58, -10, -1.73}, {60, 8.5, 12}, 4, 0.35f, {120, 160, 110}},        // far wall
      {{11, 2.2, -1.73}, {15.2, 4.0, -0.3}, 5, 0.85f, {40, 40, 200}},      // car
      {{19, -5.0, -1.73}, {23.5, -3.2, -0.25}, 6, 0.30f, {200, 60, 40}},   // car
      {{29, 1.5, -1.73}, {33.5, 3.3, -0.2}, 7, 0.70f, {30, 200, 220}},     // car
      {{15, -8.8, -1.73}, {19.5, -7.0, -0.1}, 8, 0.55f, {180, 40, 180}},   // van
      {{9.5, 6.0, -1.73}, {9.8, 6.3, 3.5}, 9, 0.90f, {20, 20, 20}},        // pole
      {{24, -8.5, -1.73}, {24.3, -8.2, 3.5}, 10, 0.90f, {20, 20, 20}},     // pole
      {{16, 6.5, -1.73}, {17.2, 7.7, -0.6}, 11, 0.65f, {40, 140, 60}},     // bin
      {{38, -7.5, -1.73}, {40, -5.5, 0.3}, 12, 0.25f, {100, 60, 140}},     // kiosk
      {{6.5, -4.6, -1.73}, {10.5, -2.8, -0.3}, 13, 0.40f, {60, 200, 60}},  // near car
      {{5.5, 4.2, -1.73}, {5.8, 4.5, 3.0}, 14, 0.95f, {230, 230, 230}},    // near pole
      {{7.5, 5.0, -1.73}, {8.5, 6.0, -0.8}, 15, 0.20f, {30, 90, 200}},     // near bin
  };
  for (std::size_t k = 1; k < b.size(); ++k) {  // everything but the road comes closer
    b[k].lo -= f;
    b[k].hi -= f;
  }
  return b;
}

// Slab test: nearest positive hit of the ray o + s d with the box; `axis` is the face's axis.
bool hit_box(const Box& box, const Vec3& o, const Vec3& d, double& s_hit, int& axis) {
  double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
  int entry_axis = -1;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12) {
      if (o[a] < box.lo[a] || o[a] > box.hi[a]) return false;
      continue;
    }
    double ta = (box.lo[a] - o[a]) / d[a], tb = (box.hi[a] - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    if (ta > t0) {
      t0 = ta;
      entry_axis = a;
    }
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  if (entry_axis < 0) return false;  // origin inside the box
  s_hit = t0;
  axis = entry_axis;
  return true;
}

const Box* cast(const std::vector<Box>& boxes, const Vec3& o, const Vec3& d, double& s, int& axis) {
  const Box* best = nullptr;
  s = std::numeric_limits<double>::infinity();
  for (const Box& b : boxes) {
    double sb;
    int ab;
    if (hit_box(b, o, d, sb, ab) && sb < s) {
      s = sb;
      axis = ab;
      best = &b;
    }
  }
  return best;
}

}  // namespace

Frame make_test_frame(const TestSceneSettings& s) {
  Frame frame;
  frame.dataset = "calib-anything-test-scene";
  frame.id = "000000";
  frame.camera = s.camera;
  // KITTI 2011_09_26 velo_to_cam (R, T), i.e. a realistic LiDAR-to-camera rotation.
  Mat3 R;
  R << 7.533745e-03, -9.999714e-01, -6.166020e-04, 1.480249e-02, 7.280733e-04, -9.998902e-01,
      9.998621e-01, 7.523790e-03, 1.480755e-02;
  frame.T_cam_lidar =
      make_transform(nearest_rotation(R), Vec3(-4.069766e-03, -7.631618e-02, -2.717806e-01));
  const std::vector<Box> boxes = scene_boxes(s.forward_m);
  Rng rng(s.seed);

  // LiDAR sweep from the origin.
  const double deg = M_PI / 180.0;
  for (int b = 0; b < s.beams; ++b) {
    const double el = (2.0 - 26.8 * b / std::max(1, s.beams - 1)) * deg;
    for (double az = -70.0; az <= 70.0; az += s.azimuth_step_deg) {
      const Vec3 d(std::cos(el) * std::cos(az * deg), std::cos(el) * std::sin(az * deg),
                   std::sin(el));
      double range;
      int axis;
      const Box* box = cast(boxes, Vec3::Zero(), d, range, axis);
      if (box == nullptr || range > s.max_range_m) continue;
      range += rng.normal(0.0, s.range_noise_m);
      const Vec3 p = range * d;
      const float intensity =
          std::clamp(box->intensity + static_cast<float>(rng.normal(0.0, 0.03)), 0.0f, 1.0f);
      frame.cloud.points.push_back({static_cast<float>(p.x()), static_cast<float>(p.y()),
                                    static_cast<float>(p.z()), intensity});
    }
  }

  // Camera image and instance mask by casting one ray per pixel.
  const CameraModel& cam = s.camera;
  frame.image = cv::Mat(cam.height, cam.width, CV_8UC3);
  frame.instance_mask = cv::Mat::zeros(cam.height, cam.width, CV_16U);
  const SE3 T_lidar_cam = frame.T_cam_lidar.inverse();
  const Vec3 origin = T_lidar_cam * cam.center();
  const Vec3 sun = Vec3(0.3, 0.5, 0.8).normalized();
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Vec3 d = T_lidar_cam.linear() * cam.ray_direction(u, v);
      double range;
      int axis = 2;
      const Box* box = cast(boxes, origin, d, range, axis);
      cv::Vec3b color(235, 206, 135);  // sky
      if (box != nullptr && range < 200.0) {
        frame.instance_mask.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(box->id);
        Vec3 n = Vec3::Zero();
        n[axis] = d[axis] > 0 ? -1.0 : 1.0;
        const double shade = 0.6 + 0.4 * std::max(0.0, n.dot(sun));
        for (int c = 0; c < 3; ++c) {
          const double value = box->color[c] * shade + rng.normal(0.0, 3.0);
          color[c] = cv::saturate_cast<uchar>(value);
        }
      }
      frame.image.at<cv::Vec3b>(v, u) = color;
    }
  }
  return frame;
}

}  // namespace calibench::calib_anything
