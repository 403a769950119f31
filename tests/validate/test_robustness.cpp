// Tests of the robustness axes: load-time parameters applied to loaded frames, and regenerated
// sequences (ray drop, time offset, scene density, image blur) with their ground truth kept.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/validate/generation.hpp"
#include "calibench/validate/record.hpp"
#include "calibench/validate/robustness.hpp"
#include "calibench/validate/spec.hpp"
#include "calibench/validate/stats.hpp"
#include "calibench/validate/sweep.hpp"
#include "validate_fixtures.hpp"

namespace calibench::validate {
namespace {

TEST(Sweep, LoadTimeRobustnessAxis) {
  const fs::path out = temp_dir("robust");
  const SweepSpec spec = spec_from(R"(
trials_per_frame: 2
ranges: [5deg/0.2m]
datasets: [{label: d, domain: sim, path: "mem://c/3"}, {label: e, domain: real, path: "mem://e/2"}]
methods: [identity]
robustness: {parameter: intrinsics_error, values: [0, 0.05], datasets: [d]}
)");
  ASSERT_TRUE(run_sweep(spec, out, {}, {}, open_memory).complete);
  const auto records = read_records(out);
  EXPECT_EQ(records.size(), 3u * 2u * 2u + 2u * 2u);
  std::size_t varied = 0;
  for (const auto& r : records) {
    if (r.dataset == "d") {
      ASSERT_TRUE(r.varied_param.has_value());
      EXPECT_EQ(*r.varied_param, "intrinsics_error");
      ++varied;
    } else {
      EXPECT_FALSE(r.varied_param.has_value());
    }
  }
  EXPECT_EQ(varied, 12u);

  MemoryDataset ds("mem://x", 1, 1);
  const Frame f = ds.load(0, {});
  const Frame k = apply_load_time_param(f, RobustnessParam::kIntrinsicsError, 0.05, 1);
  EXPECT_NEAR(k.camera.fx, 10.5, 1e-12);
  EXPECT_TRUE(k.T_cam_lidar.isApprox(f.T_cam_lidar));
  Frame big = f;
  for (int i = 0; i < 5000; ++i) big.cloud.points.push_back({10, 0, 0, 0});
  const Frame dropped = apply_load_time_param(big, RobustnessParam::kRayDropRate, 0.3, 2);
  EXPECT_NEAR(static_cast<double>(dropped.cloud.size()) / big.cloud.size(), 0.7, 0.03);
  const Frame noisy = apply_load_time_param(big, RobustnessParam::kRangeNoiseSigma, 0.05, 3);
  std::vector<double> dr;
  for (std::size_t i = 40; i < noisy.cloud.size(); ++i)
    dr.push_back(noisy.cloud.points[i].x - 10.0);
  EXPECT_NEAR(compute_stats(dr).std, 0.05, 0.004);
  EXPECT_NEAR(mean(dr), 0.0, 0.004);
}

TEST(Sweep, GeneratedDatasetAndRegenerateRobustnessAxis) {
  if (!generator_available()) GTEST_SKIP() << "this build has no render module";
  methods::register_builtin_methods();
  const fs::path dir = temp_dir("generate");
  write_file_atomic(dir / "spec.yaml", R"(
seed: 2
trials_per_frame: 2
ranges: [5deg/0.2m]
datasets:
  - {label: sim, domain: sim, path: seq, generate: {preset: fixture, frames: 2}}
methods: [identity, perturbed-oracle]
robustness: {parameter: ray_drop_rate, values: [0, 0.5], mode: regenerate}
)");
  SweepSpec spec = load_sweep_spec(dir / "spec.yaml");
  SweepSettings settings;
  settings.threads = 2;
  const SweepResult r = run_sweep(spec, dir / "out", settings);
  ASSERT_TRUE(r.complete);
  EXPECT_EQ(r.n_expected, 2u * 2u * 2u * 2u);
  // The base sequence and one sequence per value exist; the extrinsic is the same in all, and
  // dropping half the rays halves the points.
  const auto base = open_dataset(dir / "seq");
  const auto v0 = open_dataset(robustness_cache_dir(dir / "seq", RobustnessParam::kRayDropRate, 0));
  const auto v5 =
      open_dataset(robustness_cache_dir(dir / "seq", RobustnessParam::kRayDropRate, 0.5));
  const Frame f0 = v0->load(0), f5 = v5->load(0);
  EXPECT_TRUE(base->load(0).T_cam_lidar.isApprox(f0.T_cam_lidar, 1e-12));
  EXPECT_TRUE(f5.T_cam_lidar.isApprox(f0.T_cam_lidar, 1e-12));
  ASSERT_GT(f0.cloud.size(), 100u);
  EXPECT_NEAR(static_cast<double>(f5.cloud.size()) / static_cast<double>(f0.cloud.size()), 0.5,
              0.1);
  for (const auto& rec : read_records(dir / "out")) {
    EXPECT_TRUE(rec.T_gt.isApprox(f0.T_cam_lidar, 1e-9)) << rec.key;
    ASSERT_TRUE(rec.varied_param.has_value());
  }
  // A rerun regenerates nothing and runs nothing.
  EXPECT_EQ(run_sweep(load_sweep_spec(dir / "spec.yaml"), dir / "out", settings).n_run, 0u);
  // A parameter without a generator field is refused before any work, and so is a generator
  // parameter applied to loaded frames or a value out of its range.
  auto expect_refused = [&](const std::string& robustness, const std::string& needle) {
    write_file_atomic(dir / "bad.yaml",
                      "ranges: [5deg/0.2m]\n"
                      "datasets: [{label: sim, domain: sim, path: seq2, generate: {preset: "
                      "fixture, frames: 2}}]\nmethods: [identity]\nrobustness: " +
                          robustness + "\n");
    try {
      load_sweep_spec(dir / "bad.yaml");
      ADD_FAILURE() << "accepted: " << robustness;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_refused("{parameter: intrinsics_error, values: [0, 0.01], mode: regenerate}",
                 "no field in the generator's settings");
  expect_refused("{parameter: time_offset_s, values: [0, 0.01], mode: load}",
                 "cannot be applied to loaded frames");
  expect_refused("{parameter: scene_density, values: [1, 4]}", "scene density must be in [0, 3]");
  expect_refused("{parameter: time_offset_s, values: [0, 2]}", "within [-1, 1] s");
  EXPECT_FALSE(fs::exists(dir / "seq2"));
}

// Runs a one-dataset regenerate sweep of `identity` over `values` of `param` on a 1-frame
// fixture sequence, and returns frame 0 of each value's sequence.
std::vector<Frame> regenerated_frames(
    const fs::path& dir, const std::string& param, const std::vector<double>& values,
    const std::string& generate = "{preset: fixture, frames: 1}") {
  std::string list;
  for (double v : values) list += (list.empty() ? "" : ", ") + fmt::format("{:g}", v);
  write_file_atomic(dir / "spec.yaml",
                    fmt::format("seed: 3\nranges: [2deg/0.1m]\n"
                                "datasets: [{{label: sim, domain: sim, path: seq, generate: {}}}]\n"
                                "methods: [identity]\n"
                                "robustness: {{parameter: {}, values: [{}], mode: regenerate}}\n",
                                generate, param, list));
  SweepSettings settings;
  settings.threads = 2;
  const SweepResult r = run_sweep(load_sweep_spec(dir / "spec.yaml"), dir / "out", settings);
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(r.n_expected, values.size());
  std::vector<Frame> frames;
  for (double v : values)
    frames.push_back(
        open_dataset(robustness_cache_dir(dir / "seq", parse_robustness_param(param), v))->load(0));
  for (const auto& rec : read_records(dir / "out")) {
    EXPECT_TRUE(rec.T_gt.isApprox(frames.front().T_cam_lidar, 1e-9)) << rec.key;
    EXPECT_EQ(rec.varied_param.value_or(""), param);
  }
  return frames;
}

TEST(Sweep, RegenerateAxisTimeOffsetShiftsTheImageAlongTheEgoMotion) {
  if (!generator_available()) GTEST_SKIP() << "this build has no render module";
  methods::register_builtin_methods();
  // Analytic case: the ego car drives straight at 8 m/s toward a wall facing it. An image
  // taken dt late is taken 8 dt closer to the wall, so the rendered depth at the image centre
  // is 8 dt smaller, while calib.txt and the sweep stay nominal.
  const fs::path dir = temp_dir("time_offset");
  write_file_atomic(dir / "wall.yaml", R"(
name: wall
objects:
  - {name: wall, primitive: {type: box, size: [1, 80, 40]}, position: [40, 0, 0], material: brick,
     class: building}
materials: [{name: brick, albedo: [0.6, 0.3, 0.2], reflectivity: 0.4}]
trajectory: {type: spline, speed_mps: 8, points: [[-10, 0, 0], [0, 0, 0], [10, 0, 0]]}
)");
  constexpr double kDt = 0.05;
  const auto frames = regenerated_frames(
      dir, "time_offset_s", {0, kDt},
      "{preset: fixture, frames: 1, scene: " + (dir / "wall.yaml").string() + "}");
  auto centre_depth = [](const Frame& f) {
    const int u = static_cast<int>(std::lround(f.camera.cx)),
              v = static_cast<int>(std::lround(f.camera.cy));
    return static_cast<double>(f.depth.at<float>(v, u));
  };
  ASSERT_FALSE(frames[0].depth.empty());
  ASSERT_GT(centre_depth(frames[0]), 20.0);
  EXPECT_NEAR(centre_depth(frames[0]) - centre_depth(frames[1]), 8.0 * kDt, 1e-3);
  EXPECT_EQ(frames[0].cloud.size(), frames[1].cloud.size());
  EXPECT_TRUE(frames[1].T_cam_lidar.isApprox(frames[0].T_cam_lidar, 1e-12));
  // The scan is the same; only the image moved.
  for (std::size_t i = 0; i < frames[0].cloud.size(); i += 97)
    EXPECT_EQ(frames[0].cloud.points[i].x, frames[1].cloud.points[i].x);
}

TEST(Sweep, RegenerateAxisSceneDensityChangesTheProps) {
  if (!generator_available()) GTEST_SKIP() << "this build has no render module";
  methods::register_builtin_methods();
  const auto frames = regenerated_frames(temp_dir("density"), "scene_density", {0, 3});
  auto count = [](const Frame& f, std::uint16_t cls) {
    return std::count(f.cloud.label.begin(), f.cloud.label.end(), cls);
  };
  auto instances = [](const Frame& f) {
    return std::set<std::uint32_t>(f.cloud.instance.begin(), f.cloud.instance.end()).size();
  };
  ASSERT_FALSE(frames[0].cloud.label.empty());
  constexpr std::uint16_t kCar = 10, kTrunk = 71;  // SemanticKITTI ids (scenes/scene.hpp)
  EXPECT_EQ(count(frames[0], kCar), 0);
  EXPECT_EQ(count(frames[0], kTrunk), 0);
  EXPECT_GT(count(frames[1], kCar), 100);
  EXPECT_GT(instances(frames[1]), instances(frames[0]) + 5);
}

TEST(Sweep, RegenerateAxisImageBlurBlursBeforeTheSensorNoise) {
  if (!generator_available()) GTEST_SKIP() << "this build has no render module";
  methods::register_builtin_methods();
  const auto frames = regenerated_frames(temp_dir("blur"), "image_blur_sigma", {0, 2},
                                         "{preset: fixture, frames: 1, render: {sensor_noise: "
                                         "false}}");
  auto sharpness = [](const cv::Mat& bgr) {
    cv::Mat grey, lap;
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    cv::Laplacian(grey, lap, CV_64F);
    cv::Scalar m, sd;
    cv::meanStdDev(lap, m, sd);
    return sd[0] * sd[0];
  };
  ASSERT_EQ(frames[0].image.size(), frames[1].image.size());
  EXPECT_LT(sharpness(frames[1].image), 0.3 * sharpness(frames[0].image));
  // The ground truth is not blurred: depth maps agree exactly.
  EXPECT_EQ(cv::norm(frames[0].depth, frames[1].depth, cv::NORM_INF), 0.0);
}

}  // namespace
}  // namespace calibench::validate
