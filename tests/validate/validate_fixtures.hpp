#pragma once
// Helpers shared by the validator's test files (one executable, test_validate): a temporary
// folder per test, an in-memory dataset of tiny frames with known ground truth that sweeps open
// through "mem://NAME/N" paths, and a sweep spec parsed from YAML text.
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>
#include <opencv2/core.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/random.hpp"
#include "calibench/methods/builtin.hpp"
#include "calibench/validate/spec.hpp"

namespace calibench::validate {

inline constexpr double kDeg = M_PI / 180.0;

inline fs::path temp_dir(const std::string& name) {
  static std::atomic<int> counter{0};
  const fs::path p =
      fs::temp_directory_path() / ("calibench_validate_" + std::to_string(::getpid()) + "_" +
                                   std::to_string(counter++) + "_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

// --- an in-memory dataset: tiny frames with distinct, known ground truth ---------------

class MemoryDataset final : public Dataset {
 public:
  /// `one_rig`: every frame has frame 0's T_cam_lidar, as in one sequence.
  MemoryDataset(fs::path root, std::size_t n, std::uint64_t seed, bool one_rig = false)
      : root_(std::move(root)) {
    Rng rng(seed);
    for (std::size_t i = 0; i < n; ++i) {
      Frame f;
      f.id = OdometryWriter::frame_name(i);
      f.index = i;
      f.image = cv::Mat(8, 16, CV_8UC3, cv::Scalar(100, 120, 140));
      for (int k = 0; k < 40; ++k)
        f.cloud.points.push_back({static_cast<float>(rng.uniform(2, 30)),
                                  static_cast<float>(rng.uniform(-5, 5)),
                                  static_cast<float>(rng.uniform(-1, 2)), 0.5f});
      f.camera.width = 16;
      f.camera.height = 8;
      f.camera.fx = f.camera.fy = 10;
      f.camera.cx = 8;
      f.camera.cy = 4;
      // KITTI-like axes swap plus a frame-specific twist and lever arm.
      Mat3 R_axes;
      R_axes << 0, -1, 0, 0, 0, -1, 1, 0, 0;
      f.T_cam_lidar =
          make_transform(Mat3(so3_exp(0.05 * rng.unit_vector()) * R_axes),
                         Vec3(rng.uniform(-0.1, 0.1), -0.07 + rng.uniform(-0.1, 0.1), -0.3));
      if (one_rig && i > 0) f.T_cam_lidar = frames_.front().T_cam_lidar;
      frames_.push_back(f);
    }
  }
  DatasetLayout layout() const override { return DatasetLayout::kOdometry; }
  const fs::path& root() const override { return root_; }
  std::size_t size() const override { return frames_.size(); }
  std::string frame_id(std::size_t i) const override { return frames_.at(i).id; }
  Frame load(std::size_t i, const LoadOptions&) const override { return frames_.at(i); }
  std::vector<DatasetWarning> warnings() const override { return {}; }

 private:
  fs::path root_;
  std::vector<Frame> frames_;
};

// Paths "mem://NAME/N" open as N-frame memory datasets seeded by NAME, each frame with its own
// extrinsic; "memseq://NAME/N" as one sequence whose frames share one extrinsic.
inline std::unique_ptr<Dataset> open_memory(const fs::path& p) {
  const std::string s = p.string();
  const auto slash = s.rfind('/');
  if (s.rfind("mem", 0) != 0 || slash == std::string::npos)
    throw DataError(s, "not a memory dataset");
  const std::size_t n = std::stoul(s.substr(slash + 1));
  return std::make_unique<MemoryDataset>(p, n, std::hash<std::string>{}(s.substr(0, slash)) % 1000,
                                         s.rfind("memseq:", 0) == 0);
}

inline SweepSpec spec_from(const std::string& yaml) {
  methods::register_builtin_methods();
  return parse_sweep_spec(YAML::Load(yaml));
}

}  // namespace calibench::validate
