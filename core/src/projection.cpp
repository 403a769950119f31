#include "calibench/core/projection.hpp"

#include <cmath>
#include <limits>

namespace calibench {

Projection project_points(const PointCloud& cloud, const CameraModel& camera,
                          const SE3& T_cam_lidar, const ProjectionSettings& settings) {
  Projection out;
  out.n_total = cloud.size();
  out.uv.reserve(cloud.size() / 4);
  out.depth.reserve(cloud.size() / 4);
  out.index.reserve(cloud.size() / 4);
  const Eigen::Matrix3d R = T_cam_lidar.linear();
  const Eigen::Vector3d t = T_cam_lidar.translation() + camera.offset;
  CameraModel no_offset = camera;
  no_offset.offset.setZero();
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const LidarPoint& p = cloud.points[i];
    const Eigen::Vector3d pc = R * Eigen::Vector3d(p.x, p.y, p.z) + t;
    if (!(pc.z() > settings.min_depth_m) || pc.z() > settings.max_depth_m) {
      ++out.n_behind;
      continue;
    }
    Eigen::Vector2d uv = Eigen::Vector2d::Zero();
    if (!no_offset.project(pc, uv, settings.min_depth_m)) {
      ++out.n_behind;
      continue;
    }
    if (!camera.in_image(uv.x(), uv.y())) {
      ++out.n_outside;
      continue;
    }
    out.uv.emplace_back(static_cast<float>(uv.x()), static_cast<float>(uv.y()));
    out.depth.push_back(static_cast<float>(pc.z()));
    out.index.push_back(i);
  }
  return out;
}

SparseImages rasterize(const Projection& projection, const PointCloud& cloud, int width,
                       int height) {
  SparseImages img;
  // Constructed, not assigned from cv::Mat::zeros: a MatExpr goes through an OpenCV singleton
  // that OpenCV creates lazily without synchronisation, and the trainer's loader threads
  // rasterize at the same time (ThreadSanitizer reported it, tests/fuzz/README.md).
  img.depth = cv::Mat(height, width, CV_32F, cv::Scalar(0));
  img.inverse_depth = cv::Mat(height, width, CV_32F, cv::Scalar(0));
  img.intensity = cv::Mat(height, width, CV_32F, cv::Scalar(0));
  for (std::size_t k = 0; k < projection.uv.size(); ++k) {
    const int u = static_cast<int>(std::lround(projection.uv[k].x()));
    const int v = static_cast<int>(std::lround(projection.uv[k].y()));
    if (u < 0 || v < 0 || u >= width || v >= height) continue;
    float& d = img.depth.at<float>(v, u);
    const float z = projection.depth[k];
    if (d == 0.0f) ++img.n_pixels;
    if (d == 0.0f || z < d) {
      d = z;
      img.inverse_depth.at<float>(v, u) = 1.0f / z;
      img.intensity.at<float>(v, u) = cloud.points[projection.index[k]].intensity;
    }
  }
  return img;
}

SparseImages project_to_images(const PointCloud& cloud, const CameraModel& camera,
                               const SE3& T_cam_lidar, const ProjectionSettings& settings) {
  return rasterize(project_points(cloud, camera, T_cam_lidar, settings), cloud, camera.width,
                   camera.height);
}

}  // namespace calibench
