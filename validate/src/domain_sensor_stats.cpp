// Per-sensor domain statistics: of one LiDAR scan (rings, intensity, range, ray drops) and of
// one camera image (grey level, gradients, edges, noise, colour).
#include "calibench/validate/domain_stats.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"

namespace calibench::validate {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return kNaN;
  const std::size_t k = std::min(
      v.size() - 1, static_cast<std::size_t>(std::floor(q * static_cast<double>(v.size()))));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

}  // namespace

// --- LiDAR -----------------------------------------------------------------------------------

LidarStats lidar_stats(const PointCloud& cloud, const DomainStatsSettings& s) {
  s.validate();
  LidarStats r;
  const int rings = static_cast<int>(s.ring_elevations_deg.size());
  r.intensity = Histogram(0.0, 1.0, static_cast<std::size_t>(s.intensity_bins));
  r.range = Histogram(0.0, s.range_max_m, static_cast<std::size_t>(s.range_bins));
  r.returns_per_ring = Histogram(0.0, rings, static_cast<std::size_t>(rings));
  r.drops_azimuth = Histogram(-180.0, 180.0, static_cast<std::size_t>(s.azimuth_bins));
  r.drops_elevation = Histogram(0.0, rings, static_cast<std::size_t>(rings));
  r.points = cloud.size();
  if (cloud.empty()) return r;

  const std::vector<int> ring = assign_rings(cloud, s.ring_elevations_deg);
  std::vector<double> range(cloud.size());
  double isum = 0;
  std::size_t zeros = 0;
  // Returns per (ring, azimuth cell), for the ray-drop pattern.
  std::vector<double> cell(static_cast<std::size_t>(rings * s.azimuth_bins), 0.0);
  const double cell_deg = 360.0 / s.azimuth_bins;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const LidarPoint& p = cloud.points[i];
    isum += p.intensity;
    if (p.intensity < s.zero_intensity) ++zeros;
    r.intensity.add(p.intensity);
    range[i] = std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z);
    r.range.add(range[i]);
    r.returns_per_ring.add(ring[i] + 0.5);
    const double az = std::atan2(p.y, p.x) * 180.0 / M_PI;
    const int a =
        std::clamp(static_cast<int>(std::floor((az + 180.0) / cell_deg)), 0, s.azimuth_bins - 1);
    cell[static_cast<std::size_t>(ring[i] * s.azimuth_bins + a)] += 1.0;
  }
  const double n = static_cast<double>(cloud.size());
  r.intensity_mean = isum / n;
  r.zero_intensity_share = static_cast<double>(zeros) / n;
  r.range_median_m = quantile(range, 0.5);
  r.range_p95_m = quantile(range, 0.95);
  r.return_share = n / (rings * s.firings_per_revolution);
  // A cell expects firings / azimuth_bins firings per ring; what is missing was dropped (no
  // return: sky, absorption, out of range). Rings assigned by elevation can overfill a cell
  // (a beam's points seen slightly off its nominal angle); no cell counts below zero drops.
  const double expected = s.firings_per_revolution / s.azimuth_bins;
  int covered = 0;
  for (int a = 0; a < s.azimuth_bins; ++a) {
    double sum = 0;
    for (int g = 0; g < rings; ++g) sum += cell[static_cast<std::size_t>(g * s.azimuth_bins + a)];
    covered += sum > 0;
  }
  r.azimuth_coverage = static_cast<double>(covered) / s.azimuth_bins;
  for (int g = 0; g < rings; ++g)
    for (int a = 0; a < s.azimuth_bins; ++a) {
      const double drops =
          std::max(0.0, expected - cell[static_cast<std::size_t>(g * s.azimuth_bins + a)]);
      r.drops_azimuth.counts[static_cast<std::size_t>(a)] += drops;
      r.drops_elevation.counts[static_cast<std::size_t>(g)] += drops;
    }
  return r;
}

// --- Image -----------------------------------------------------------------------------------

cv::Mat to_grey(const cv::Mat& image) {
  if (image.type() == CV_8UC1) return image;
  if (image.type() != CV_8UC3)
    throw Error(fmt::format("domain statistics: expected an 8-bit BGR or grey image, got type {}",
                            image.type()));
  cv::Mat grey;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  return grey;
}

