// Tests of the dataset generator: LiDAR ranges against the rendered depth (the same Embree
// world), image timing, the sequence read back by core's KITTI readers, determinism,
// regeneration and resume, per-sequence and per-frame variation, settings and bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/projection.hpp"
#include "calibench/raycast/world.hpp"
#include "calibench/render/generate.hpp"
#include "calibench/render/renderer.hpp"
#include "calibench/scenes/scene_file.hpp"
#include "render_fixtures.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::render;

namespace {

/// Bilinear interpolation of inverse depth around (u, v), valid only where the 3x3 block
/// around the nearest pixel is planar (inverse depth affine in the pixel coordinates, as it is
/// exactly on a plane) and has no empty pixel. Returns 0 on a depth edge.
double planar_depth_at(const cv::Mat& depth, double u, double v) {
  const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
  if (x0 < 1 || y0 < 1 || x0 + 2 >= depth.cols || y0 + 2 >= depth.rows) return 0;
  double id[4][4];
  for (int dy = -1; dy <= 2; ++dy)
    for (int dx = -1; dx <= 2; ++dx) {
      const float d = depth.at<float>(y0 + dy, x0 + dx);
      if (!(d > 0)) return 0;
      id[dy + 1][dx + 1] = 1.0 / d;
    }
  // Second differences vanish on a plane (relative tolerance).
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      const double scale = 1e-3 * id[r][c];
      if (c >= 1 && c <= 2 && std::abs(id[r][c - 1] + id[r][c + 1] - 2 * id[r][c]) > scale)
        return 0;
      if (r >= 1 && r <= 2 && std::abs(id[r - 1][c] + id[r + 1][c] - 2 * id[r][c]) > scale)
        return 0;
    }
  const double ax = u - x0, ay = v - y0;
  const double top = id[1][1] * (1 - ax) + id[1][2] * ax;
  const double bottom = id[2][1] * (1 - ax) + id[2][2] * ax;
  return 1.0 / (top * (1 - ay) + bottom * ay);
}

std::string file_bytes(const fs::path& p) {
  return read_file(p);
}

/// One fixture sequence generated once and shared by the tests that only read it.
struct Shared {
  GenerateSettings settings;
  GenerateResult result;
  fs::path dir;
};

GenerateSettings fixture_settings(const fs::path& dir) {
  GenerateSettings s = generate_preset("fixture");
  s.out_dir = dir;
  s.frames = 2;
  s.seed = 42;
  return s;
}

