// Rings and depth edges of scans without a ring field (core/scan_rings.hpp), on scans built
// point by point where the answer is known.
#include <gtest/gtest.h>

#include <cmath>

#include "calibench/core/error.hpp"
#include "calibench/core/scan_rings.hpp"

using calibench::LidarPoint;
using calibench::PointCloud;

namespace {

LidarPoint at(double range, double azimuth_deg, double elevation_deg) {
  const double a = azimuth_deg * M_PI / 180.0, e = elevation_deg * M_PI / 180.0;
  return {static_cast<float>(range * std::cos(e) * std::cos(a)),
          static_cast<float>(range * std::cos(e) * std::sin(a)),
          static_cast<float>(range * std::sin(e)), 0.2f};
}

calibench::DepthEdgeSettings one_ring_settings() {
  calibench::DepthEdgeSettings s;
  s.max_azimuth_gap_rad = 3 * 0.5 * M_PI / 180.0;  // 0.5 deg firings
  return s;
}

}  // namespace

TEST(ScanRings, EachPointGoesToTheNearestBeamNumberedFromTheTop) {
  PointCloud cloud;
  for (double e : {2.0, 1.4, -0.02, -24.7, -8.6}) cloud.points.push_back(at(10, 0, e));
  const std::vector<int> ring = calibench::assign_rings(cloud, calibench::hdl64e_elevations_deg());
  EXPECT_EQ(ring[0], 0);   // 2.021, the top beam
  EXPECT_EQ(ring[1], 2);   // 1.339 (below 2.021 and 1.680)
  EXPECT_EQ(ring[4], 31);  // -8.521, the lower end of the upper block
  EXPECT_EQ(ring[3], 63);  // -24.711, the bottom beam
  EXPECT_THROW(calibench::assign_rings(cloud, {}), calibench::Error);
}

TEST(ScanRings, DepthEdgesAreTheNearEndsOfASolidForeground) {
  // One ring at 0.5 deg steps: a wall at 20 m, a car at 8 m over 10 firings.
  PointCloud cloud;
  for (int k = 0; k < 100; ++k)
    cloud.points.push_back(at(k >= 40 && k < 50 ? 8 : 20, -25 + 0.5 * k, -2));
  const std::vector<int> ring(cloud.size(), 0);
  calibench::DepthEdgeSettings s = one_ring_settings();
  const std::vector<std::size_t> e = calibench::depth_edge_points(cloud, ring, s);
  ASSERT_EQ(e.size(), 2u);
  EXPECT_EQ(e[0], 40u);
  EXPECT_EQ(e[1], 49u);
  // The car continues 9 steps inward from each edge: a smooth run of 3 keeps both.
  s.min_smooth_run = 3;
  EXPECT_EQ(calibench::depth_edge_points(cloud, ring, s), e);
  EXPECT_THROW(calibench::depth_edge_points(cloud, std::vector<int>(3, 0), s), calibench::Error);
}

TEST(ScanRings, FoliageJumpsAreNoEdgesWhenASmoothRunIsAsked) {
  // A wall at 20 m; in front of it a hedge whose returns alternate between leaves at 6 m and
  // 7.5 m at every firing (a jump at every step), and a pole at 5 m over 6 firings.
  PointCloud cloud;
  for (int k = 0; k < 120; ++k) {
    double r = 20;
    if (k >= 20 && k < 50) r = k % 2 == 0 ? 6.0 : 7.5;
    if (k >= 80 && k < 86) r = 5.0;
    cloud.points.push_back(at(r, -30 + 0.5 * k, -2));
  }
  const std::vector<int> ring(cloud.size(), 0);
  calibench::DepthEdgeSettings s = one_ring_settings();
  EXPECT_GT(calibench::depth_edge_points(cloud, ring, s).size(), 10u);  // the hedge's leaves
  s.min_smooth_run = 3;
  const std::vector<std::size_t> e = calibench::depth_edge_points(cloud, ring, s);
  EXPECT_EQ(e, (std::vector<std::size_t>{80, 85}));  // the pole's outline only
}
