// KITTI velodyne scans and calibration files.
#include "calibench/core/kitti.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <sstream>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "calibench reads KITTI's little-endian float32 records by memcpy");

namespace calibench::kitti {

namespace {

std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return {};
  const auto last = s.find_last_not_of(" \t\r\n");
  return s.substr(first, last - first + 1);
}

/// Parses whitespace-separated numbers; returns the index of the first bad token or -1.
int parse_numbers(const std::string& text, std::vector<double>& values,
                  std::string* bad_token = nullptr) {
  std::istringstream in(text);
  std::string token;
  int index = 0;
  while (in >> token) {
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(token.c_str(), &end);
    if (end != token.c_str() + token.size() || errno == ERANGE) {
      if (bad_token) *bad_token = token;
      return index;
    }
    values.push_back(v);
    ++index;
  }
  return -1;
}

fs::path require_file(const fs::path& path) {
  if (!fs::is_regular_file(path)) throw DataError(path.string(), "file not found");
  return path;
}

Eigen::Matrix<double, 3, 4> rows_3x4(const std::vector<double>& v) {
  Eigen::Matrix<double, 3, 4> M;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = v[static_cast<std::size_t>(r * 4 + c)];
  return M;
}

std::string join_numbers(const double* v, int n) {
  std::string out;
  for (int i = 0; i < n; ++i) {
    if (i > 0) out += ' ';
    out += format_number(v[i]);
  }
  return out;
}

std::string matrix_line(const std::string& key, const Eigen::Matrix<double, 3, 4>& M) {
  double v[12];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) v[r * 4 + c] = M(r, c);
  return key + ": " + join_numbers(v, 12) + "\n";
}

void check_finite_matrix(const fs::path& path, const CalibFile& file, const std::string& key,
                         const Eigen::MatrixXd& M) {
  if (!M.allFinite()) {
    int line = 0;
    for (const auto& [k, e] : file.entries)
      if (k == key) line = e.line;
    throw DataError(path.string(), line, key, "has a NaN or Inf value");
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Velodyne scans

PointCloud read_velodyne_bin(const fs::path& path) {
  require_file(path);
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) throw DataError(path.string(), "cannot read file size: " + ec.message());
  if (size % sizeof(LidarPoint) != 0)
    throw DataError(path.string(),
                    fmt::format("size {} bytes is not a multiple of 16 (KITTI scans are records "
                                "of 4 float32: x, y, z, reflectance); the file is truncated or "
                                "not a velodyne scan",
                                size));
  const std::string bytes = read_file(path);
  if (bytes.size() != size)
    throw DataError(path.string(), fmt::format("read {} of {} bytes", bytes.size(), size));
  PointCloud cloud;
  cloud.points.resize(size / sizeof(LidarPoint));
  if (size > 0) std::memcpy(cloud.points.data(), bytes.data(), size);
  std::size_t n_bad = 0, first_bad = 0;
  for (std::size_t i = 0; i < cloud.points.size(); ++i) {
    const LidarPoint& p = cloud.points[i];
    if (!(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) &&
          std::isfinite(p.intensity))) {
      if (n_bad++ == 0) first_bad = i;
    }
  }
  if (n_bad > 0) {
    const LidarPoint& p = cloud.points[first_bad];
    throw DataError(path.string(),
                    fmt::format("record {} (byte offset {}) has a NaN or Inf value (x={}, y={}, "
                                "z={}, reflectance={}); {} of {} records are non-finite",
                                first_bad, first_bad * sizeof(LidarPoint), p.x, p.y, p.z,
                                p.intensity, n_bad, cloud.points.size()));
  }
  return cloud;
}

void write_velodyne_bin(const fs::path& path, const PointCloud& cloud) {
  for (std::size_t i = 0; i < cloud.points.size(); ++i) {
    const LidarPoint& p = cloud.points[i];
    if (!(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) &&
          std::isfinite(p.intensity)))
      throw Error(
          fmt::format("{}: refusing to write point {} with a NaN or Inf value", path.string(), i));
  }
  write_file_atomic(path, cloud.points.data(), cloud.points.size() * sizeof(LidarPoint));
}

// ---------------------------------------------------------------------------------------------
// Calibration files

