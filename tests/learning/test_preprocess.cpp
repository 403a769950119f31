// Tests of the learning layer's quaternions (against Eigen) and preprocessing: the network
// camera, the LiDAR image, the official LCCNet pipeline, RGB shape, normalisation and jitter.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/projection.hpp"
#include "calibench/learning/learning.hpp"
#include "learning_fixtures.hpp"
#include "synthetic_scene.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::learning;

TEST(Quaternion, AngleAndMatrixAgreeWithEigen) {
  const Mat3 Ra = rotation_from_euler(0.1, -0.2, 0.3);
  const Mat3 Rb = rotation_from_euler(-0.05, 0.1, 0.25);
  torch::Tensor ta, qa, tb, qb;
  se3_to_correction(make_transform(Ra, Vec3(1, 2, 3)), ta, qa);
  se3_to_correction(make_transform(Rb, Vec3(0, 0, 0)), tb, qb);
  const double angle = quaternion_angle(qa.view({1, 4}), qb.view({1, 4})).item<double>();
  EXPECT_NEAR(angle, rotation_distance(Ra, Rb), 1e-5);  // epsilon-smoothed norm
  // Sign of q does not matter.
  EXPECT_NEAR(quaternion_angle(qa.view({1, 4}), -qb.view({1, 4})).item<double>(), angle, 1e-12);
  EXPECT_NEAR(quaternion_angle(qa.view({1, 4}), qa.view({1, 4})).item<double>(), 0.0, 1e-12);
  const auto R = quaternion_to_matrix(qa.view({1, 4}))[0];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(R[i][j].item<double>(), Ra(i, j), 1e-12);
  const SE3 back = correction_to_se3(ta, qa);
  EXPECT_LT(rotation_distance(back.rotation(), Ra), 1e-9);
  EXPECT_NEAR((back.translation() - Vec3(1, 2, 3)).norm(), 0.0, 1e-12);
  // Hamilton product matches Eigen's.
  const Eigen::Quaterniond ea(Ra), eb(Rb), eab = ea * eb;
  const auto prod = quaternion_multiply(
      torch::tensor({ea.w(), ea.x(), ea.y(), ea.z()}, torch::kDouble).view({1, 4}),
      torch::tensor({eb.w(), eb.x(), eb.y(), eb.z()}, torch::kDouble).view({1, 4}));
  EXPECT_NEAR(prod[0][0].item<double>(), eab.w(), 1e-12);
  EXPECT_NEAR(prod[0][3].item<double>(), eab.z(), 1e-12);
}

TEST(Preprocess, NetworkCameraMatchesCropPadResize) {
  const CameraModel cam = camera_preset("kitti-p2");  // 1242 x 375: padded to 1280 x 384
  PreprocessSettings s;                               // to 512 x 256
  const CameraModel net = network_camera(cam, s);
  EXPECT_EQ(net.width, 512);
  EXPECT_EQ(net.height, 256);
  const Eigen::Vector3d p(1.5, -0.4, 12.0);
  Eigen::Vector2d uv, uv_net;
  ASSERT_TRUE(cam.project(p, uv));
  ASSERT_TRUE(net.project(p, uv_net));
  // cv::resize maps pixel centres as u' = (u + 0.5) * s - 0.5.
  EXPECT_NEAR(uv_net.x(), (uv.x() + 0.5) * 512.0 / 1280.0 - 0.5, 1e-9);
  EXPECT_NEAR(uv_net.y(), (uv.y() + 0.5) * 256.0 / 384.0 - 0.5, 1e-9);
  // An image larger than the pad size is centre-cropped.
  CameraModel big = cam;
  big.width = 1400;
  big.cx += 60;  // (1400 - 1280) / 2 columns are cropped on the left
  const CameraModel net_big = network_camera(big, s);
  EXPECT_NEAR(net_big.cx, net.cx, 1e-9);
}

TEST(Preprocess, LidarImageHoldsNearestDepthOverScale) {
  const CameraModel cam = camera_preset("kitti-p2");
  PreprocessSettings s;
  PointCloud cloud;
  // Two points on the same camera ray, 20 m and 40 m away, and one within 3 m of the sensor.
  const SE3 T = synthetic::kitti_like_extrinsic();
  const Eigen::Vector3d d = cam.ray_direction(700.0, 200.0);
  const Eigen::Vector3d near_cam = cam.center() + 20.0 * d, far_cam = cam.center() + 40.0 * d;
  for (const Eigen::Vector3d& pc : {near_cam, far_cam}) {
    const Eigen::Vector3d pl = T.inverse() * pc;
    cloud.points.push_back(
        {static_cast<float>(pl.x()), static_cast<float>(pl.y()), static_cast<float>(pl.z()), 1.0f});
  }
  cloud.points.push_back({1.0f, 0.5f, 0.0f, 1.0f});  // within 3 m in x and y: dropped
  std::size_t n = 0;
  const auto img = prepare_lidar(cloud, cam, T, s, &n);
  ASSERT_EQ(img.sizes(), (std::vector<int64_t>{1, 256, 512}));
  EXPECT_EQ(n, 1u);  // the far point is hidden behind the near one
  const CameraModel net = network_camera(cam, s);
  Eigen::Vector2d uv;
  ASSERT_TRUE(net.project(near_cam, uv));
  const float z = static_cast<float>((near_cam + cam.offset).z());
  EXPECT_NEAR(img[0][std::lround(uv.y())][std::lround(uv.x())].item<float>(), z / 80.0f, 1e-5);
  EXPECT_NEAR(img.sum().item<float>(), z / 80.0f, 1e-5);
  EXPECT_EQ(kept_points(cloud, s).size(), 2u);
}

