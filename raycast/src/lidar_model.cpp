#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "calibench/core/error.hpp"
#include "calibench/core/yaml_reader.hpp"
#include "calibench/raycast/lidar.hpp"

#ifndef CALIBENCH_LIDAR_DATA_DIR
#define CALIBENCH_LIDAR_DATA_DIR ""
#endif

namespace calibench::raycast {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
}  // namespace

SpinningLidar::SpinningLidar(SpinningLidarSpec spec) : spec_(std::move(spec)) {
  if (spec_.beams.empty()) throw ConfigError(fmt::format("LiDAR '{}' has no beams", spec_.name));
  if (spec_.firings_per_revolution < 16)
    throw ConfigError(fmt::format("LiDAR '{}': firings_per_revolution must be >= 16", spec_.name));
  if (!(spec_.rotation_hz > 0.0))
    throw ConfigError(fmt::format("LiDAR '{}': rotation_hz must be > 0", spec_.name));
  if (!(spec_.max_range_m > spec_.min_range_m) || spec_.min_range_m < 0.0)
    throw ConfigError(fmt::format("LiDAR '{}': need 0 <= min_range_m < max_range_m", spec_.name));
  for (const Beam& b : spec_.beams)
    unit_directions_.emplace_back(std::cos(b.elevation_rad) * std::cos(b.azimuth_offset_rad),
                                  std::cos(b.elevation_rad) * std::sin(b.azimuth_offset_rad),
                                  std::sin(b.elevation_rad));
}

double SpinningLidar::head_azimuth_rad(std::size_t firing) const {
  // Clockwise seen from above: the azimuth decreases with time.
  return spec_.start_azimuth_rad - 2.0 * kPi * static_cast<double>(firing) /
                                       static_cast<double>(spec_.firings_per_revolution);
}

BeamRay SpinningLidar::ray(std::size_t laser, std::size_t firing) const {
  const double a = head_azimuth_rad(firing);
  const double c = std::cos(a), s = std::sin(a);
  const Vec3& d = unit_directions_[laser];
  const Vec3& o = spec_.beams[laser].origin_offset;
  BeamRay ray;
  ray.direction = Vec3(c * d.x() - s * d.y(), s * d.x() + c * d.y(), d.z());
  // The beam origin turns with the head.
  ray.origin = Vec3(c * o.x() - s * o.y(), s * o.x() + c * o.y(), o.z());
  ray.time_s = static_cast<double>(firing) /
               (static_cast<double>(spec_.firings_per_revolution) * spec_.rotation_hz);
  return ray;
}

SpinningLidarSpec load_lidar_spec(const fs::path& path) {
  const std::string file = path.string();
  if (!fs::exists(path)) throw DataError(file, "LiDAR beam table does not exist");
  const YAML::Node root = load_yaml_file(file);
  const YamlReader r(file, YamlReader::Errors::kData);
  r.check_keys(root, "a beam table",
               {"name", "min_range_m", "max_range_m", "range_resolution_m", "rotation_hz",
                "firings_per_revolution", "beam_divergence_mrad", "start_azimuth_deg", "lasers"});
  auto number = [&](const char* key, double fallback) { return r.number(root, key, fallback); };
  SpinningLidarSpec spec;
  spec.name = r.string(root, "name", path.stem().string());
  spec.rotation_hz = number("rotation_hz", spec.rotation_hz);
  const double firings =
      number("firings_per_revolution", static_cast<double>(spec.firings_per_revolution));
  if (firings < 16 || firings != std::floor(firings))
    throw DataError(file, root["firings_per_revolution"].Mark().line + 1, "firings_per_revolution",
                    "expected an integer >= 16");
  spec.firings_per_revolution = static_cast<std::size_t>(firings);
  spec.min_range_m = number("min_range_m", spec.min_range_m);
  spec.max_range_m = number("max_range_m", spec.max_range_m);
  spec.range_resolution_m = number("range_resolution_m", spec.range_resolution_m);
  spec.beam_divergence_rad = number("beam_divergence_mrad", spec.beam_divergence_rad * 1e3) * 1e-3;
  spec.start_azimuth_rad = number("start_azimuth_deg", spec.start_azimuth_rad / kDeg) * kDeg;
  const YAML::Node lasers = root["lasers"];
  if (!lasers || !lasers.IsSequence() || lasers.size() == 0)
    throw DataError(file, 0, "lasers", "expected a list of [elevation_deg, azimuth_offset_deg]");
  for (const YAML::Node& l : lasers) {
    if (!l.IsSequence() || (l.size() != 2 && l.size() != 4))
      throw DataError(file, l.Mark().line + 1, "lasers",
                      "expected [elevation_deg, azimuth_offset_deg] or [elevation_deg, "
                      "azimuth_offset_deg, horizontal_offset_m, vertical_offset_m]");
    const std::vector<double> v = r.as_numbers(l, "lasers");
    if (std::abs(v[0]) > 90.0)
      throw DataError(file, l.Mark().line + 1, "lasers", "elevation must lie in [-90, 90] deg");
    Beam beam;
    beam.elevation_rad = v[0] * kDeg;
    beam.azimuth_offset_rad = v[1] * kDeg;
    if (v.size() == 4) {
      // A horizontal offset perpendicular to the beam (Velodyne's convention), plus height.
      const double a = beam.azimuth_offset_rad;
      beam.origin_offset = Vec3(-std::sin(a) * v[2], std::cos(a) * v[2], v[3]);
    }
    spec.beams.push_back(beam);
  }
  try {
    SpinningLidar check(spec);
  } catch (const ConfigError& e) {
    throw DataError(file, e.what());
  }
  return spec;
}

std::vector<std::string> lidar_preset_names() {
  return {"hdl64e", "vlp16", "hdl32e", "os128"};
}

std::unique_ptr<LidarModel> make_lidar(const std::string& name_or_path) {
  for (const std::string& preset : lidar_preset_names())
    if (name_or_path == preset)
      return std::make_unique<SpinningLidar>(
          load_lidar_spec(fs::path(CALIBENCH_LIDAR_DATA_DIR) / (preset + ".yaml")));
  if (fs::exists(name_or_path) && fs::is_regular_file(name_or_path))
    return std::make_unique<SpinningLidar>(load_lidar_spec(name_or_path));
  throw ConfigError(fmt::format(
      "LiDAR '{}' is neither a preset (hdl64e, vlp16, hdl32e, os128) nor a beam-table file",
      name_or_path));
}

}  // namespace calibench::raycast
