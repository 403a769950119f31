#include "calibench/core/scan_rings.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <utility>

#include "calibench/core/error.hpp"

namespace calibench {

std::vector<double> hdl64e_elevations_deg() {
  return {-7.158,  -6.818,  0.318,   0.658,   -6.478,  -6.138,  -8.521,  -8.180,  -5.798,  -5.458,
          -7.839,  -7.499,  -3.080,  -2.741,  -5.118,  -4.778,  -2.401,  -2.061,  -4.439,  -4.099,
          -1.722,  -1.382,  -3.759,  -3.420,  0.999,   1.339,   -1.042,  -0.702,  1.680,   2.021,
          -0.362,  -0.022,  -22.738, -22.226, -11.514, -11.002, -21.715, -21.204, -24.711, -24.276,
          -20.693, -20.183, -23.763, -23.250, -16.615, -16.106, -19.673, -19.163, -15.596, -15.087,
          -18.558, -18.144, -14.577, -14.067, -17.634, -17.125, -10.490, -9.977,  -13.557, -13.047,
          -9.464,  -8.950,  -12.536, -12.025};
}

std::vector<int> assign_rings(const PointCloud& cloud, const std::vector<double>& elevations_deg) {
  if (elevations_deg.empty()) throw Error("assign_rings: no beam elevations given");
  std::vector<double> el = elevations_deg;
  std::sort(el.begin(), el.end(), std::greater<>());  // ring 0 = highest beam
  // Midpoints between neighbouring beams: a point belongs to the beam whose interval holds it.
  std::vector<double> cut;
  for (std::size_t i = 1; i < el.size(); ++i) cut.push_back(0.5 * (el[i - 1] + el[i]));
  std::vector<int> ring(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const LidarPoint& p = cloud.points[i];
    const double e = std::atan2(p.z, std::hypot(p.x, p.y)) * 180.0 / M_PI;
    // cut is descending: count the cuts above e.
    const auto it = std::lower_bound(cut.begin(), cut.end(), e, std::greater<>());
    ring[i] = static_cast<int>(it - cut.begin());
  }
  return ring;
}

std::vector<std::size_t> depth_edge_points(const PointCloud& cloud, const std::vector<int>& ring,
                                           const DepthEdgeSettings& s) {
  if (ring.size() != cloud.size()) throw Error("depth_edge_points: one ring per point expected");
  if (!ring.empty() && *std::min_element(ring.begin(), ring.end()) < 0)
    throw Error("depth_edge_points: rings must be non-negative");
  const int rings = ring.empty() ? 0 : *std::max_element(ring.begin(), ring.end()) + 1;
  std::vector<std::vector<std::pair<double, std::size_t>>> by_ring(static_cast<std::size_t>(rings));
  std::vector<double> range(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const LidarPoint& p = cloud.points[i];
    range[i] = std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z);
    by_ring[static_cast<std::size_t>(ring[i])].emplace_back(std::atan2(p.y, p.x), i);
  }
  std::vector<char> edge(cloud.size(), 0);
  for (auto& pts : by_ring) {
    std::sort(pts.begin(), pts.end());
    // jump[k]: between pts[k - 1] and pts[k] the range jumps, or there is a gap (no neighbour).
    const std::size_t n = pts.size();
    std::vector<char> jump(n + 1, 1), gap(n + 1, 1);
    for (std::size_t k = 1; k < n; ++k) {
      gap[k] = pts[k].first - pts[k - 1].first > s.max_azimuth_gap_rad;
      const double ra = range[pts[k - 1].second], rb = range[pts[k].second];
      const double near = std::min(ra, rb), far = std::max(ra, rb);
      jump[k] = gap[k] || far - near > std::max(s.jump_m, s.jump_rel * near);
    }
    // Steps from index k away from the jump (dir -1: towards lower indices) without a jump.
    auto smooth_run = [&](std::size_t k, int dir) {
      int run = 0;
      for (std::size_t j = k; run < s.min_smooth_run; ++run) {
        const std::size_t step = dir < 0 ? j : j + 1;  // the step between j and its neighbour
        if (dir < 0 ? j == 0 : j + 1 >= n) break;
        if (jump[step]) break;
        j = dir < 0 ? j - 1 : j + 1;
      }
      return run;
    };
    for (std::size_t k = 1; k < n; ++k) {
      if (gap[k] || !jump[k]) continue;
      const std::size_t a = pts[k - 1].second, b = pts[k].second;
      // The near side: a (index k - 1, continuing downwards) or b (index k, upwards).
      const bool a_near = range[a] < range[b];
      if (s.min_smooth_run > 0 &&
          smooth_run(a_near ? k - 1 : k, a_near ? -1 : +1) < s.min_smooth_run)
        continue;
      edge[a_near ? a : b] = 1;
    }
  }
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < edge.size(); ++i)
    if (edge[i]) out.push_back(i);
  return out;
}

}  // namespace calibench