CalibFile CalibFile::read(const fs::path& path) {
  require_file(path);
  CalibFile file;
  file.path = path;
  std::istringstream in(read_file(path));
  std::string raw;
  int line_no = 0;
  while (std::getline(in, raw)) {
    ++line_no;
    const std::string line = trim(raw);
    if (line.empty() || line[0] == '#') continue;
    const auto colon = line.find(':');
    if (colon == std::string::npos || colon == 0)
      throw DataError(path.string(), line_no, trim(line.substr(0, 20)),
                      "expected 'KEY: value value ...'");
    Entry entry;
    const std::string key = trim(line.substr(0, colon));
    entry.line = line_no;
    entry.text = trim(line.substr(colon + 1));
    entry.numeric = parse_numbers(entry.text, entry.values) < 0;
    if (!entry.numeric) entry.values.clear();
    if (file.has(key)) throw DataError(path.string(), line_no, key, "key appears twice");
    file.entries.emplace_back(key, std::move(entry));
  }
  return file;
}

bool CalibFile::has(const std::string& key) const {
  for (const auto& [k, e] : entries)
    if (k == key) return true;
  return false;
}

const std::vector<double>& CalibFile::get(const std::string& key, int expected) const {
  for (const auto& [k, e] : entries) {
    if (k != key) continue;
    if (!e.numeric) {
      std::vector<double> ignored;
      std::string bad;
      const int index = parse_numbers(e.text, ignored, &bad);
      throw DataError(path.string(), e.line, key,
                      fmt::format("value {} ('{}') is not a number", index + 1, bad));
    }
    if (expected >= 0 && e.values.size() != static_cast<std::size_t>(expected))
      throw DataError(path.string(), e.line, key,
                      fmt::format("has {} values, expected {}", e.values.size(), expected));
    return e.values;
  }
  throw DataError(path.string(), 0, key,
                  expected >= 0 ? fmt::format("missing (expected a line with {} values)", expected)
                                : std::string("missing"));
}

Eigen::Matrix<double, 3, 4> CalibFile::get_3x4(const std::string& key) const {
  return rows_3x4(get(key, 12));
}

Eigen::Matrix3d CalibFile::get_3x3(const std::string& key) const {
  const auto& v = get(key, 9);
  Eigen::Matrix3d M;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) M(r, c) = v[static_cast<std::size_t>(r * 3 + c)];
  return M;
}

namespace {

void read_projections(const CalibFile& file, const char* const keys[4], Calibration& calib) {
  for (int i = 0; i < 4; ++i) {
    calib.P[i] = file.get_3x4(keys[i]);
    check_finite_matrix(file.path, file, keys[i], calib.P[i]);
  }
}

SE3 rectified(const Eigen::Matrix3d& R_rect, const SE3& T) {
  SE3 R = SE3::Identity();
  R.linear() = R_rect;
  return R * T;
}

}  // namespace

Calibration read_odometry_calib(const fs::path& path) {
  const CalibFile file = CalibFile::read(path);
  Calibration calib;
  const char* const keys[4] = {"P0", "P1", "P2", "P3"};
  read_projections(file, keys, calib);
  const auto Tr = file.get_3x4("Tr");
  check_finite_matrix(path, file, "Tr", Tr);
  calib.T_cam_lidar = from_3x4(Tr);
  // Not in KITTI's files: an optional image_2 size (as raw's S_rect_02), which LiDAR-only
  // sequences written by `calibench generate-lidar` carry since they have no image to measure.
  if (file.has("S_rect_02")) {
    const auto& size = file.get("S_rect_02", 2);
    int line = 0;
    for (const auto& [key, entry] : file.entries)
      if (key == "S_rect_02") line = entry.line;
    if (!(size[0] >= 1.0 && size[1] >= 1.0 && size[0] < 1e6 && size[1] < 1e6))
      throw DataError(path.string(), line, "S_rect_02",
                      fmt::format("expected a positive image size, got {} {}", size[0], size[1]));
    calib.width = static_cast<int>(std::lround(size[0]));
    calib.height = static_cast<int>(std::lround(size[1]));
  }
  return calib;
}

