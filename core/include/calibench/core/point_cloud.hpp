#pragma once
// A LiDAR scan: KITTI's (x, y, z, reflectance) records plus optional per-point ground truth.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace calibench {

/// One KITTI record: 16 bytes, float32, in the LiDAR frame (x forward, y left, z up).
struct LidarPoint {
  float x, y, z, intensity;
};
static_assert(sizeof(LidarPoint) == 16, "KITTI records are 16 bytes");

/// Structure of arrays for the optional channels; each is empty or has points.size() entries.
struct PointCloud {
  std::vector<LidarPoint> points;
  std::vector<float> time;              ///< seconds since the start of the sweep (optional)
  std::vector<std::uint16_t> label;     ///< semantic class (optional)
  std::vector<std::uint32_t> instance;  ///< instance id (optional)
  std::vector<float> range_true;        ///< noise-free range in metres (optional, synthetic data)

  std::size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
  bool has_time() const { return !time.empty(); }
  bool has_labels() const { return !label.empty(); }
  /// Throws Error when an optional channel's length disagrees with points.size().
  void check_consistent() const;
  /// Keep only the points whose index is listed (in order), across every channel.
  PointCloud select(const std::vector<std::size_t>& indices) const;
};

}  // namespace calibench
