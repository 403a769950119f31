#pragma once
// Projection of a point cloud through a camera model and T_cam_lidar.
#include <cstddef>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/core/point_cloud.hpp"
#include "calibench/core/transform.hpp"

namespace calibench {

struct ProjectionSettings {
  double min_depth_m = 0.1;  ///< points closer than this along z are "behind"
  double max_depth_m = 1e9;  ///< points farther are dropped (counted as behind)
};

/// Points that landed in the image, with their pixel, depth and source index.
struct Projection {
  std::vector<Eigen::Vector2f> uv;  ///< sub-pixel coordinates
  std::vector<float> depth;         ///< z in the (offset) camera frame, metres
  std::vector<std::size_t> index;   ///< index into the cloud
  std::size_t n_total = 0;
  std::size_t n_behind = 0;   ///< z <= min depth (or beyond max depth)
  std::size_t n_outside = 0;  ///< in front but outside the image
  double fraction_in_image() const {
    return n_total == 0 ? 0.0 : static_cast<double>(uv.size()) / static_cast<double>(n_total);
  }
};

Projection project_points(const PointCloud& cloud, const CameraModel& camera,
                          const SE3& T_cam_lidar, const ProjectionSettings& settings = {});

/// Images built from a projection; the nearest point wins each pixel (z-buffer).
/// depth: CV_32F metres, 0 where empty. inverse depth: 1/z, 0 where empty.
/// intensity: CV_32F reflectance of the winning point, 0 where empty.
struct SparseImages {
  cv::Mat depth, inverse_depth, intensity;
  std::size_t n_pixels = 0;  ///< pixels with a point
};
SparseImages rasterize(const Projection& projection, const PointCloud& cloud, int width,
                       int height);

/// Convenience: project and rasterize into the camera's own image size.
SparseImages project_to_images(const PointCloud& cloud, const CameraModel& camera,
                               const SE3& T_cam_lidar, const ProjectionSettings& settings = {});

}  // namespace calibench
