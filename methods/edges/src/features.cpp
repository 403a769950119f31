// The two edge maps of Levinson & Thrun (RSS 2013): depth discontinuities along each LiDAR
// ring (their eq. 1) and the image's inverse distance transform (their eq. 3).
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "calibench/edges/edges.hpp"
#include "calibench/methods/rolling_sweep.hpp"

namespace calibench::edges {

namespace {

constexpr double kDeg = M_PI / 180.0;

double angle_gap(double a, double b) {
  double d = std::abs(a - b);
  return d > M_PI ? 2 * M_PI - d : d;
}

}  // namespace

std::vector<EdgePoint> lidar_edge_points(const PointCloud& cloud, const EdgeSettings& s) {
  const std::size_t n = cloud.size();
  std::vector<double> range(n), azimuth(n), elevation(n);
  for (std::size_t i = 0; i < n; ++i) {
    const LidarPoint& p = cloud.points[i];
    const double xy = std::hypot(p.x, p.y);
    range[i] = std::hypot(xy, static_cast<double>(p.z));
    azimuth[i] = std::atan2(p.y, p.x);
    elevation[i] = std::atan2(p.z, xy);
  }
  const double max_az = s.max_azimuth_gap_deg * kDeg, max_el = s.max_elevation_gap_deg * kDeg;
  // Stored neighbours i, i + 1 are ring neighbours when close in azimuth and elevation.
  auto neighbours = [&](std::size_t i, std::size_t j) {
    return range[i] > 0 && range[j] > 0 && angle_gap(azimuth[i], azimuth[j]) <= max_az &&
           std::abs(elevation[i] - elevation[j]) <= max_el;
  };
  std::vector<EdgePoint> out;
  for (std::size_t i = 0; i < n; ++i) {
    if (range[i] < s.min_range_m || range[i] > s.max_range_m) continue;
    // L&T eq. 1: the point is an edge when a ring neighbour lies further away (it is the
    // foreground side of the discontinuity, the side that outlines an object in the image).
    const double before = i > 0 && neighbours(i - 1, i) ? range[i - 1] - range[i] : 0.0;
    const double after = i + 1 < n && neighbours(i, i + 1) ? range[i + 1] - range[i] : 0.0;
    const LidarPoint& p = cloud.points[i];
    const Vec3 xyz(p.x, p.y, p.z);
    if (!s.edge_between_rays) {
      const double step = std::max(before, after);
      if (step >= s.min_discontinuity_m)
        out.push_back({xyz, std::pow(step, s.discontinuity_gamma), methods::sweep_time_offset(xyz, s.sweep_period_s)});
      continue;
    }
    // The outline lies between this ray and the further neighbour's: the edge point goes
    // halfway between the two, at this (the foreground) range. A thin object (both
    // neighbours further) has an outline on each side.
    for (const auto& [step, j] : {std::pair{before, i - 1}, std::pair{after, i + 1}}) {
      if (step < s.min_discontinuity_m) continue;
      const LidarPoint& q = cloud.points[j];
      const Vec3 mid = (xyz / range[i] + Vec3(q.x, q.y, q.z) / range[j]).normalized();
      out.push_back({mid * range[i], std::pow(step, s.discontinuity_gamma),
                     methods::sweep_time_offset(mid, s.sweep_period_s)});
    }
  }
  return out;
}

cv::Mat image_edges(const cv::Mat& image, const EdgeSettings& s) {
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else
    grey = image;
  grey.convertTo(grey, CV_64F, 1.0 / 255.0);
  if (s.image_blur_px > 0) cv::GaussianBlur(grey, grey, cv::Size(0, 0), s.image_blur_px);
  cv::Mat gx, gy, mag;
  cv::Sobel(grey, gx, CV_64F, 1, 0, 3);
  cv::Sobel(grey, gy, CV_64F, 0, 1, 3);
  cv::magnitude(gx, gy, mag);
  // Scale by a high percentile rather than the maximum, so that one saturated pixel does not
  // flatten every other edge.
  std::vector<double> values(mag.begin<double>(), mag.end<double>());
  if (values.empty()) return mag;
  const auto k = static_cast<std::size_t>(0.995 * static_cast<double>(values.size() - 1));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  const double scale = values[k];
  cv::Mat out = cv::Mat::zeros(mag.size(), CV_64F);
  if (!(scale > 1e-9)) return out;
  // Non-maximum suppression across the edge (as Canny's), then saturation at edge_saturation:
  // a thin line of (nearly) equal height on every clear edge. With L&T's raw magnitudes the
  // spread of a strong edge outweighs a weaker edge under it (the max in eq. 3), and points
  // sitting on a low-contrast outline are pulled to the nearest high-contrast one.
  for (int r = 1; r + 1 < mag.rows; ++r)
    for (int c = 1; c + 1 < mag.cols; ++c) {
      const double m = mag.at<double>(r, c);
      if (m <= 0) continue;
      const double ax = std::abs(gx.at<double>(r, c)), ay = std::abs(gy.at<double>(r, c));
      int dr = 0, dc = 0;
      if (ay <= 0.4142 * ax) {
        dc = 1;
      } else if (ax <= 0.4142 * ay) {
        dr = 1;
      } else {
        dr = 1;
        dc = (gx.at<double>(r, c) > 0) == (gy.at<double>(r, c) > 0) ? 1 : -1;
      }
      if (m < mag.at<double>(r + dr, c + dc) || m < mag.at<double>(r - dr, c - dc)) continue;
      out.at<double>(r, c) = std::min(m / (scale * s.edge_saturation), 1.0);
    }
  return out;
}

cv::Mat inverse_distance_transform(const cv::Mat& edges, double alpha, double gamma) {
  CV_Assert(edges.type() == CV_64F);
  cv::Mat spread = edges.clone();
  const int rows = spread.rows, cols = spread.cols;
  // max over pixels of E gamma^(|dx| + |dy|): a max-convolution, separable in x and y, each a
  // forward and a backward pass.
  for (int r = 0; r < rows; ++r) {
    double* g = spread.ptr<double>(r);
    for (int c = 1; c < cols; ++c) g[c] = std::max(g[c], gamma * g[c - 1]);
    for (int c = cols - 2; c >= 0; --c) g[c] = std::max(g[c], gamma * g[c + 1]);
  }
  for (int r = 1; r < rows; ++r) {
    const double* up = spread.ptr<double>(r - 1);
    double* g = spread.ptr<double>(r);
    for (int c = 0; c < cols; ++c) g[c] = std::max(g[c], gamma * up[c]);
  }
  for (int r = rows - 2; r >= 0; --r) {
    const double* down = spread.ptr<double>(r + 1);
    double* g = spread.ptr<double>(r);
    for (int c = 0; c < cols; ++c) g[c] = std::max(g[c], gamma * down[c]);
  }
  return alpha * edges + (1.0 - alpha) * spread;
}

}  // namespace calibench::edges
