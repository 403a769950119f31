// Depth-coloured point overlays.
#include "calibench/core/overlay.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"

namespace calibench {

namespace {

/// The 256 colours of an OpenCV colormap, as a 256x1 BGR table.
cv::Mat colormap_table(int colormap) {
  cv::Mat ramp(256, 1, CV_8U);
  for (int i = 0; i < 256; ++i) ramp.at<unsigned char>(i) = static_cast<unsigned char>(i);
  cv::Mat table;
  cv::applyColorMap(ramp, table, colormap);
  return table;
}

int colormap_index(double depth_m, const OverlaySettings& s) {
  // Logarithmic in depth: a car at 5 m and one at 10 m get clearly different colours, and
  // the far field does not use up the colormap.
  const double near = std::max(s.near_m, 1e-3);
  const double span = std::log(std::max(s.far_m, near * 1.001) / near);
  const double t = std::clamp(std::log(std::max(depth_m, 1e-6) / near) / span, 0.0, 1.0);
  return static_cast<int>(std::lround((1.0 - t) * 255.0));
}

}  // namespace

cv::Vec3b depth_color(double depth_m, const OverlaySettings& settings) {
  return colormap_table(settings.colormap).at<cv::Vec3b>(colormap_index(depth_m, settings));
}

cv::Mat draw_projection(const cv::Mat& image, const Projection& projection,
                        const OverlaySettings& settings) {
  if (image.empty()) throw Error("overlay: the image is empty");
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
    throw Error("overlay: expected an 8-bit grey or BGR image");
  cv::Mat out;
  if (image.channels() == 1)
    cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
  else
    out = image.clone();
  const cv::Mat table = colormap_table(settings.colormap);
  std::vector<std::size_t> order(projection.uv.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return projection.depth[a] > projection.depth[b];
  });
  for (std::size_t i : order) {
    const cv::Vec3b c = table.at<cv::Vec3b>(colormap_index(projection.depth[i], settings));
    const cv::Point p(static_cast<int>(std::lround(projection.uv[i].x())),
                      static_cast<int>(std::lround(projection.uv[i].y())));
    if (settings.point_radius_px <= 0) {
      if (p.x >= 0 && p.y >= 0 && p.x < out.cols && p.y < out.rows) out.at<cv::Vec3b>(p) = c;
    } else {
      cv::circle(out, p, settings.point_radius_px, cv::Scalar(c[0], c[1], c[2]), cv::FILLED,
                 cv::LINE_8);
    }
  }
  return out;
}

OverlayResult draw_overlay(const Frame& frame, const SE3& T_cam_lidar,
                           const OverlaySettings& settings) {
  if (frame.image.empty())
    throw Error(fmt::format("overlay: frame {} has no image (load it with the image)", frame.id));
  OverlayResult result;
  result.projection = project_points(frame.cloud, frame.camera, T_cam_lidar, settings.projection);
  result.image = draw_projection(frame.image, result.projection, settings);
  result.n_drawn = result.projection.uv.size();
  return result;
}

}  // namespace calibench
