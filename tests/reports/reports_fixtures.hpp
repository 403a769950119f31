#pragma once
// Helpers shared by the report test files (one executable, test_reports): a fresh folder per
// test, a small sweep (identity and perturbed-oracle on two synthetic frames written here and
// the three real KITTI frames, two ranges, plus a robustness axis), and readers of the report's
// CSV tables and of the summary's groups.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/core/dataset.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/methods/reference.hpp"
#include "calibench/validate/spec.hpp"
#include "calibench/validate/sweep.hpp"

namespace calibench::test {

namespace fs = std::filesystem;
using nlohmann::json;

inline const fs::path kKitti = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";

inline fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() /
                     ("calibench-test-reports-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// A two-frame synthetic sequence: a ground plane, a wall and poles, with a KITTI-like rig.
inline fs::path write_synthetic_sequence(const fs::path& dir) {
  const CameraModel cam = camera_preset("fixture");
  kitti::Calibration calib;
  for (auto& P : calib.P) P = cam.P();
  Mat3 R;
  R << 0, -1, 0, 0, 0, -1, 1, 0, 0;  // LiDAR (x fwd, y left, z up) -> camera (x right, y down)
  calib.T_cam_lidar = make_transform(R, Vec3(0.0, -0.08, -0.27));
  OdometryWriter writer(dir, calib);
  for (std::size_t f = 0; f < 2; ++f) {
    PointCloud cloud;
    const double shift = 1.5 * static_cast<double>(f);
    for (double x = 3; x < 40; x += 0.25)
      for (double y = -12; y < 12; y += 0.25)
        cloud.points.push_back({float(x), float(y), -1.73f, 0.3f});
    for (double y = -8; y < 8; y += 0.1)
      for (double z = -1.7; z < 3; z += 0.1)
        cloud.points.push_back({float(22 - shift), float(y), float(z), 0.6f});
    for (double py : {-4.0, 3.0, 6.5})
      for (double z = -1.7; z < 2.5; z += 0.05)
        cloud.points.push_back({float(9 - shift), float(py), float(z), 0.9f});
    cv::Mat image(cam.height, cam.width, CV_8UC3, cv::Scalar(200, 170, 130));
    cv::rectangle(image, cv::Rect(0, cam.height / 2, cam.width, cam.height / 2),
                  cv::Scalar(90, 90, 90), cv::FILLED);
    writer.write_frame(f, image, cloud);
  }
  writer.write_metadata({0.0, 0.1}, {SE3::Identity(), SE3::Identity()});
  return dir;
}

inline std::string spec_yaml(const fs::path& sim_dir) {
  return "seed: 7\n"
         "trials_per_frame: 3\n"
         "protocols: [uniform]\n"
         "ranges: [5deg/0.2m, 10deg/0.5m]\n"
         "datasets:\n"
         "  - {label: synth, domain: sim, path: " +
         sim_dir.string() +
         "}\n"
         "  - {label: kitti, domain: real, path: " +
         kKitti.string() +
         "}\n"
         "  - {label: kitti-noisy, domain: real, path: " +
         kKitti.string() +
         ", frames: [0]}\n"
         "methods:\n"
         "  - {name: identity}\n"
         "  - {name: perturbed-oracle, settings: {rotation_deg: {distribution: halfnormal, sigma: "
         "0.5},\n"
         "     translation_cm: {distribution: halfnormal, sigma: 3}, failure_rate: 0.1}}\n"
         "success_thresholds: [1deg/2.5cm, 2deg/5cm]\n"
         "robustness: {parameter: range_noise_sigma, values: [0, 0.05], datasets: [kitti-noisy]}\n";
}

// A complete sweep in `root/sweep` (the datasets in root/synth).
inline fs::path make_sweep(const fs::path& root) {
  methods::register_reference_methods(methods::MethodRegistry::instance());
  const fs::path sim = write_synthetic_sequence(root / "synth");
  validate::SweepSpec spec = validate::parse_sweep_spec(YAML::Load(spec_yaml(sim)));
  validate::SweepSettings settings;
  settings.threads = 1;
  const validate::SweepResult r = validate::run_sweep(spec, root / "sweep", settings);
  EXPECT_TRUE(r.complete);
  return root / "sweep";
}

inline std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline std::vector<std::vector<std::string>> read_csv(const fs::path& p) {
  std::vector<std::vector<std::string>> rows;
  std::ifstream in(p);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::string cell;
    bool quoted = false;
    for (char c : line) {
      if (c == '"')
        quoted = !quoted;
      else if (c == ',' && !quoted) {
        cells.push_back(cell);
        cell.clear();
      } else
        cell += c;
    }
    cells.push_back(cell);
    rows.push_back(cells);
  }
  return rows;
}

inline double cell(const std::vector<std::string>& header, const std::vector<std::string>& row,
                   const std::string& name) {
  for (std::size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return row.at(i).empty() ? std::nan("") : std::stod(row.at(i));
  ADD_FAILURE() << "no column " << name;
  return std::nan("");
}

inline std::string column(const std::vector<std::string>& header,
                          const std::vector<std::string>& row, const std::string& name) {
  for (std::size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return row.at(i);
  return {};
}

inline const json* find_group(const json& summary, const std::string& domain,
                              const std::string& method, const std::string& range) {
  for (const json& g : summary["groups"]) {
    if (g["domain"] == domain && g["method"] == method && g["range"] == range &&
        g["varied_param"].is_null())
      return &g;
  }
  return nullptr;
}

// The report's four sections, and the folded blocks of its details section.
inline const char* const kSections[] = {"answer", "pictures", "grid", "details"};
inline const char* const kDetails[] = {"paper",      "distributions", "axes",      "gap",
                                       "robustness", "runtime",       "provenance"};

}  // namespace calibench::test
