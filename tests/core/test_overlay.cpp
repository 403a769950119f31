// The overlay of LiDAR points on a real KITTI image, coloured by depth.
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/overlay.hpp"
#include "kitti_fixtures.hpp"

namespace calibench {
namespace {

// ---------------------------------------------------------------------------------------------
// Overlay

TEST(Overlay, DrawsPointsColouredByDepth) {
  const auto dataset = open_dataset(kObject);
  const Frame frame = dataset->load(find_frame(*dataset, "000008"));
  OverlaySettings settings;
  settings.point_radius_px = 1;
  const OverlayResult result = draw_overlay(frame, frame.T_cam_lidar, settings);
  ASSERT_EQ(result.image.size(), frame.image.size());
  EXPECT_GE(result.n_drawn, 17000u);
  const Frame pristine = dataset->load(find_frame(*dataset, "000008"));
  EXPECT_EQ(cv::norm(frame.image, pristine.image, cv::NORM_INF), 0.0);  // input untouched
  cv::Mat diff;
  cv::absdiff(result.image, frame.image, diff);
  cv::Mat changed;
  cv::cvtColor(diff, changed, cv::COLOR_BGR2GRAY);
  EXPECT_GT(cv::countNonZero(changed), 10000);

  // Near points are drawn red-ish and far points blue-ish (turbo colormap).
  const cv::Vec3b near = depth_color(settings.near_m, settings);
  const cv::Vec3b far = depth_color(settings.far_m, settings);
  EXPECT_GT(near[2], near[0]);
  EXPECT_GT(far[0], far[2]);

  // A decalibrated overlay puts fewer points into the image than the ground truth.
  const SE3 off = make_transform(Vec3(0.0, 0.35, 0.0), Vec3::Zero()) * frame.T_cam_lidar;
  EXPECT_LT(draw_overlay(frame, off, settings).n_drawn, result.n_drawn);
}

}  // namespace
}  // namespace calibench