const Shared& shared() {
  static const Shared* instance = [] {
    auto* sh = new Shared;
    sh->dir = temp_dir("shared");
    sh->settings = fixture_settings(sh->dir);
    sh->result = generate_sequence(sh->settings);
    std::atexit([] { fs::remove_all(temp_dir("shared")); });
    return sh;
  }();
  return *instance;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Generated sequences: consistency between image and scan

TEST(Generate, LidarRangesAgreeWithRenderedDepth) {
  // The most important test: LiDAR points projected with the ground-truth calibration into
  // the rendered depth map agree with it, so image and scan share one geometry and convention.
  // Each raw point is taken to the world with the LiDAR pose at its own firing time and into
  // the camera at the image time: with the vehicle moving, this checks the timing as well.
  const Shared& sh = shared();
  const auto dataset = open_dataset(sh.dir);
  ASSERT_EQ(dataset->size(), sh.settings.frames);
  const scenes::Scene scene = scenes::load_scene(scenes::resolve_scene_path(sh.settings.scene));
  const SequenceGenerator gen(sh.settings);
  std::size_t tested = 0, agree = 0, projected = 0, inst_tested = 0, inst_agree = 0;
  for (std::size_t k = 0; k < dataset->size(); ++k) {
    const Frame frame = dataset->load(k);
    ASSERT_FALSE(frame.depth.empty());
    ASSERT_EQ(frame.cloud.range_true.size(), frame.cloud.size());
    const SE3 T_cam_world = gen.T_world_cam(k).inverse();
    const double sweep_start = scene.trajectory.start_time() + k * sh.settings.frame_interval_s;
    for (std::size_t i = 0; i < frame.cloud.size(); ++i) {
      const LidarPoint& p = frame.cloud.points[i];
      const Vec3 measured(p.x, p.y, p.z);
      const Vec3 exact = measured * (frame.cloud.range_true[i] / measured.norm());
      const SE3 T_world_lidar =
          scene.trajectory.pose_at(sweep_start + frame.cloud.time[i]) * gen.T_vehicle_lidar();
      const Vec3 p_cam = T_cam_world * (T_world_lidar * exact);
      Eigen::Vector2d uv;
      if (!frame.camera.project(p_cam, uv, 0.5) || !frame.camera.in_image(uv.x(), uv.y())) continue;
      ++projected;
      const double rendered = planar_depth_at(frame.depth, uv.x(), uv.y());
      if (rendered <= 0) continue;  // on a depth edge
      ++tested;
      const double z = (p_cam + frame.camera.offset).z();
      if (std::abs(rendered - z) < 0.01) ++agree;
      // Instance masks agree with the per-point labels away from edges.
      const int x = static_cast<int>(std::lround(uv.x())),
                y = static_cast<int>(std::lround(uv.y()));
      ++inst_tested;
      if (frame.instance_mask.at<std::uint16_t>(y, x) == frame.cloud.instance[i] &&
          frame.semantic_mask.at<std::uint16_t>(y, x) == frame.cloud.label[i])
        ++inst_agree;
    }
  }
  std::printf("projected %zu, away from edges %zu, depth within 1 cm %zu, masks agree %zu\n",
              projected, tested, agree, inst_agree);
  ASSERT_GT(projected, 1000u);
  EXPECT_GT(tested, projected / 4) << "too few points away from depth edges to be a test";
  EXPECT_GE(static_cast<double>(agree), 0.99 * tested) << agree << " of " << tested;
  EXPECT_GE(static_cast<double>(inst_agree), 0.99 * inst_tested)
      << inst_agree << " of " << inst_tested;
}

TEST(Generate, ImageTimeIsWhenTheLidarFacesForward) {
  const Shared& sh = shared();
  const SequenceGenerator gen(sh.settings);
  const GeneratedFrame f = gen.frame(1, 2);
  EXPECT_NEAR(f.image_time_s, gen.image_time(1), 1e-9);
  EXPECT_NEAR(f.image_time_s - f.sweep_start_s, 0.05, 1e-9);  // half a 10 Hz revolution
  // Points straight ahead (small |azimuth|) fire near the image time.
  for (std::size_t i = 0; i < f.cloud.size(); ++i) {
    const LidarPoint& p = f.cloud.points[i];
    if (p.x > 0 && std::abs(std::atan2(p.y, p.x)) < 0.02) {
      EXPECT_NEAR(f.cloud.time[i], 0.05, 0.004);  // laser azimuth offsets: up to 10 deg
    }
  }
}

TEST(Generate, CoreReadersOpenTheSequenceLikeKitti) {
  const Shared& sh = shared();
  const auto dataset = open_dataset(sh.dir);
  EXPECT_EQ(dataset->layout(), DatasetLayout::kOdometry);
  ASSERT_EQ(dataset->size(), 2u);
  EXPECT_EQ(dataset->frame_id(1), "000001");
  const Frame f = dataset->load(0);
  const CameraModel expect = camera_preset("fixture");
  EXPECT_EQ(f.image.cols, expect.width);
  EXPECT_EQ(f.image.rows, expect.height);
  EXPECT_EQ(f.image.type(), CV_8UC3);
  EXPECT_NEAR(f.camera.fx, expect.fx, 1e-6);
  EXPECT_NEAR(f.camera.cx, expect.cx, 1e-6);
  EXPECT_LT((f.T_cam_lidar.matrix() - sh.result.T_cam_lidar.matrix()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_EQ(f.normals.type(), CV_32FC3);
  EXPECT_EQ(f.instance_mask.type(), CV_16U);
  EXPECT_EQ(f.semantic_mask.type(), CV_16U);
  EXPECT_TRUE(f.cloud.has_labels());
  EXPECT_GT(f.cloud.size(), 1000u);
  // Normals read back through core face the camera and are unit length.
  const cv::Vec3f n = f.normals.at<cv::Vec3f>(f.image.rows - 3, f.image.cols / 2);  // road
  EXPECT_NEAR(n[0] * n[0] + n[1] * n[1] + n[2] * n[2], 1.0f, 1e-4);
  EXPECT_LT(n[1], -0.9f);  // the road's normal points up: -y in the camera frame
  // Our EXR reader and core's agree.
  const cv::Mat mine = kitti::read_exr(sh.dir / "normals_2" / "000000.exr");
  EXPECT_EQ(cv::norm(mine, f.normals, cv::NORM_INF), 0.0);
  // What `calibench inspect` prints (summarize_dataset), against the files: every frame loads,
  // at the fixture camera's size, with labels, simulator ground truth and the times of
  // times.txt; the points it counts in the image are those the ground-truth calibration
  // projects into it, and they land on rendered surfaces (depth > 0), not on the sky.
  const DatasetSummary summary = summarize_dataset(*dataset);
  EXPECT_TRUE(summary.has_images);
  EXPECT_EQ(summary.n_failed, 0u);
  EXPECT_TRUE(summary.warnings.empty());
  ASSERT_EQ(summary.frames.size(), 2u);
  const std::vector<double> times = kitti::read_times(sh.dir / "times.txt");
  ASSERT_EQ(times.size(), 2u);
  for (std::size_t k = 0; k < summary.frames.size(); ++k) {
    const FrameSummary& fk = summary.frames[k];
    const Frame frame = dataset->load(k);
    EXPECT_TRUE(fk.error.empty()) << fk.error;
    EXPECT_EQ(fk.width, expect.width);
    EXPECT_EQ(fk.height, expect.height);
    EXPECT_TRUE(fk.has_labels);
    EXPECT_TRUE(fk.has_ground_truth);
    EXPECT_NEAR(fk.timestamp, times[k], 1e-12);
    EXPECT_EQ(fk.n_points, frame.cloud.size());
    std::size_t in_image = 0, on_surface = 0;
    for (const LidarPoint& p : frame.cloud.points) {
      const Vec3 pc = frame.T_cam_lidar * Vec3(p.x, p.y, p.z);
      Eigen::Vector2d uv;
      if (!frame.camera.project(pc, uv) || !frame.camera.in_image(uv.x(), uv.y())) continue;
      ++in_image;
      const int x = std::clamp(static_cast<int>(std::lround(uv.x())), 0, expect.width - 1);
      const int y = std::clamp(static_cast<int>(std::lround(uv.y())), 0, expect.height - 1);
      on_surface += frame.depth.at<float>(y, x) > 0.f;
    }
    EXPECT_EQ(fk.n_in_image, in_image);
    EXPECT_GT(in_image, frame.cloud.size() / 20);  // the camera sees part of the 360 sweep
    EXPECT_GE(static_cast<double>(on_surface), 0.95 * static_cast<double>(in_image));
  }
  // The fixture is small enough to commit.
  std::uintmax_t bytes = 0;
  for (const auto& e : fs::recursive_directory_iterator(sh.dir))
    if (e.is_regular_file()) bytes += e.file_size();
  EXPECT_LT(bytes, 5u * 1024 * 1024 * 2 / 3) << "two frames; a three-frame fixture stays < 5 MB";
}

// ---------------------------------------------------------------------------------------------
// Determinism, regeneration, resume

TEST(Generate, SameSeedSameFilesAndRegenerateFrameK) {
  const Shared& sh = shared();
  GenerateSettings s = sh.settings;
  s.out_dir = temp_dir("again");
  s.threads = 1;  // the shared run used all cores: files must not depend on it
  generate_sequence(s);
  for (const auto& e : fs::recursive_directory_iterator(sh.dir)) {
    if (!e.is_regular_file() || e.path().filename() == "manifest.json") continue;
    const fs::path rel = fs::relative(e.path(), sh.dir);
    ASSERT_TRUE(fs::exists(s.out_dir / rel)) << rel;
    EXPECT_TRUE(file_bytes(e.path()) == file_bytes(s.out_dir / rel)) << rel;
  }
  fs::remove_all(s.out_dir);
  // Frame 1 alone, from the manifest.
  const fs::path one = temp_dir("regenerated");
  regenerate_frame_to(sh.dir, 1, one);
  int compared = 0;
  for (const auto& e : fs::recursive_directory_iterator(one)) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), one);
    EXPECT_TRUE(file_bytes(e.path()) == file_bytes(sh.dir / rel)) << rel;
    ++compared;
  }
  EXPECT_EQ(compared, 7);
  // A different seed changes the images and scans.
  s.out_dir = temp_dir("other_seed");
  s.seed = 43;
  s.frames = 1;
  generate_sequence(s);
  EXPECT_FALSE(file_bytes(s.out_dir / "image_2/000000.png") ==
               file_bytes(sh.dir / "image_2/000000.png"));
  fs::remove_all(s.out_dir);
  fs::remove_all(one);
}

