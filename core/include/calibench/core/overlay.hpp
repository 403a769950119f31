#pragma once
// Projected LiDAR points drawn over the camera image, coloured by depth: the quickest way to
// see whether an extrinsic is right (poles and car edges line up) or how far off it is.
#include <cstddef>

#include <opencv2/core.hpp>

#include "calibench/core/frame.hpp"
#include "calibench/core/projection.hpp"

namespace calibench {

struct OverlaySettings {
  int point_radius_px = 2;  ///< radius of each drawn point (pixels); 0 draws single pixels
  double near_m = 2.0;      ///< depth drawn at the warm end of the colormap (metres)
  double far_m = 50.0;      ///< depth drawn at the cold end; farther points are clamped
  int colormap = 20;        ///< an OpenCV cv::ColormapTypes value; 20 = COLORMAP_TURBO
  ProjectionSettings projection;
};

struct OverlayResult {
  cv::Mat image;  ///< 8-bit BGR copy of the input with the points drawn
  Projection projection;
  std::size_t n_drawn = 0;  ///< points that landed in the image and were drawn
};

/// BGR colour of a depth, on a log scale: near_m gets the colormap's warm end (red for turbo),
/// far_m the cold end.
cv::Vec3b depth_color(double depth_m, const OverlaySettings& settings = {});

/// Draws an existing projection on a copy of `image` (8-bit, 1 or 3 channels), far points
/// first so that near ones stay on top.
cv::Mat draw_projection(const cv::Mat& image, const Projection& projection,
                        const OverlaySettings& settings = {});

/// Projects frame.cloud through frame.camera and `T_cam_lidar` and draws it on frame.image.
/// Throws Error when the frame has no image.
OverlayResult draw_overlay(const Frame& frame, const SE3& T_cam_lidar,
                           const OverlaySettings& settings = {});

}  // namespace calibench