double immerkaer_noise_sigma(const cv::Mat& grey) {
  if (grey.rows < 3 || grey.cols < 3) return kNaN;
  const cv::Mat k = (cv::Mat_<double>(3, 3) << 1, -2, 1, -2, 4, -2, 1, -2, 1);
  cv::Mat g, f;
  grey.convertTo(g, CV_64F);
  cv::filter2D(g, f, CV_64F, k);
  const cv::Mat inner = cv::abs(f(cv::Rect(1, 1, grey.cols - 2, grey.rows - 2)));
  const double sum = cv::sum(inner)[0];
  return std::sqrt(M_PI / 2.0) * sum / (6.0 * (grey.cols - 2) * (grey.rows - 2));
}

double laplacian_variance(const cv::Mat& grey) {
  cv::Mat lap;
  cv::Laplacian(grey, lap, CV_64F, 1);
  cv::Scalar mean, stddev;
  cv::meanStdDev(lap, mean, stddev);
  return stddev[0] * stddev[0];
}

ImageStats image_stats(const cv::Mat& image, const DomainStatsSettings& s) {
  s.validate();
  ImageStats r;
  const cv::Mat grey = to_grey(image);
  cv::Scalar mean, stddev;
  cv::meanStdDev(grey, mean, stddev);
  r.grey_mean = mean[0];
  r.grey_std = stddev[0];
  cv::Mat gx, gy;
  cv::Sobel(grey, gx, CV_64F, 1, 0, 3, 1.0 / 8.0);
  cv::Sobel(grey, gy, CV_64F, 0, 1, 3, 1.0 / 8.0);
  r.gradient_energy = cv::mean(gx.mul(gx) + gy.mul(gy))[0];
  r.laplacian_var = laplacian_variance(grey);
  cv::Mat edges;
  cv::Canny(grey, edges, s.canny_low, s.canny_high);
  const double npx = static_cast<double>(grey.total());
  r.edge_density = cv::countNonZero(edges) / npx;
  r.noise_sigma = immerkaer_noise_sigma(grey);

  r.grey = Histogram(0.0, 256.0, 256);
  const auto cb = static_cast<std::size_t>(s.colour_bins);
  r.blue = Histogram(0.0, 256.0, cb);
  r.green = Histogram(0.0, 256.0, cb);
  r.red = Histogram(0.0, 256.0, cb);
  std::size_t saturated = 0, black = 0;
  for (int y = 0; y < grey.rows; ++y) {
    const std::uint8_t* g = grey.ptr<std::uint8_t>(y);
    for (int x = 0; x < grey.cols; ++x) r.grey.counts[g[x]] += 1.0;
  }
  if (image.channels() == 3) {
    const double w = 256.0 / s.colour_bins;
    for (int y = 0; y < image.rows; ++y) {
      const cv::Vec3b* p = image.ptr<cv::Vec3b>(y);
      for (int x = 0; x < image.cols; ++x) {
        const cv::Vec3b c = p[x];
        r.blue.counts[static_cast<std::size_t>(c[0] / w)] += 1.0;
        r.green.counts[static_cast<std::size_t>(c[1] / w)] += 1.0;
        r.red.counts[static_cast<std::size_t>(c[2] / w)] += 1.0;
        if (c[0] == 255 || c[1] == 255 || c[2] == 255) ++saturated;
        if (c[0] == 0 && c[1] == 0 && c[2] == 0) ++black;
      }
    }
  } else {
    for (int y = 0; y < grey.rows; ++y) {
      const std::uint8_t* g = grey.ptr<std::uint8_t>(y);
      for (int x = 0; x < grey.cols; ++x) {
        saturated += g[x] == 255;
        black += g[x] == 0;
      }
    }
    r.blue = r.green = r.red = Histogram();
  }
  r.saturation_share = static_cast<double>(saturated) / npx;
  r.black_share = static_cast<double>(black) / npx;
  return r;
}

}  // namespace calibench::validate
