// Datasets on copies of the real KITTI frames: bad input named by file, record and field, each
// layout detected and opened lazily, and the dataset summary.
#include <cmath>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/projection.hpp"
#include "kitti_fixtures.hpp"

namespace calibench {
namespace {

/// Copies a (read-only) shared file to a writable place.
void copy_shared(const fs::path& from, const fs::path& to) {
  write_file_atomic(to, read_file(from));
}

/// An object-layout copy of the shared frames given, without the training/ level.
void make_object_copy(const fs::path& dir, const std::vector<std::string>& ids) {
  for (const std::string& id : ids) {
    copy_shared(kObject / "calib" / (id + ".txt"), dir / "calib" / (id + ".txt"));
    copy_shared(kObject / "velodyne" / (id + ".bin"), dir / "velodyne" / (id + ".bin"));
    copy_shared(kObject / "image_2" / (id + ".png"), dir / "image_2" / (id + ".png"));
  }
}

// ---------------------------------------------------------------------------------------------
// Bad input

TEST(KittiBadInput, ScanSizeNotMultipleOf16) {
  TempDir tmp;
  const fs::path path = tmp.path() / "000000.bin";
  std::string bytes = read_file(kObject / "velodyne" / "000008.bin");
  bytes.resize(bytes.size() - 5);
  write_file_atomic(path, bytes);
  expect_data_error([&] { kitti::read_velodyne_bin(path); },
                    {path.string(), "size 275803 bytes is not a multiple of 16"});
  expect_data_error([&] { kitti::read_velodyne_bin(tmp.path() / "nope.bin"); },
                    {(tmp.path() / "nope.bin").string(), "file not found"});
}

TEST(KittiBadInput, NaNAndInfPointsNameTheRecord) {
  TempDir tmp;
  PointCloud cloud = kitti::read_velodyne_bin(kObject / "velodyne" / "000008.bin");
  std::vector<LidarPoint> pts = cloud.points;
  pts[1234].y = std::numeric_limits<float>::quiet_NaN();
  pts[5000].x = std::numeric_limits<float>::infinity();
  const fs::path path = tmp.path() / "bad.bin";
  write_file_atomic(path, pts.data(), pts.size() * sizeof(LidarPoint));
  expect_data_error([&] { kitti::read_velodyne_bin(path); },
                    {path.string(), "record 1234 (byte offset 19744) has a NaN or Inf value",
                     "2 of 17238 records are non-finite"});
  pts[1234].y = 0.0f;
  write_file_atomic(path, pts.data(), pts.size() * sizeof(LidarPoint));
  expect_data_error([&] { kitti::read_velodyne_bin(path); },
                    {path.string(), "record 5000", "x=inf"});
  // The writer refuses them too.
  PointCloud bad;
  bad.points = pts;
  EXPECT_THROW(kitti::write_velodyne_bin(tmp.path() / "out.bin", bad), Error);
}

TEST(KittiBadInput, MissingOrUnreadableImage) {
  TempDir tmp;
  make_object_copy(tmp.path(), {"000008"});
  const fs::path image = tmp.path() / "image_2" / "000008.png";
  fs::remove(image);
  const auto dataset = open_dataset(tmp.path());
  expect_data_error([&] { dataset->load(0); }, {image.string(), "image not found"});
  LoadOptions lidar_only;
  lidar_only.image = false;
  expect_data_error([&] { dataset->load(0, lidar_only); }, {image.string(), "image not found"});
  write_file_atomic(image, std::string("this is not a png file at all"));
  expect_data_error([&] { dataset->load(0); },
                    {image.string(), "cannot decode image (corrupt or not an image format)"});
  expect_data_error([&] { dataset->load(0, lidar_only); }, {image.string(), "cannot decode image"});
}

TEST(KittiBadInput, BadCalibrationInsideDatasetNamesTheFile) {
  TempDir tmp;
  make_object_copy(tmp.path(), {"000002"});
  const fs::path calib = tmp.path() / "calib" / "000002.txt";
  std::string text = read_file(calib);
  text.replace(text.find("Tr_velo_to_cam:"), 15, "Tr_velo_to_cam: 1 2");
  write_file_atomic(calib, text);
  const auto dataset = open_dataset(tmp.path());
  expect_data_error([&] { dataset->load(0); },
                    {calib.string() + ":6", "'Tr_velo_to_cam'", "has 14 values, expected 12"});
}

TEST(KittiBadInput, UnknownLayout) {
  TempDir tmp;
  fs::create_directories(tmp.path() / "velodyne");  // a scan folder alone is no layout
  expect_data_error([&] { open_dataset(tmp.path()); },
                    {tmp.path().string(), "unknown dataset layout", "odometry", "raw", "object"});
  expect_data_error([&] { open_dataset(tmp.path() / "missing"); },
                    {(tmp.path() / "missing").string(), "no such dataset directory"});
  // A raw day folder with calibration but without drives says so.
  expect_data_error([&] { open_dataset(kRawDay); }, {"no *_sync drive"});
}

TEST(KittiBadInput, ImageSizeDisagreeingWithCalibrationWarns) {
  TempDir tmp;
  make_object_copy(tmp.path(), {"000008"});
  const fs::path image = tmp.path() / "image_2" / "000008.png";
  cv::Mat small;
  cv::resize(cv::imread(image.string()), small, cv::Size(621, 188));
  write_image_atomic(image, small);
  const auto dataset = open_dataset(tmp.path());
  EXPECT_TRUE(dataset->warnings().empty());
  const Frame frame = dataset->load(0);
  EXPECT_EQ(frame.camera.width, 621);  // the camera takes the image's real size
  EXPECT_EQ(frame.camera.height, 188);
  const auto warnings = dataset->warnings();
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0].file, image.string());
  EXPECT_NE(warnings[0].message.find("image is 621x188"), std::string::npos);
  EXPECT_NE(warnings[0].message.find("principal point at (609.6, 172.9)"), std::string::npos)
      << warnings[0].message;
  dataset->load(0);
  EXPECT_EQ(dataset->warnings().size(), 1u);  // reported once per file
}

