#pragma once
// Rings and depth edges of a spinning LiDAR's scan, for scans that carry no ring field (KITTI's
// .bin has none). Used by the domain statistics (validate) and by Calib-Anything's edge
// refinement (methods), which must agree on what a depth edge is.
#include <cstddef>
#include <vector>

#include "calibench/core/point_cloud.hpp"

namespace calibench {

/// The HDL-64E's nominal beam elevations in degrees, by laser id (SENSORS.md: 64e_utexas.yaml
/// vert_correction, ids 0-31 upper block, 32-63 lower block).
std::vector<double> hdl64e_elevations_deg();

/// Ring of each point: its elevation atan2(z, hypot(x, y)), seen from the sensor origin, goes to
/// the beam whose nominal elevation is nearest. Rings are numbered from the top beam (0) down,
/// by elevation, not by laser id. Throws Error when `elevations_deg` is empty.
std::vector<int> assign_rings(const PointCloud& cloud, const std::vector<double>& elevations_deg);

struct DepthEdgeSettings {
  double jump_m = 0.5;    ///< a neighbour on the ring this much farther ...
  double jump_rel = 0.1;  ///< ... and this share of the near range farther
  /// Neighbours on a ring farther apart in azimuth than this (radians) had dropped rays between
  /// them, which say nothing about depth. 3 firings of an HDL-64E by default.
  double max_azimuth_gap_rad = 3.0 * 2.0 * 3.14159265358979323846 / 2083.0;
  /// An edge point must continue on its near side for this many ring neighbours without another
  /// jump (0: any jump is an edge). Solid outlines (poles, cars, corners) pass; foliage, where
  /// the range jumps between leaves at almost every step, does not.
  int min_smooth_run = 0;
};

/// Depth-edge points of a scan, ascending: along each ring (sorted by azimuth), a point whose
/// neighbour is farther by more than both thresholds is the near side of a depth
/// discontinuity. Throws Error unless `ring` has one non-negative entry per point.
std::vector<std::size_t> depth_edge_points(const PointCloud& cloud, const std::vector<int>& ring,
                                           const DepthEdgeSettings& settings = {});

}  // namespace calibench
