#pragma once
// From linear radiance to an 8-bit camera image: exposure, vignetting, sensor noise, tone
// curve and gamma, in the order a camera applies them. Also the sky model that rays which
// miss every surface see.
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
  /// Radiance seen along a world direction (unit). Includes the sun disc and its glow.
  Eigen::Vector3f radiance(const Eigen::Vector3f& direction) const;
  /// Average sky colour seen by an up-facing surface (used for sky light).
  Eigen::Vector3f ambient() const { return 0.6f * zenith + 0.4f * horizon; }
};

/// Filmic tone curve (Narkowicz's fit of ACES), maps [0, inf) to [0, 1).
inline float filmic_curve(float x) {
  return (x * (2.51f * x + 0.03f)) / (x * (2.43f * x + 0.59f) + 0.14f);
}

/// Develops a CV_32FC3 linear-RGB radiance image into an 8-bit BGR image (CV_8UC3).
/// Noise is a pure function of (noise_seed, pixel), so results do not depend on threads.
cv::Mat develop(const cv::Mat& radiance_rgb, const CameraModel& camera,
                const RenderSettings& settings, std::uint64_t noise_seed, int threads = 1);
/// The same into `out`, reallocated only when its size or type differs (a renderer reuses it
/// frame after frame).
void develop(const cv::Mat& radiance_rgb, const CameraModel& camera, const RenderSettings& settings,
             std::uint64_t noise_seed, cv::Mat& out, int threads = 1);

}  // namespace calibench::render
