#pragma once
// KITTI file formats: velodyne .bin scans and the calibration files of the three layouts.
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calibench/core/camera.hpp"
#include "calibench/core/point_cloud.hpp"
#include "calibench/core/transform.hpp"

namespace calibench::kitti {

namespace fs = std::filesystem;

/// Read a velodyne scan. Throws DataError when the size is not a multiple of 16 bytes or a
/// point has NaN/Inf coordinates (naming the file and the first bad record).
PointCloud read_velodyne_bin(const fs::path& path);
/// Write float32 little-endian (x, y, z, reflectance) records atomically.
void write_velodyne_bin(const fs::path& path, const PointCloud& cloud);

/// Key-value calibration file ("KEY: v1 v2 ..."), with the line number of every key.
struct CalibFile {
  fs::path path;
  struct Entry {
    std::vector<double> values;
    int line = 0;
  };
  std::vector<std::pair<std::string, Entry>> entries;

  static CalibFile read(const fs::path& path);
  bool has(const std::string& key) const;
  /// Values of a key; throws DataError naming file, line and key when the key is missing or
  /// has a number of values other than `expected` (pass -1 to accept any).
  const std::vector<double>& get(const std::string& key, int expected) const;
  Eigen::Matrix<double, 3, 4> get_3x4(const std::string& key) const;
  Eigen::Matrix3d get_3x3(const std::string& key) const;
};

/// What a frame needs from a calibration: camera 2 and T_cam_lidar into rectified camera 0
/// (already multiplied by R_rect where the layout has one).
struct Calibration {
  Eigen::Matrix<double, 3, 4> P[4];
  SE3 T_cam_lidar = SE3::Identity();
  /// Camera model for image_2 at the given size.
  CameraModel camera2(int width, int height) const {
    return CameraModel::from_P(P[2], width, height);
  }
};

/// Odometry calib.txt: P0..P3 and Tr (LiDAR -> rectified camera 0).
Calibration read_odometry_calib(const fs::path& path);
/// Object calib/NNNNNN.txt: P0..P3, R0_rect, Tr_velo_to_cam; T_cam_lidar = R0_rect * Tr.
Calibration read_object_calib(const fs::path& path);
/// Raw day folder: calib_cam_to_cam.txt (P_rect_0i, R_rect_00) and calib_velo_to_cam.txt (R, T).
Calibration read_raw_calib(const fs::path& day_dir);
/// Write an odometry calib.txt (P0..P3, Tr) atomically, in KITTI's number format.
void write_odometry_calib(const fs::path& path, const Calibration& calib);

/// poses/NN.txt and times.txt.
std::vector<SE3> read_poses(const fs::path& path);
void write_poses(const fs::path& path, const std::vector<SE3>& poses);
std::vector<double> read_times(const fs::path& path);
void write_times(const fs::path& path, const std::vector<double>& times);

}  // namespace calibench::kitti