TEST(Generate, ResumeContinuesAndExistingFolderNeedsAFlag) {
  const Shared& sh = shared();
  GenerateSettings s = sh.settings;
  s.out_dir = temp_dir("resume");
  fs::create_directories(s.out_dir);
  fs::copy(sh.dir, s.out_dir, fs::copy_options::recursive);
  // As a killed run leaves it: frame 1 incomplete, no metadata.
  fs::remove(s.out_dir / "velodyne" / "000001.bin");
  fs::remove(s.out_dir / "times.txt");
  try {
    generate_sequence(s);
    FAIL() << "an existing folder without --resume or --force must be refused";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("--resume"), std::string::npos) << e.what();
  }
  s.resume = true;
  const GenerateResult r = generate_sequence(s);
  EXPECT_EQ(r.frames_resumed, 1u);
  EXPECT_EQ(r.frames_written, 1u);
  EXPECT_TRUE(file_bytes(s.out_dir / "velodyne/000001.bin") ==
              file_bytes(sh.dir / "velodyne/000001.bin"));
  EXPECT_TRUE(fs::exists(s.out_dir / "times.txt"));
  // Resuming with other settings is refused, naming the setting.
  s.seed = 7;
  try {
    generate_sequence(s);
    FAIL() << "resume with a different seed must be refused";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("seed"), std::string::npos) << e.what();
  }
  // --force starts over.
  s.resume = false;
  s.force = true;
  s.frames = 1;
  const GenerateResult forced = generate_sequence(s);
  EXPECT_EQ(forced.frames_written, 1u);
  EXPECT_FALSE(fs::exists(s.out_dir / "velodyne/000001.bin"));
  fs::remove_all(s.out_dir);
}

