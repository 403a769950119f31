#pragma once
// The rolling sweep of a spinning LiDAR. Each azimuth is fired at its own time while the
// vehicle moves, and a raw scan (KITTI's, the simulator's default) is not motion-compensated;
// the camera fires when the head faces forward (../shared/docs/SENSORS.md). Seen from the
// image, a point fired dt after it was measured from a sensor v dt further along, so moving it
// by v dt puts it where a scan taken at the image time would have it.
#include <cmath>

#include "calibench/core/transform.hpp"

namespace calibench::methods {

/// Firing time minus the image time (s) of a point at `p_lidar` (LiDAR frame: x ahead, y
/// left), for a head that spins clockwise seen from above (as Velodyne's do) once per
/// `sweep_period_s` and faces forward (azimuth 0) at the image time: points to the left were
/// fired before the image, points to the right after, a quarter turn a quarter period.
inline double sweep_time_offset(const Vec3& p_lidar, double sweep_period_s) {
  return -std::atan2(p_lidar.y(), p_lidar.x()) / (2 * M_PI) * sweep_period_s;
}

/// What to add to the point in the camera frame (any frame with `velocity`'s axes) to undo
/// the sweep under a constant linear velocity (rotation during the sweep is not modelled).
inline Vec3 sweep_correction(const Vec3& p_lidar, const Vec3& velocity, double sweep_period_s) {
  return sweep_time_offset(p_lidar, sweep_period_s) * velocity;
}

}  // namespace calibench::methods
