// Tests of the LiDAR-only sequence writer: a KITTI odometry sequence, with and without image size,
// and mixed sequences.
#include <gtest/gtest.h>

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/raycast/sequence.hpp"
#include "calibench/scenes/scene_file.hpp"
#include "raycast_fixtures.hpp"

namespace calibench::raycast {
namespace {

using scenes::Scene;

TEST(Sequence, WritesAKittiOdometrySequence) {
  const Scene scene = scenes::load_scene(scenes::resolve_scene_path("street"));
  const fs::path dir = temp_dir("sequence");
  LidarSequenceSettings settings;
  settings.frames = 2;
  settings.birds_eye = true;
  const LidarSequenceResult r = generate_lidar_sequence(scene, settings, dir);
  EXPECT_EQ(r.frames, 2u);
  for (const char* f :
       {"velodyne/000000.bin", "velodyne/000001.bin", "velodyne_labels/000001.bin", "calib.txt",
        "times.txt", "poses.txt", "manifest.json", "birds_eye/000000.png"})
    EXPECT_TRUE(fs::exists(dir / f)) << f;
  PointCloud cloud = kitti::read_velodyne_bin(dir / "velodyne/000001.bin");
  kitti::read_velodyne_labels(dir / "velodyne_labels/000001.bin", cloud);
  EXPECT_GT(cloud.size(), 80000u);
  EXPECT_TRUE(cloud.has_labels());
  EXPECT_EQ(cloud.size(), cloud.range_true.size());
  for (std::size_t i = 0; i < cloud.size(); i += 97) {
    const auto& p = cloud.points[i];
    const double range = std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z);
    ASSERT_NEAR(range, cloud.range_true[i], 0.15);  // 2 cm noise, beam origin at the sensor
    ASSERT_GE(cloud.time[i], 0.0f);
    ASSERT_LT(cloud.time[i], 0.1f);
  }
  const kitti::Calibration calib = kitti::read_odometry_calib(dir / "calib.txt");
  EXPECT_NEAR((calib.T_cam_lidar.matrix() - scene.rig.T_cam_lidar.matrix()).norm(), 0.0, 1e-6);
  EXPECT_EQ(kitti::read_times(dir / "times.txt").size(), 2u);
  const auto poses = kitti::read_poses(dir / "poses.txt");
  ASSERT_EQ(poses.size(), 2u);
  // 8 m/s for 0.1 s, along the camera's z (forward) axis.
  EXPECT_NEAR(poses[1].translation().z(), 0.8, 0.01);
  const cv::Mat bev = cv::imread((dir / "birds_eye/000000.png").string());
  EXPECT_EQ(bev.cols, BirdsEyeSettings{}.size_px);

