// Camera model and point projection.
#include <cmath>

#include <gtest/gtest.h>

#include "calibench/core/camera.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/projection.hpp"

using namespace calibench;

TEST(Camera, ProjectsHandComputedPoints) {
  CameraModel cam;
  cam.width = 640;
  cam.height = 480;
  cam.fx = 500;
  cam.fy = 400;
  cam.cx = 320;
  cam.cy = 240;
  Eigen::Vector2d uv;
  ASSERT_TRUE(cam.project(Eigen::Vector3d(1.0, -0.5, 10.0), uv));
  EXPECT_DOUBLE_EQ(uv.x(), 320 + 500 * 0.1);
  EXPECT_DOUBLE_EQ(uv.y(), 240 - 400 * 0.05);
  EXPECT_FALSE(cam.project(Eigen::Vector3d(0, 0, -1.0), uv));
}

TEST(Camera, KittiP2OffsetIsTheBaseline) {
  const CameraModel cam = camera_preset("kitti-p2");
  // b = K^-1 * p4: about 6 cm for camera 2.
  EXPECT_NEAR(cam.offset.x(), (44.85728 - 609.5593 * 0.002745884) / 721.5377, 1e-12);
  EXPECT_NEAR(cam.offset.z(), 0.002745884, 1e-15);
  EXPECT_TRUE(cam.P().isApprox((Eigen::Matrix<double, 3, 4>() << 721.5377, 0, 609.5593, 44.85728, 0,
                                721.5377, 172.854, 0.2163791, 0, 0, 1, 0.002745884)
                                   .finished(),
                               1e-12));
  // x = P * [X; 1], computed by hand for X = (2, 1, 20).
  const Eigen::Vector3d X(2, 1, 20);
  const Eigen::Vector3d h = cam.P() * X.homogeneous();
  Eigen::Vector2d uv;
  ASSERT_TRUE(cam.project(X, uv));
  EXPECT_NEAR(uv.x(), h.x() / h.z(), 1e-9);
  EXPECT_NEAR(uv.y(), h.y() / h.z(), 1e-9);
}

TEST(Camera, DistortionRoundTrip) {
  CameraModel cam = camera_preset("kitti-p0");
  cam.distortion = {-0.37, 0.20, 0.0011, -0.0004, -0.07};  // KITTI's unrectified cam-2 values
  for (double x = -0.6; x <= 0.6; x += 0.1) {
    for (double y = -0.2; y <= 0.2; y += 0.05) {
      double xd, yd, xu, yu;
      cam.distort(x, y, xd, yd);
      cam.undistort(xd, yd, xu, yu, 50);
      EXPECT_NEAR(xu, x, 1e-8);
      EXPECT_NEAR(yu, y, 1e-8);
    }
  }
  // A ray through a pixel projects back to that pixel.
  const Eigen::Vector3d d = cam.ray_direction(100.5, 30.25);
  Eigen::Vector2d uv;
  ASSERT_TRUE(cam.project(Eigen::Vector3d(7.0 * d), uv));
  EXPECT_NEAR(uv.x(), 100.5, 1e-6);
  EXPECT_NEAR(uv.y(), 30.25, 1e-6);
}

TEST(Camera, ValidateRejectsBadModels) {
  CameraModel cam = camera_preset("kitti-p2");
  cam.fx = -1;
  EXPECT_THROW(cam.validate(), ConfigError);
  EXPECT_THROW(camera_preset("nope"), ConfigError);
}

TEST(Projection, CountsAndZBuffer) {
  CameraModel cam;
  cam.width = 100;
  cam.height = 50;
  cam.fx = cam.fy = 50;
  cam.cx = 49.5;
  cam.cy = 24.5;
  PointCloud cloud;
  // Camera frame = LiDAR frame (identity) for clarity.
  cloud.points = {{0, 0, 10, 0.5f},    // centre pixel
                  {0, 0, 5, 0.9f},     // same pixel, nearer: wins
                  {0, 0, -3, 0.1f},    // behind
                  {100, 0, 10, 0.1f},  // outside
                  {1, 0.5, 10, 0.2f}};
  const Projection p = project_points(cloud, cam, SE3::Identity());
  EXPECT_EQ(p.n_total, 5u);
  EXPECT_EQ(p.uv.size(), 3u);
  EXPECT_EQ(p.n_behind, 1u);
  EXPECT_EQ(p.n_outside, 1u);
  const SparseImages img = rasterize(p, cloud, cam.width, cam.height);
  EXPECT_EQ(img.n_pixels, 2u);
  const int u = static_cast<int>(std::lround(49.5)), v = static_cast<int>(std::lround(24.5));
  EXPECT_FLOAT_EQ(img.depth.at<float>(v, u), 5.0f);
  EXPECT_FLOAT_EQ(img.inverse_depth.at<float>(v, u), 0.2f);
  EXPECT_FLOAT_EQ(img.intensity.at<float>(v, u), 0.9f);
  EXPECT_FLOAT_EQ(img.depth.at<float>(static_cast<int>(std::lround(24.5 + 2.5)),
                                      static_cast<int>(std::lround(54.5))),
                  10.0f);
}

TEST(Projection, FollowsTheExtrinsic) {
  const CameraModel cam = camera_preset("kitti-p0");
  // LiDAR x forward, y left, z up; camera z forward, x right, y down.
  Eigen::Matrix3d R;
  R << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  const SE3 T = make_transform(R, Vec3(0, 0, 0));
  PointCloud cloud;
  cloud.points = {{20.0f, 0.0f, 0.0f, 0.3f}, {-20.0f, 0.0f, 0.0f, 0.3f}};
  const Projection p = project_points(cloud, cam, T);
  ASSERT_EQ(p.uv.size(), 1u);
  EXPECT_NEAR(p.uv[0].x(), cam.cx, 1e-4);
  EXPECT_NEAR(p.uv[0].y(), cam.cy, 1e-4);
  EXPECT_NEAR(p.depth[0], 20.0, 1e-5);
  EXPECT_EQ(p.n_behind, 1u);
}
