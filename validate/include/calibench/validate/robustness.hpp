#pragma once
// Robustness axes: one sensor or generator parameter varied over a list of values.
//
// Load-time parameters are applied to each loaded Frame, deterministically from a seed, so
// they need no regeneration and work on real KITTI frames too:
//   intrinsics_error   the method sees fx, fy scaled by (1 + value); image and scan unchanged,
//                      T_gt unchanged (a wrong camera model, not a different camera)
//   image_noise_sigma  additive Gaussian noise on every 8-bit channel, grey levels
//   image_blur_sigma   Gaussian blur, pixels (kernel 2 * ceil(3 sigma) + 1)
//   range_noise_sigma  Gaussian noise along each LiDAR ray, metres (a point at p moves to
//                      p * (r + n) / r, r = |p|)
//   ray_drop_rate      each return is dropped independently with this probability
// Generator parameters need the synthetic sequence regenerated through the render module's
// generate_sequence (generation.hpp). time_offset_s and scene_density exist only there;
// range_noise_sigma, ray_drop_rate, image_noise_sigma and image_blur_sigma can be applied
// either way (`mode: load` or `mode: regenerate`), the generator's version being the physical
// one (noise inside the simulator, blur before sensor noise):
//   time_offset_s      the camera fires this long after the LiDAR faces forward; with ego
//                      motion the scan and the image disagree by speed * offset, and no
//                      extrinsic can explain it (KITTI's own sync error is a few ms)
//   scene_density      props of the procedural street (cars, poles, trees, signs), 0..3
#include <cstdint>

#include "calibench/core/frame.hpp"
#include "calibench/validate/spec.hpp"

namespace calibench::validate {

/// A copy of `frame` with the load-time parameter applied. value 0 returns the frame as is.
/// Throws ConfigError for a generator parameter.
Frame apply_load_time_param(const Frame& frame, RobustnessParam param, double value,
                            std::uint64_t seed);

}  // namespace calibench::validate
