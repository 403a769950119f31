#pragma once
// KITTI file formats: velodyne .bin scans and the calibration files of the three layouts.
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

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
    std::string text;     ///< the value text as written (after the colon, trimmed)
    bool numeric = true;  ///< false when some value is not a number (e.g. raw `calib_time`)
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
  /// image_2 size stated by the calibration (raw: S_rect_02), 0 when the file does not say.
  int width = 0, height = 0;
  /// Camera model for image_2 at the given size.
  CameraModel camera2(int width, int height) const {
    return CameraModel::from_P(P[2], width, height);
  }
};

/// Odometry calib.txt: P0..P3 and Tr (LiDAR -> rectified camera 0), and the image_2 size from
/// an optional `S_rect_02: W H` line (not in KITTI's files; LiDAR-only sequences carry it).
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

/// KITTI's number format for calib.txt, poses and times ("%.12e", e.g. 7.215377000000e+02).
std::string format_number(double value);

// Synthetic ground truth side files (see the dataset contract in README.md).

/// velodyne_labels/NNNNNN.bin: per point uint16 semantic, uint16 pad, uint32 instance,
/// float32 noise-free range (m), float32 time since sweep start (s); 16 bytes little-endian.
/// Fills cloud.label, instance, range_true and time. Throws DataError when the record count
/// differs from cloud.size().
void read_velodyne_labels(const fs::path& path, PointCloud& cloud);
/// Writes the records above; channels the cloud lacks are written as zeros.
void write_velodyne_labels(const fs::path& path, const PointCloud& cloud);

/// Float OpenEXR image: one channel -> CV_32F, three channels -> CV_32FC3. Channel order is
/// OpenCV's (Mat channel 0, 1, 2 = EXR "B", "G", "R"; or "X", "Y", "Z"), so files written
/// by cv::imwrite and by write_exr read back the same. Throws DataError naming the file.
cv::Mat read_exr(const fs::path& path);
/// The same, for a file that must be `expected` in size (a side file of a frame): another
/// size is refused from the header, before any pixel memory is allocated.
cv::Mat read_exr(const fs::path& path, const cv::Size& expected);
/// Writes a CV_32F or CV_32FC3 image as a float OpenEXR (ZIP compression), atomically.
void write_exr(const fs::path& path, const cv::Mat& image);

/// Width and height of an image file; PNG headers are read without decoding the pixels.
/// Throws DataError when the file is missing or not an image.
cv::Size image_size(const fs::path& path);

}  // namespace calibench::kitti