  // The LiDAR-only sequence opens as a dataset: frames with an empty image, the camera of
  // calib.txt at the size it states, the scans and labels as written, the times.
  const auto dataset = open_dataset(dir);
  ASSERT_EQ(dataset->layout(), DatasetLayout::kOdometry);
  EXPECT_FALSE(dataset->has_images());
  ASSERT_EQ(dataset->size(), 2u);
  const Frame frame = dataset->load(1);
  EXPECT_TRUE(frame.image.empty());
  EXPECT_EQ(frame.camera.width, 1242);
  EXPECT_EQ(frame.camera.height, 375);
  EXPECT_TRUE(frame.camera.P().isApprox(calib.P[2], 1e-12));
  EXPECT_LT((frame.T_cam_lidar.matrix() - scene.rig.T_cam_lidar.matrix()).norm(), 1e-6);
  EXPECT_NEAR(frame.timestamp, kitti::read_times(dir / "times.txt")[1], 1e-12);
  ASSERT_EQ(frame.cloud.size(), cloud.size());
  EXPECT_EQ(std::memcmp(frame.cloud.points.data(), cloud.points.data(),
                        cloud.size() * sizeof(LidarPoint)),
            0);
  EXPECT_EQ(frame.cloud.label, cloud.label);
  EXPECT_EQ(frame.cloud.range_true, cloud.range_true);
  EXPECT_TRUE(dataset->warnings().empty());
  // What `calibench inspect` prints: every frame loads, and the forward camera sees a share
  // of the points (the HDL-64E covers 360 degrees, the camera about 80).
  const DatasetSummary summary = summarize_dataset(*dataset);
  EXPECT_FALSE(summary.has_images);
  EXPECT_EQ(summary.n_failed, 0u);
  ASSERT_EQ(summary.frames.size(), 2u);
  EXPECT_GT(summary.frames[0].fraction_in_image, 0.05);
  EXPECT_LT(summary.frames[0].fraction_in_image, 0.5);
  EXPECT_EQ(summary.frames[0].width, 1242);
  fs::remove_all(dir);
}

// A LiDAR-only sequence without a stated image size (as KITTI's velodyne-only download: P2 and
// Tr only) gets the camera at the size that centres the principal point; a sequence with some
// images is not LiDAR-only, and a missing image stays an error.
TEST(Sequence, LidarOnlyWithoutImageSizeAndMixedSequences) {
  const fs::path dir = temp_dir("lidar_only");
  kitti::Calibration calib;
  for (int i = 0; i < 4; ++i)
    calib.P[i] << 721.5377, 0, 609.5593, 44.85728 * (i == 2), 0, 721.5377, 172.854, 0, 0, 0, 1, 0;
  calib.T_cam_lidar = make_transform(Vec3(0.01, -0.02, 0.03), Vec3(0.27, -0.08, -0.06));
  PointCloud cloud;
  cloud.points = {{10.0f, 0.0f, 0.0f, 0.5f}, {0.0f, 5.0f, 1.0f, 0.25f}, {-8.0f, 1.0f, 0.0f, 1.0f}};
  {
    const OdometryWriter writer(dir / "lidar", calib);
    writer.write_frame(0, cv::Mat(), cloud);
    writer.write_frame(1, cv::Mat(), cloud);
    writer.write_metadata({0.0, 0.1}, {});
  }
  fs::remove_all(dir / "lidar" / "image_2");  // the folder may be missing as well as empty
  const auto dataset = open_dataset(dir / "lidar");
  EXPECT_FALSE(dataset->has_images());
  const Frame frame = dataset->load(0, LoadOptions{});
  EXPECT_TRUE(frame.image.empty());
  EXPECT_EQ(frame.camera.width, 1220);  // 2 * 609.5593 + 1, rounded
  EXPECT_EQ(frame.camera.height, 347);  // 2 * 172.854 + 1, rounded
  EXPECT_NEAR(frame.camera.cx, 609.5593, 1e-9);
  EXPECT_LT((frame.T_cam_lidar.matrix() - calib.T_cam_lidar.matrix()).norm(), 1e-12);
  ASSERT_EQ(frame.cloud.size(), 3u);
  EXPECT_EQ(frame.cloud.points[1].y, 5.0f);
  EXPECT_DOUBLE_EQ(dataset->load(1).timestamp, 0.1);

  {
    const OdometryWriter writer(dir / "mixed", calib);
    writer.write_frame(0, cv::Mat(40, 60, CV_8UC3, cv::Scalar(1, 2, 3)), cloud);
    writer.write_frame(1, cv::Mat(), cloud);
    writer.write_metadata({0.0, 0.1}, {});
  }
  const auto mixed = open_dataset(dir / "mixed");
  EXPECT_TRUE(mixed->has_images());
  EXPECT_EQ(mixed->load(0).image.cols, 60);
  try {
    mixed->load(1);
    ADD_FAILURE() << "a missing image in a sequence with images must throw";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("image not found"), std::string::npos) << e.what();
  }

  // A bad stated size names the file, line and key.
  write_file_atomic(dir / "lidar" / "calib.txt",
                    read_file(dir / "lidar" / "calib.txt") + "S_rect_02: 0 375\n");
  try {
    open_dataset(dir / "lidar");
    ADD_FAILURE() << "S_rect_02 of 0 must throw";
  } catch (const DataError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("calib.txt"), std::string::npos) << what;
    EXPECT_NE(what.find("S_rect_02"), std::string::npos) << what;
    EXPECT_NE(what.find(":6"), std::string::npos) << what;
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace calibench::raycast