TEST(Generate, PerSequenceExtrinsicVariationStaysInItsRange) {
  GenerateSettings s = generate_preset("fixture");
  s.extrinsic_rotation_deg = 5.0;
  s.extrinsic_translation_m = 0.2;
  s.frames = 1;
  s.seed = 3;
  const SequenceGenerator a(s);
  const SE3 base = scenes::SensorRig::default_T_cam_lidar();
  const SE3 delta = a.T_cam_lidar() * base.inverse();
  const Vec3 e = euler_from_rotation(delta.linear()) * 180.0 / M_PI;
  EXPECT_GT(rotation_angle(delta.linear()), 1e-4);
  EXPECT_LE(e.cwiseAbs().maxCoeff(), 5.0 + 1e-9);
  EXPECT_LE(delta.translation().cwiseAbs().maxCoeff(), 0.2 + 1e-9);
  s.seed = 4;
  const SequenceGenerator b(s);
  EXPECT_GT(rotation_distance(a.T_cam_lidar().linear(), b.T_cam_lidar().linear()), 1e-4);
}

TEST(Generate, PerFrameSceneVariationChangesTheStreetReproducibly) {
  GenerateSettings s = generate_preset("fixture");
  s.scene_variation = SceneVariation::kPerFrame;
  s.frames = 2;
  s.seed = 11;
  s.lidar_firings = 300;
  const SequenceGenerator gen(s);
  const GeneratedFrame a = gen.frame(0, 1), b = gen.frame(1, 1);
  // Different streets (and suns): the instance layouts differ, not just the noise.
  EXPECT_GT(cv::countNonZero(a.render.instance != b.render.instance), a.image.total() / 10);
  // Frame 1 again, from a fresh generator: identical.
  const SequenceGenerator again(s);
  const GeneratedFrame b2 = again.frame(1, 2);
  EXPECT_EQ(cv::norm(b.image, b2.image, cv::NORM_INF), 0.0);
  EXPECT_EQ(b.cloud.size(), b2.cloud.size());
}

// ---------------------------------------------------------------------------------------------
// Bad input

TEST(Generate, InvalidCameraSpecificationsGiveClearErrors) {
  EXPECT_THROW(parse_camera_spec("kitti-p9"), ConfigError);
  EXPECT_THROW(parse_camera_spec("100,50,0,100,50,25"), ConfigError);  // fx = 0
  EXPECT_THROW(parse_camera_spec("100,50,100,100,50"), ConfigError);   // 5 values
  EXPECT_THROW(parse_camera_spec("100,fifty,100,100,50,25"), ConfigError);
  try {
    parse_camera_spec("kitti-p9");
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("kitti-p2"), std::string::npos) << e.what();
  }
  const CameraModel c = parse_camera_spec("640,480,500,500,319.5,239.5");
  EXPECT_EQ(c.width, 640);
  EXPECT_DOUBLE_EQ(c.cx, 319.5);
  EXPECT_EQ(parse_camera_spec("kitti").width, 1242);

  GenerateSettings s = generate_preset("fixture");
  s.camera = "nonsense";
  s.out_dir = temp_dir("bad_camera");
  EXPECT_THROW(generate_sequence(s), ConfigError);
  EXPECT_FALSE(fs::exists(s.out_dir)) << "bad settings must not create the output folder";
  EXPECT_THROW(generate_preset("huge"), ConfigError);
  s = generate_preset("fixture");
  s.frames = 0;
  EXPECT_THROW(s.validate(), ConfigError);
}

TEST(Settings, JsonRoundTripAndUnknownKeys) {
  GenerateSettings s = generate_preset("fixture");
  s.render.gamma = 1.8;
  s.lidar_sim.range_noise_sigma_m = 0.03;
  s.scene_variation = SceneVariation::kPerFrame;
  const nlohmann::json j = settings_to_json(s);
  const GenerateSettings back = settings_from_json(j, "test");
  EXPECT_EQ(settings_to_json(back), j);
  nlohmann::json bad = j;
  bad["render"]["gama"] = 2.0;
  EXPECT_THROW(settings_from_json(bad, "test"), ConfigError);
  bad = j;
  bad["render"]["gamma"] = "two";
  EXPECT_THROW(settings_from_json(bad, "test"), ConfigError);
}

