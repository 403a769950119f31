// KITTI I/O checked against the real KITTI frames in shared/data: calibration files, the share of
// each frame's points in the image, the odometry writer, and EXR images.
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/exr.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/projection.hpp"
#include "kitti_fixtures.hpp"

namespace calibench {
namespace {

void expect_same_calibration(const kitti::Calibration& a, const kitti::Calibration& b, double tol) {
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(a.P[i].isApprox(b.P[i], tol)) << "P" << i;
  EXPECT_LT((a.T_cam_lidar.matrix() - b.T_cam_lidar.matrix()).cwiseAbs().maxCoeff(), tol);
}

// ---------------------------------------------------------------------------------------------
// Calibration

TEST(KittiCalib, RawCalibrationMatchesObjectFile) {
  const kitti::Calibration raw = kitti::read_raw_calib(kRawDay);
  const kitti::Calibration obj = kitti::read_object_calib(kObject / "calib" / "000001.txt");
  EXPECT_LT((raw.P[2] - obj.P[2]).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((raw.T_cam_lidar.matrix() - obj.T_cam_lidar.matrix()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_EQ(raw.width, 1242);
  EXPECT_EQ(raw.height, 375);
  // T_cam_lidar = R_rect_00 * [R|T]: spot-check one entry by hand.
  const kitti::CalibFile velo = kitti::CalibFile::read(kRawDay / "calib_velo_to_cam.txt");
  const kitti::CalibFile cam = kitti::CalibFile::read(kRawDay / "calib_cam_to_cam.txt");
  const Eigen::Vector3d t(velo.get("T", 3)[0], velo.get("T", 3)[1], velo.get("T", 3)[2]);
  const Eigen::Vector3d expected = cam.get_3x3("R_rect_00") * t;
  EXPECT_LT((raw.T_cam_lidar.translation() - expected).norm(), 1e-12);
  // The raw files' non-numeric `calib_time` lines are kept, not treated as errors.
  EXPECT_TRUE(cam.has("calib_time"));
}

TEST(KittiCalib, CalibFileKeepsLineNumbers) {
  const kitti::CalibFile f = kitti::CalibFile::read(kObject / "calib" / "000001.txt");
  ASSERT_GE(f.entries.size(), 6u);
  EXPECT_EQ(f.entries[0].first, "P0");
  EXPECT_EQ(f.entries[0].second.line, 1);
  EXPECT_EQ(f.entries[4].first, "R0_rect");
  EXPECT_EQ(f.entries[4].second.line, 5);
  EXPECT_DOUBLE_EQ(f.get("P2", 12)[0], 721.5377);
}

TEST(KittiCalib, WrongNumberOfValuesNamesFileLineAndKey) {
  TempDir tmp;
  const std::string text = read_file(kObject / "calib" / "000001.txt");
  // Drop the last value of the P2 line (line 3).
  std::string bad;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("P2:", 0) == 0) line = line.substr(0, line.rfind(' '));
    bad += line + "\n";
  }
  const fs::path path = tmp.path() / "calib.txt";
  write_file_atomic(path, bad);
  expect_data_error([&] { kitti::read_object_calib(path); },
                    {path.string() + ":3", "'P2'", "has 11 values, expected 12"});

  write_file_atomic(path, "P0: 1 2 3 x 5 6 7 8 9 10 11 12\n");
  expect_data_error([&] { kitti::CalibFile::read(path).get_3x4("P0"); },
                    {path.string() + ":1", "'P0'", "value 4 ('x') is not a number"});

  write_file_atomic(path, "P0: 1 0 0 0 0 1 0 0 0 0 1 0\n");
  expect_data_error([&] { kitti::read_odometry_calib(path); },
                    {path.string(), "'P1'", "missing (expected a line with 12 values)"});

  write_file_atomic(path, "P0 1 2 3\n");
  expect_data_error([&] { kitti::CalibFile::read(path); },
                    {path.string() + ":1", "expected 'KEY: value value ...'"});

  expect_data_error([&] { kitti::read_raw_calib(tmp.path()); },
                    {(tmp.path() / "calib_cam_to_cam.txt").string(), "file not found"});
}

// ---------------------------------------------------------------------------------------------
// Real frames: share of points in the image

TEST(KittiObject, Frame000001ProjectsFifteenToTwentyPercent) {
  const auto dataset = open_dataset(kObject);
  EXPECT_EQ(dataset->layout(), DatasetLayout::kObject);
  EXPECT_EQ(dataset->size(), 3u);
  const Frame frame = dataset->load(find_frame(*dataset, "000001"));
  EXPECT_EQ(frame.cloud.size(), 120268u);
  EXPECT_EQ(frame.image.cols, 1242);
  EXPECT_EQ(frame.image.rows, 375);
  EXPECT_EQ(frame.image.type(), CV_8UC3);
  EXPECT_EQ(frame.camera.width, 1242);
  EXPECT_EQ(frame.camera.height, 375);
  const Projection p = project_points(frame.cloud, frame.camera, frame.T_cam_lidar);
  EXPECT_GE(p.fraction_in_image(), 0.15);
  EXPECT_LE(p.fraction_in_image(), 0.20);
  EXPECT_EQ(p.n_total, p.uv.size() + p.n_behind + p.n_outside);
  EXPECT_TRUE(dataset->warnings().empty());
}

TEST(KittiObject, Frame000008CroppedScanProjectsAtLeast99Percent) {
  const auto dataset = open_dataset(kObject);
  LoadOptions lidar_only;
  lidar_only.image = false;
  const Frame frame = dataset->load(find_frame(*dataset, "000008"), lidar_only);
  EXPECT_EQ(frame.cloud.size(), 17238u);
  EXPECT_TRUE(frame.image.empty());
  // Without decoding the image, the camera still gets its size (from the PNG header).
  EXPECT_EQ(frame.camera.width, 1242);
  EXPECT_EQ(frame.camera.height, 375);
  const Projection p = project_points(frame.cloud, frame.camera, frame.T_cam_lidar);
  EXPECT_GE(p.fraction_in_image(), 0.99);
}

// ---------------------------------------------------------------------------------------------
// Writer

TEST(OdometryWriter, RoundTripIsBitExact) {
  TempDir tmp;
  const auto object = open_dataset(kObject);
  const Frame a = object->load(find_frame(*object, "000001"));
  const Frame b = object->load(find_frame(*object, "000008"));
  kitti::Calibration calib = kitti::read_object_calib(kObject / "calib" / "000001.txt");
  const fs::path seq = tmp.path() / "sequences" / "07";
  OdometryWriter writer(seq, calib);
  writer.write_frame(0, a.image, a.cloud);
  writer.write_frame(1, b.image, b.cloud);
  const std::vector<double> times{0.0, 0.103781867};
  const std::vector<SE3> poses{SE3::Identity(),
                               make_transform(Vec3(0.01, -0.02, 0.3), Vec3(1.5, -0.25, 0.125))};
  writer.write_metadata(times, poses);

  EXPECT_EQ(read_file(seq / "velodyne" / "000000.bin"),
            read_file(kObject / "velodyne" / "000001.bin"));
  const auto dataset = open_dataset(seq);
  ASSERT_EQ(dataset->layout(), DatasetLayout::kOdometry);
  ASSERT_EQ(dataset->size(), 2u);
  EXPECT_EQ(dataset->frame_id(1), "000001");
  const Frame a2 = dataset->load(0);
  const Frame b2 = dataset->load(1);
  ASSERT_EQ(a2.cloud.size(), a.cloud.size());
  EXPECT_EQ(std::memcmp(a2.cloud.points.data(), a.cloud.points.data(),
                        a.cloud.size() * sizeof(LidarPoint)),
            0);
  ASSERT_EQ(b2.cloud.size(), b.cloud.size());
  EXPECT_EQ(std::memcmp(b2.cloud.points.data(), b.cloud.points.data(),
                        b.cloud.size() * sizeof(LidarPoint)),
            0);
  EXPECT_EQ(cv::norm(a2.image, a.image, cv::NORM_INF), 0.0);  // PNG is lossless
  EXPECT_TRUE(a2.camera.P().isApprox(a.camera.P(), 1e-12));
  EXPECT_LT((a2.T_cam_lidar.matrix() - a.T_cam_lidar.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  expect_same_calibration(kitti::read_odometry_calib(seq / "calib.txt"), calib, 1e-12);
  EXPECT_DOUBLE_EQ(b2.timestamp, 0.103781867);
  const std::vector<SE3> poses2 = kitti::read_poses(seq / "poses.txt");
  ASSERT_EQ(poses2.size(), 2u);
  EXPECT_LT((poses2[1].matrix() - poses[1].matrix()).cwiseAbs().maxCoeff(), 1e-12);
  // The ego velocity from the poses and times, in each frame's camera frame; none for the
  // object layout, which has no poses.
  EXPECT_FALSE(a.velocity_cam.has_value());
  const Vec3 v_world = poses[1].translation() / 0.103781867;
  ASSERT_TRUE(a2.velocity_cam.has_value() && b2.velocity_cam.has_value());
  EXPECT_LT((*a2.velocity_cam - v_world).norm(), 1e-9);
  EXPECT_LT((*b2.velocity_cam - poses[1].linear().transpose() * v_world).norm(), 1e-9);
  // A poses.txt that does not match the scans gives no velocity, and a warning naming it.
  kitti::write_poses(seq / "poses.txt", {SE3::Identity()});
  const auto short_poses = open_dataset(seq);
  EXPECT_FALSE(short_poses->load(1).velocity_cam.has_value());
  bool warned = false;
  for (const DatasetWarning& w : short_poses->warnings())
    warned = warned || w.file.find("poses.txt") != std::string::npos;
  EXPECT_TRUE(warned);
  writer.write_metadata(times, poses);

  // KITTI's number format: "P0: 7.215377000000e+02 0.000000000000e+00 ...".
  const std::string text = read_file(seq / "calib.txt");
  EXPECT_EQ(text.rfind("P0: 7.215377000000e+02 0.000000000000e+00 6.095593000000e+02", 0), 0u);
  EXPECT_NE(text.find("\nTr: "), std::string::npos);
  // Opening the parent of a single sequence finds it too.
  EXPECT_EQ(open_dataset(tmp.path())->root(), fs::weakly_canonical(seq));
}

TEST(OdometryWriter, SyntheticGroundTruthRoundTrip) {
  TempDir tmp;
  kitti::Calibration calib;
  for (int i = 0; i < 4; ++i) calib.P[i] = camera_preset("fixture").P();
  calib.T_cam_lidar = make_transform(Vec3(-1.2, 0.01, -1.2), Vec3(0.0, -0.08, -0.27));
  const CameraModel camera = calib.camera2(310, 94);
  PointCloud cloud;
  for (int i = 0; i < 50; ++i) {
    cloud.points.push_back({10.0f + i, 0.1f * i, -1.0f, 0.5f});
    cloud.label.push_back(static_cast<std::uint16_t>(i % 7));
    cloud.instance.push_back(static_cast<std::uint32_t>(70000 + i));
    cloud.range_true.push_back(10.0f + i);
    cloud.time.push_back(0.002f * i);
  }
  Frame gt;
  gt.depth = cv::Mat(camera.height, camera.width, CV_32F);
  cv::randu(gt.depth, 1.0, 80.0);
  gt.normals = cv::Mat(camera.height, camera.width, CV_32FC3, cv::Scalar(0.0, -1.0, 0.25));
  gt.instance_mask = cv::Mat(camera.height, camera.width, CV_16U, cv::Scalar(40000));
  gt.semantic_mask = cv::Mat(camera.height, camera.width, CV_16U, cv::Scalar(7));
  gt.semantic_mask(cv::Rect(3, 4, 20, 10)).setTo(65535);
  const cv::Mat image(camera.height, camera.width, CV_8UC3, cv::Scalar(10, 20, 30));

  OdometryWriter writer(tmp.path(), calib);
  writer.write_frame(0, image, cloud);
  writer.write_ground_truth(0, gt);
  writer.write_metadata({0.0}, {});
  EXPECT_FALSE(fs::exists(tmp.path() / "poses.txt"));

  const auto dataset = open_dataset(tmp.path());
  const Frame f = dataset->load(0);
  EXPECT_EQ(f.cloud.label, cloud.label);
  EXPECT_EQ(f.cloud.instance, cloud.instance);
  EXPECT_EQ(f.cloud.range_true, cloud.range_true);
  EXPECT_EQ(f.cloud.time, cloud.time);
  ASSERT_EQ(f.depth.type(), CV_32F);
  EXPECT_EQ(cv::norm(f.depth, gt.depth, cv::NORM_INF), 0.0);
  ASSERT_EQ(f.normals.type(), CV_32FC3);
  EXPECT_EQ(cv::norm(f.normals, gt.normals, cv::NORM_INF), 0.0);
  EXPECT_EQ(f.normals.at<cv::Vec3f>(5, 5)[1], -1.0f);  // channel order kept
  EXPECT_EQ(cv::norm(f.instance_mask, gt.instance_mask, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(f.semantic_mask, gt.semantic_mask, cv::NORM_INF), 0.0);

  LoadOptions no_extras;
  no_extras.ground_truth_extras = false;
  EXPECT_TRUE(dataset->load(0, no_extras).depth.empty());

  // Side files must match the image and the scan.
  write_image_atomic(tmp.path() / "semantic_2" / "000000.png",
                     cv::Mat(10, 10, CV_16U, cv::Scalar(1)));
  expect_data_error([&] { dataset->load(0); }, {(tmp.path() / "semantic_2" / "000000.png").string(),
                                                "is 10x10 but the image is 310x94"});
  fs::remove(tmp.path() / "semantic_2" / "000000.png");
  PointCloud fewer = cloud.select({0, 1, 2});
  kitti::write_velodyne_labels(tmp.path() / "velodyne_labels" / "000000.bin", fewer);
  expect_data_error([&] { dataset->load(0); },
                    {(tmp.path() / "velodyne_labels" / "000000.bin").string(),
                     "has 3 label records for a scan of 50 points"});
}

TEST(KittiExr, MatchesOpenCvChannelOrderAndRejectsGarbage) {
  TempDir tmp;
  cv::Mat depth(7, 9, CV_32F);
  cv::randu(depth, 0.5, 90.0);
  cv::Mat normals(7, 9, CV_32FC3);
  cv::randu(normals, -1.0, 1.0);
  kitti::write_exr(tmp.path() / "d.exr", depth);
  kitti::write_exr(tmp.path() / "n.exr", normals);
  EXPECT_EQ(cv::norm(kitti::read_exr(tmp.path() / "d.exr"), depth, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(kitti::read_exr(tmp.path() / "n.exr"), normals, cv::NORM_INF), 0.0);

  // OpenCV's own codec (off by default in Debian's build; switched on for this process) must
  // see the same channels, in both directions.
  ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 1);
  const cv::Mat n_cv = cv::imread((tmp.path() / "n.exr").string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(n_cv.empty()) << "OpenCV without OpenEXR support";
  EXPECT_EQ(cv::norm(n_cv, normals, cv::NORM_INF), 0.0);
  const cv::Mat d_cv = cv::imread((tmp.path() / "d.exr").string(), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(cv::norm(d_cv, depth, cv::NORM_INF), 0.0);
  ASSERT_TRUE(cv::imwrite((tmp.path() / "cv.exr").string(), normals));
  EXPECT_EQ(cv::norm(kitti::read_exr(tmp.path() / "cv.exr"), normals, cv::NORM_INF), 0.0);

  write_file_atomic(tmp.path() / "bad.exr", std::string("not an exr"));
  expect_data_error([&] { kitti::read_exr(tmp.path() / "bad.exr"); },
                    {(tmp.path() / "bad.exr").string(), "cannot read OpenEXR image"});
}

TEST(KittiExr, EveryCompressionOfTheOneWriterReadsBackBitForBit) {
  TempDir tmp;
  cv::Mat depth(37, 41, CV_32F);  // odd sizes: partial ZIP (16-line) and PIZ (32-line) blocks
  cv::randu(depth, 0.5, 90.0);
  depth.at<float>(3, 4) = std::numeric_limits<float>::infinity();
  cv::Mat normals(37, 41, CV_32FC3);
  cv::randu(normals, -1.0, 1.0);
  for (const kitti::ExrCompression c : {kitti::ExrCompression::kNone, kitti::ExrCompression::kZip,
                                        kitti::ExrCompression::kPiz, kitti::ExrCompression::kRle}) {
    EXPECT_EQ(kitti::parse_exr_compression(kitti::to_string(c)), c);
    for (const cv::Mat* m : {&depth, &normals}) {
      const fs::path file = tmp.path() / ("x-" + kitti::to_string(c) + ".exr");
      write_file_atomic(file, kitti::encode_exr(*m, c));
      const cv::Mat back = kitti::read_exr(file);
      ASSERT_EQ(back.type(), m->type()) << kitti::to_string(c);
      EXPECT_EQ(std::memcmp(back.data, m->data, m->total() * m->elemSize()), 0)
          << kitti::to_string(c);
    }
  }
  // write_exr is ZIP through the same encoder.
  kitti::write_exr(tmp.path() / "w.exr", depth);
  EXPECT_EQ(read_file(tmp.path() / "w.exr"), kitti::encode_exr(depth, kitti::ExrCompression::kZip));
  EXPECT_THROW(kitti::parse_exr_compression("zstd"), ConfigError);
  EXPECT_THROW(kitti::encode_exr(cv::Mat(4, 4, CV_8U, cv::Scalar(0))), Error);
}

}  // namespace
}  // namespace calibench