TEST(Preprocess, OfficialLCCNetPipelineFollowsThePublicCode) {
  // evaluate_calib.py: depth at pixel (floor u, floor v) of the full image, the last point in
  // scan order winning (no z-buffer), zero padding, then bilinear resizing; the image
  // normalised before it is padded with zeros.
  CameraModel cam;
  cam.width = 30;
  cam.height = 15;
  cam.fx = cam.fy = 10;
  cam.cx = 15;
  cam.cy = 8;
  PointCloud cloud;
  cloud.points = {{3.5f, 0.25f, 10.0f, 0.5f},  // u 18.5, v 8.25 -> pixel (18, 8), z 10
                  {7.0f, 0.5f, 20.0f, 0.5f},   // the same pixel, farther, later: it wins
                  {1.0f, 0.5f, 10.0f, 0.5f}};  // |x|, |y| < 3 m: dropped
  PreprocessSettings s;
  s.resize = ResizeMode::kOfficialLCCNet;
  s.pad_width = s.input_width = 40;
  s.pad_height = s.input_height = 20;
  std::size_t n = 0;
  const auto full = prepare_lidar(cloud, cam, SE3::Identity(), s, &n);
  EXPECT_EQ(n, 1u);
  EXPECT_FLOAT_EQ(full[0][8][18].item<float>(), 20.0f / 80.0f);
  EXPECT_FLOAT_EQ(full.sum().item<float>(), 20.0f / 80.0f);
  // calibench's own pipeline keeps the nearest point instead.
  PreprocessSettings ours = s;
  ours.resize = ResizeMode::kProjectIntoNetworkCamera;
  EXPECT_FLOAT_EQ(prepare_lidar(cloud, cam, SE3::Identity(), ours).max().item<float>(),
                  10.0f / 80.0f);
  // Half size: output (9, 4) samples the input at (18.5, 8.5), a quarter of each neighbour.
  s.input_width = 20;
  s.input_height = 10;
  const auto half = prepare_lidar(cloud, cam, SE3::Identity(), s);
  EXPECT_FLOAT_EQ(half[0][4][9].item<float>(), 0.25f * 20.0f / 80.0f);

  // RGB: a red image; inside it the ImageNet-normalised red, in the padding exactly zero.
  s.input_width = 40;
  s.input_height = 20;
  const cv::Mat red(cam.height, cam.width, CV_8UC3, cv::Scalar(0, 0, 255));
  const auto rgb = prepare_rgb(red, s);
  EXPECT_NEAR(rgb[0][3][3].item<float>(), (1.0 - 0.485) / 0.229, 1e-5);
  EXPECT_NEAR(rgb[1][3][3].item<float>(), (0.0 - 0.456) / 0.224, 1e-5);
  EXPECT_FLOAT_EQ(rgb[0][18][35].item<float>(), 0.0f);
  EXPECT_FLOAT_EQ(rgb[2][18][35].item<float>(), 0.0f);
  // calibench's pipeline pads with black before normalising.
  EXPECT_NEAR(prepare_rgb(red, ours)[0][18][35].item<float>(), -0.485 / 0.229, 1e-5);
}

TEST(Preprocess, RgbShapeNormalisationAndJitterDeterminism) {
  PreprocessSettings s = test_preprocess();
  cv::Mat img(375, 1242, CV_8UC3, cv::Scalar(255, 0, 0));  // pure blue (BGR)
  const auto t = prepare_rgb(img, s);
  ASSERT_EQ(t.sizes(), (std::vector<int64_t>{3, 32, 64}));
  // Top-left pixel is image: R = 0, B = 1, normalised with ImageNet statistics.
  EXPECT_NEAR(t[0][0][0].item<float>(), (0.0 - 0.485) / 0.229, 1e-4);
  EXPECT_NEAR(t[2][0][0].item<float>(), (1.0 - 0.406) / 0.225, 1e-4);
  // Bottom-right is padding (zeros before normalisation).
  EXPECT_NEAR(t[2][31][63].item<float>(), (0.0 - 0.406) / 0.225, 1e-4);
  cv::Mat noise(375, 1242, CV_8UC3);
  cv::randu(noise, 0, 255);
  Rng a(5), b(5), c(6);
  const auto ja = prepare_rgb(noise, s, &a), jb = prepare_rgb(noise, s, &b),
             jc = prepare_rgb(noise, s, &c);
  EXPECT_TRUE(torch::equal(ja, jb));
  EXPECT_FALSE(torch::equal(ja, jc));
  EXPECT_FALSE(torch::equal(ja, prepare_rgb(noise, s)));
}

