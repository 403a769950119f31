#pragma once
// A small analytic street scene for tests and benchmarks of Calib-Anything: a ground slab,
// building fronts, cars, poles and a far wall as axis-aligned boxes in the LiDAR frame,
// ray-cast into a 64-beam scan and rendered into a BGR image and an instance mask with a
// KITTI-like extrinsic. It needs no data on disk and takes well under a second.
#include <cstdint>

#include "calibench/core/camera.hpp"
#include "calibench/core/frame.hpp"

namespace calibench::calib_anything {

struct TestSceneSettings {
  CameraModel camera = camera_preset("kitti-p2");
  int beams = 64;                 ///< elevations from +2 deg down to -24.8 deg (HDL-64E)
  double azimuth_step_deg = 0.2;  ///< horizontal resolution over the forward +-70 deg
  double max_range_m = 80.0;
  double range_noise_m = 0.01;  ///< Gaussian range noise
  double forward_m = 0.0;       ///< the vehicle drove this far: objects move towards it
  std::uint64_t seed = 1;
};

/// One frame with image, scan (with intensity), camera, T_cam_lidar (ground truth) and
/// instance_mask (CV_16U, 0 = sky).
Frame make_test_frame(const TestSceneSettings& settings = {});

}  // namespace calibench::calib_anything
