#pragma once
// One calibration sample: camera image, LiDAR scan, camera model and the ground truth.
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/core/point_cloud.hpp"
#include "calibench/core/transform.hpp"

namespace calibench {

struct Frame {
  std::string dataset;  ///< label of the dataset it came from
  std::string id;       ///< frame id as on disk, e.g. "000001"
  std::size_t index = 0;
  cv::Mat image;  ///< 8-bit BGR (CV_8UC3)
  PointCloud cloud;
  CameraModel camera;
  SE3 T_cam_lidar = SE3::Identity();  ///< ground truth (rectified camera-0 frame, KITTI's Tr)
  double timestamp = 0.0;             ///< seconds
  /// The rig's linear velocity at the image time in the camera frame (m/s), where the dataset
  /// knows its ego-motion: an odometry sequence with poses.txt and times.txt (central
  /// differences of the camera positions). Empty where it does not. It needs no extrinsic,
  /// so methods may use it (the rolling sweep: methods/edges/README.md).
  std::optional<Vec3> velocity_cam;
  // Optional ground truth from the simulator.
  cv::Mat depth;          ///< CV_32F metres along the optical axis, 0 where none
  cv::Mat normals;        ///< CV_32FC3 camera-frame unit normals
  cv::Mat instance_mask;  ///< CV_16U instance ids, 0 = background
  cv::Mat semantic_mask;  ///< CV_16U semantic classes
};

}  // namespace calibench