// ---------------------------------------------------------------------------------------------
// Layout detection

/// A raw day folder with one drive holding frame 000001 of the object samples.
fs::path make_raw_tree(const fs::path& root) {
  const fs::path day = root / "2011_09_26";
  for (const char* f : {"calib_cam_to_cam.txt", "calib_velo_to_cam.txt", "calib_imu_to_velo.txt"})
    copy_shared(kRawDay / f, day / f);
  const fs::path drive = day / "2011_09_26_drive_0001_sync";
  for (const char* stem : {"0000000000", "0000000001"}) {
    copy_shared(kObject / "velodyne" / "000001.bin",
                drive / "velodyne_points" / "data" / (stem + std::string(".bin")));
    copy_shared(kObject / "image_2" / "000001.png",
                drive / "image_02" / "data" / (stem + std::string(".png")));
  }
  write_file_atomic(drive / "image_02" / "timestamps.txt",
                    std::string("2011-09-26 13:02:25.964389445\n2011-09-26 13:02:26.068000000\n"));
  return day;
}

TEST(KittiLayouts, AutoDetectsEachLayout) {
  TempDir tmp;
  const auto object = open_dataset(kObject);
  const Frame reference = object->load(find_frame(*object, "000001"));

  // Object: the shared folder (no training/ level) and a training/ split.
  EXPECT_EQ(object->layout(), DatasetLayout::kObject);
  EXPECT_EQ(object->label, "kitti-object");
  make_object_copy(tmp.path() / "obj" / "training", {"000001"});
  const auto split = open_dataset(tmp.path() / "obj");
  EXPECT_EQ(split->layout(), DatasetLayout::kObject);
  EXPECT_EQ(split->root().filename(), "training");

  // Odometry: sequences/NN/ with calib.txt, velodyne/, image_2/, times.txt.
  const fs::path seq = tmp.path() / "odom" / "sequences" / "00";
  copy_shared(kObject / "velodyne" / "000001.bin", seq / "velodyne" / "000000.bin");
  copy_shared(kObject / "image_2" / "000001.png", seq / "image_2" / "000000.png");
  kitti::Calibration calib = kitti::read_object_calib(kObject / "calib" / "000001.txt");
  kitti::write_odometry_calib(seq / "calib.txt", calib);
  kitti::write_times(seq / "times.txt", {0.0});
  const auto odom = open_dataset(seq);
  EXPECT_EQ(odom->layout(), DatasetLayout::kOdometry);
  EXPECT_EQ(odom->label, "sequences/00");
  EXPECT_EQ(open_dataset(tmp.path() / "odom")->layout(), DatasetLayout::kOdometry);

  // Raw: the day folder and the drive folder.
  const fs::path day = make_raw_tree(tmp.path() / "raw");
  const auto raw_day = open_dataset(day);
  EXPECT_EQ(raw_day->layout(), DatasetLayout::kRaw);
  EXPECT_EQ(raw_day->size(), 2u);
  const auto raw = open_dataset(day / "2011_09_26_drive_0001_sync");
  EXPECT_EQ(raw->layout(), DatasetLayout::kRaw);
  EXPECT_EQ(raw->frame_id(1), "0000000001");
  EXPECT_TRUE(raw->warnings().empty());

  // All four give frame 000001 the same scan, camera and ground truth.
  for (const Dataset* d : {split.get(), odom.get(), raw.get()}) {
    const Frame f = d->load(0);
    EXPECT_EQ(f.cloud.size(), reference.cloud.size()) << to_string(d->layout());
    EXPECT_TRUE(f.camera.P().isApprox(reference.camera.P(), 1e-9)) << to_string(d->layout());
    EXPECT_LT((f.T_cam_lidar.matrix() - reference.T_cam_lidar.matrix()).cwiseAbs().maxCoeff(), 1e-6)
        << to_string(d->layout());
    EXPECT_EQ(f.camera.width, 1242);
  }
  EXPECT_NEAR(raw->load(1).timestamp, 13 * 3600 + 2 * 60 + 26.068, 1e-9);

  // Raw: an image of another size than S_rect_02 is a warning naming both.
  const fs::path image =
      day / "2011_09_26_drive_0001_sync" / "image_02" / "data" / "0000000000.png";
  cv::Mat big;
  cv::resize(cv::imread(image.string()), big, cv::Size(1240, 376));
  write_image_atomic(image, big);
  EXPECT_EQ(raw->load(0).camera.width, 1240);
  ASSERT_EQ(raw->warnings().size(), 1u);
  EXPECT_NE(raw->warnings()[0].message.find("image is 1240x376 but the calibration"),
            std::string::npos);
  EXPECT_NE(raw->warnings()[0].message.find("S_rect_02) gives 1242x375"), std::string::npos);
}

