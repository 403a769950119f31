#include "calibench/core/point_cloud.hpp"

#include <fmt/format.h>

#include "calibench/core/error.hpp"

namespace calibench {

void PointCloud::check_consistent() const {
  const std::size_t n = points.size();
  auto check = [n](std::size_t m, const char* name) {
    if (m != 0 && m != n)
      throw Error(
          fmt::format("point cloud: channel '{}' has {} entries for {} points", name, m, n));
  };
  check(time.size(), "time");
  check(label.size(), "label");
  check(instance.size(), "instance");
  check(range_true.size(), "range_true");
}

PointCloud PointCloud::select(const std::vector<std::size_t>& indices) const {
  PointCloud out;
  out.points.reserve(indices.size());
  for (std::size_t i : indices) out.points.push_back(points[i]);
  auto pick = [&indices](const auto& src, auto& dst) {
    if (src.empty()) return;
    dst.reserve(indices.size());
    for (std::size_t i : indices) dst.push_back(src[i]);
  };
  pick(time, out.time);
  pick(label, out.label);
  pick(instance, out.instance);
  pick(range_true, out.range_true);
  return out;
}

}  // namespace calibench