Calibration read_object_calib(const fs::path& path) {
  const CalibFile file = CalibFile::read(path);
  Calibration calib;
  const char* const keys[4] = {"P0", "P1", "P2", "P3"};
  read_projections(file, keys, calib);
  const Eigen::Matrix3d R0 = file.get_3x3("R0_rect");
  const auto Tr = file.get_3x4("Tr_velo_to_cam");
  check_finite_matrix(path, file, "R0_rect", R0);
  check_finite_matrix(path, file, "Tr_velo_to_cam", Tr);
  calib.T_cam_lidar = rectified(R0, from_3x4(Tr));
  return calib;
}

Calibration read_raw_calib(const fs::path& day_dir) {
  const CalibFile cam = CalibFile::read(day_dir / "calib_cam_to_cam.txt");
  const CalibFile velo = CalibFile::read(day_dir / "calib_velo_to_cam.txt");
  Calibration calib;
  const char* const keys[4] = {"P_rect_00", "P_rect_01", "P_rect_02", "P_rect_03"};
  read_projections(cam, keys, calib);
  const Eigen::Matrix3d R_rect = cam.get_3x3("R_rect_00");
  check_finite_matrix(cam.path, cam, "R_rect_00", R_rect);
  if (cam.has("S_rect_02")) {
    const auto& s = cam.get("S_rect_02", 2);
    calib.width = static_cast<int>(std::lround(s[0]));
    calib.height = static_cast<int>(std::lround(s[1]));
  }
  const Eigen::Matrix3d R = velo.get_3x3("R");
  const auto& t = velo.get("T", 3);
  check_finite_matrix(velo.path, velo, "R", R);
  const Eigen::Vector3d T(t[0], t[1], t[2]);
  check_finite_matrix(velo.path, velo, "T", T);
  calib.T_cam_lidar = rectified(R_rect, make_transform(R, T));
  return calib;
}

std::string format_number(double value) {
  return fmt::format("{:.12e}", value);
}

void write_odometry_calib(const fs::path& path, const Calibration& calib) {
  std::string text;
  for (int i = 0; i < 4; ++i) text += matrix_line(fmt::format("P{}", i), calib.P[i]);
  text += matrix_line("Tr", to_3x4(calib.T_cam_lidar));
  write_file_atomic(path, text);
}

// ---------------------------------------------------------------------------------------------
// Poses and times

std::vector<SE3> read_poses(const fs::path& path) {
  require_file(path);
  std::istringstream in(read_file(path));
  std::vector<SE3> poses;
  std::string raw;
  int line_no = 0;
  while (std::getline(in, raw)) {
    ++line_no;
    const std::string line = trim(raw);
    if (line.empty()) continue;
    std::vector<double> v;
    std::string bad;
    if (const int index = parse_numbers(line, v, &bad); index >= 0)
      throw DataError(path.string(), line_no, "pose",
                      fmt::format("value {} ('{}') is not a number", index + 1, bad));
    if (v.size() != 12)
      throw DataError(path.string(), line_no, "pose",
                      fmt::format("has {} values, expected 12 (a row-major 3x4 [R|t])", v.size()));
    poses.push_back(from_3x4(rows_3x4(v)));
  }
  return poses;
}

void write_poses(const fs::path& path, const std::vector<SE3>& poses) {
  std::string text;
  for (const SE3& T : poses) {
    const Eigen::Matrix<double, 3, 4> M = to_3x4(T);
    double v[12];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) v[r * 4 + c] = M(r, c);
    text += join_numbers(v, 12) + "\n";
  }
  write_file_atomic(path, text);
}

std::vector<double> read_times(const fs::path& path) {
  require_file(path);
  std::istringstream in(read_file(path));
  std::vector<double> times;
  std::string raw;
  int line_no = 0;
  while (std::getline(in, raw)) {
    ++line_no;
    const std::string line = trim(raw);
    if (line.empty()) continue;
    std::vector<double> v;
    std::string bad;
    if (parse_numbers(line, v, &bad) >= 0 || v.size() != 1 || !std::isfinite(v[0]))
      throw DataError(path.string(), line_no, "time",
                      fmt::format("expected one number (seconds), got '{}'", line));
    times.push_back(v[0]);
  }
  return times;
}

void write_times(const fs::path& path, const std::vector<double>& times) {
  std::string text;
  for (double t : times) text += format_number(t) + "\n";
  write_file_atomic(path, text);
}

}  // namespace calibench::kitti