TEST(KittiLayouts, OpeningIsLazy) {
  TempDir tmp;
  // 4,500 frames of which only the listing exists: opening reads no scan.
  const fs::path seq = tmp.path() / "seq";
  kitti::Calibration calib = kitti::read_object_calib(kObject / "calib" / "000001.txt");
  kitti::write_odometry_calib(seq / "calib.txt", calib);
  fs::create_directories(seq / "velodyne");
  for (int i = 0; i < 4500; ++i)
    std::ofstream(seq / "velodyne" / (OdometryWriter::frame_name(i) + ".bin"));
  // One image, so that the sequence is not LiDAR-only and the missing ones are errors.
  write_image_atomic(seq / "image_2" / "000000.png", cv::Mat(2, 2, CV_8UC3, cv::Scalar::all(0)));
  const auto d = open_dataset(seq);
  EXPECT_EQ(d->size(), 4500u);
  EXPECT_EQ(d->frame_id(4499), "004499");
  expect_data_error([&] { d->load(10); },
                    {(seq / "image_2" / "000010.png").string(), "image not found"});
  EXPECT_THROW(d->load(4500), Error);
}

TEST(DatasetSummary, SamplesFramesAndRecordsFailures) {
  TempDir tmp;
  make_object_copy(tmp.path(), {"000001", "000002", "000008"});
  fs::remove(tmp.path() / "image_2" / "000002.png");
  const auto dataset = open_dataset(tmp.path());
  DatasetSummarySettings settings;
  std::vector<std::size_t> seen;
  const DatasetSummary all = summarize_dataset(
      *dataset, settings,
      [&](std::size_t done, std::size_t, const std::string&) { seen.push_back(done); });
  EXPECT_EQ(all.layout, DatasetLayout::kObject);
  ASSERT_EQ(all.frames.size(), 3u);
  EXPECT_EQ(seen.back(), 3u);
  EXPECT_EQ(all.n_failed, 1u);
  EXPECT_NE(all.frames[1].error.find("000002.png: image not found"), std::string::npos);
  EXPECT_EQ(all.frames[0].n_points, 120268u);
  EXPECT_NEAR(all.mean_points, (120268.0 + 17238.0) / 2.0, 1e-9);
  EXPECT_GT(all.frames[2].fraction_in_image, 0.99);
  EXPECT_NEAR(all.mean_fraction_in_image,
              (all.frames[0].fraction_in_image + all.frames[2].fraction_in_image) / 2.0, 1e-12);

  settings.max_frames = 2;  // first and last
  const DatasetSummary two = summarize_dataset(*dataset, settings);
  ASSERT_EQ(two.frames.size(), 2u);
  EXPECT_EQ(two.frames[0].id, "000001");
  EXPECT_EQ(two.frames[1].id, "000008");
  EXPECT_EQ(two.n_failed, 0u);
}

}  // namespace
}  // namespace calibench
