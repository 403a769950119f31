#pragma once
// From linear radiance to an 8-bit camera image: exposure, vignetting, sensor noise, tone
// curve and gamma, in the order a camera applies them. Also the sky model that rays which
// miss every surface see.
#include <cmath>
#include <cstdint>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/render/settings.hpp"

namespace calibench::render {

/// The sky and the sun, in the world frame (z up).
struct Sky {
  Eigen::Vector3f sun_direction{0.45f, 0.25f, 0.86f};  ///< unit, toward the sun
  Eigen::Vector3f zenith{0.22f, 0.40f, 0.80f};         ///< linear RGB radiance at the zenith
  Eigen::Vector3f horizon{0.70f, 0.78f, 0.88f};        ///< linear RGB radiance at the horizon
  Eigen::Vector3f sun_colour{1.0f, 0.95f, 0.86f};
  /// Radiance seen along a world direction (unit). Includes the sun disc and its glow. Inline,
  /// so that the renderer's lighting loop makes no call per sky pixel (a call spills every
  /// vector register); its callers compile without FMA contraction (render/CMakeLists.txt), so
  /// every build gives the same bits.
  Eigen::Vector3f radiance(const Eigen::Vector3f& direction) const;
  /// Average sky colour seen by an up-facing surface (used for sky light).
  Eigen::Vector3f ambient() const { return 0.6f * zenith + 0.4f * horizon; }
};

inline Eigen::Vector3f Sky::radiance(const Eigen::Vector3f& d) const {
  const float up = d.z();
  Eigen::Vector3f c;
  if (up >= 0.f) {
    // Zenith-to-horizon blend by sqrt(elevation sine): most of the sky is near zenith colour,
    // with a bright band at the horizon.
    c = horizon + (zenith - horizon) * std::sqrt(up);
  } else {
    // Below the horizon: a hazy ground-coloured fade (only seen past the scene's edge).
    c = horizon * (0.55f + 0.45f * std::exp(8.f * up));
  }
  const float cs = d.dot(sun_direction);
  if (cs > 0.99996f) return c + sun_colour * 60.f;  // disc of ~0.5 degrees
  if (cs > 0.f) {
    // Glow around the sun: cs^64 and cs^6 by repeated squaring (pow is slow per pixel).
    const float c2 = cs * cs, c4 = c2 * c2, c6 = c4 * c2, c8 = c4 * c4, c16 = c8 * c8;
    const float c64 = (c16 * c16) * (c16 * c16);
    c += sun_colour * (0.35f * c64 + 0.08f * c6);
  }
  return c;
}

/// Filmic tone curve (Narkowicz's fit of ACES), maps [0, inf) to [0, 1).
inline float filmic_curve(float x) {
  return (x * (2.51f * x + 0.03f)) / (x * (2.43f * x + 0.59f) + 0.14f);
}

/// The exposure (stops) that RenderSettings::auto_exposure meters for this radiance image:
/// within exposure_ev +- auto_exposure_range_ev, the one whose noise-free 8-bit image has the
/// mean grey level auto_exposure_target (the range's end when the target lies outside it).
double metered_exposure_ev(const cv::Mat& radiance_rgb, const CameraModel& camera,
                           const RenderSettings& settings);

/// Develops a CV_32FC3 linear-RGB radiance image into an 8-bit BGR image (CV_8UC3).
/// Noise is a pure function of (noise_seed, pixel), so results do not depend on threads.
cv::Mat develop(const cv::Mat& radiance_rgb, const CameraModel& camera,
                const RenderSettings& settings, std::uint64_t noise_seed, int threads = 1);
/// The same into `out`, reallocated only when its size or type differs (a renderer reuses it
/// frame after frame).
void develop(const cv::Mat& radiance_rgb, const CameraModel& camera, const RenderSettings& settings,
             std::uint64_t noise_seed, cv::Mat& out, int threads = 1);

}  // namespace calibench::render
