#pragma once
// Point-cloud preprocessing of Calib-Anything (PCL): crop to what the search range can bring
// into the image, normalise intensity, voxel-downsample, estimate normals, then segment with
// repeated RANSAC planes and Euclidean clustering of the rest.
#include <cstddef>
#include <string>
#include <vector>

#include "calibench/calib_anything/settings.hpp"
#include "calibench/core/camera.hpp"
#include "calibench/core/point_cloud.hpp"
#include "calibench/core/transform.hpp"

namespace calibench::calib_anything {

/// One point after preprocessing, in the LiDAR frame: (x, y, z, normal, intensity, segment).
struct LabelledPoint {
  float x = 0, y = 0, z = 0;
  float nx = 0, ny = 0, nz = 0;  ///< unit normal (its sign does not matter to the score)
  float intensity = 0;           ///< normalised to [0, 1] by the maximum
  int segment = -1;              ///< 3D segment id, -1 when in no plane and no cluster
};

struct PreparedCloud {
  std::vector<LabelledPoint> points;
  int n_planes = 0;
  int n_clusters = 0;
  std::size_t n_input = 0;    ///< points in the scan
  std::size_t n_cropped = 0;  ///< after the search-range crop
  std::size_t n_voxels = 0;   ///< after voxel downsampling
  std::string failure;        ///< empty when usable; otherwise why not
  int n_segments() const { return n_planes + n_clusters; }
  bool ok() const { return failure.empty(); }
};

/// Keeps the points that can project into the image for some pose within the search range
/// around T_init (rotation_range_rad, translation_range_m, applied in the camera frame), then
/// runs the PCL pipeline. Never throws on thin or degenerate input: it sets `failure`.
PreparedCloud preprocess_cloud(const PointCloud& cloud, const CameraModel& camera,
                               const SE3& T_init, double rotation_range_rad,
                               double translation_range_m, const PreprocessSettings& settings);

/// The crop alone: indices of the points that may project into the image.
std::vector<std::size_t> crop_to_search_range(const PointCloud& cloud, const CameraModel& camera,
                                              const SE3& T_init, double rotation_range_rad,
                                              double translation_range_m, double margin_px,
                                              double min_depth_m);

}  // namespace calibench::calib_anything
