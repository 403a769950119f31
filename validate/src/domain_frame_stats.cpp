// Cross-modal domain statistics of one frame (projection, depth edges against image edges,
// intensity-grey mutual information), and all statistics of one frame together.
#include "calibench/validate/domain_stats.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/projection.hpp"

namespace calibench::validate {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

// --- Cross-modal -----------------------------------------------------------------------------

std::vector<std::size_t> depth_edge_points(const PointCloud& cloud, const std::vector<int>& ring,
                                           const DomainStatsSettings& s) {
  DepthEdgeSettings e;
  e.jump_m = s.depth_edge_jump_m;
  e.jump_rel = s.depth_edge_jump_rel;
  e.max_azimuth_gap_rad = 3.0 * 2.0 * M_PI / s.firings_per_revolution;
  return calibench::depth_edge_points(cloud, ring, e);
}

double mutual_information_bits(const std::vector<double>& x, const std::vector<double>& y,
                               double max_x, double max_y, int bins) {
  if (x.size() != y.size()) throw Error("mutual_information_bits: samples of different sizes");
  if (x.empty()) return kNaN;
  const auto nb = static_cast<std::size_t>(bins);
  std::vector<double> joint(nb * nb, 0.0), px(nb, 0.0), py(nb, 0.0);
  auto bin = [&](double v, double max) {
    return static_cast<std::size_t>(
        std::clamp(static_cast<long>(std::floor(v / max * bins)), 0L, static_cast<long>(bins) - 1));
  };
  for (std::size_t i = 0; i < x.size(); ++i) {
    const std::size_t a = bin(x[i], max_x), b = bin(y[i], max_y);
    joint[a * nb + b] += 1;
    px[a] += 1;
    py[b] += 1;
  }
  const double n = static_cast<double>(x.size());
  double mi = 0;
  for (std::size_t a = 0; a < nb; ++a)
    for (std::size_t b = 0; b < nb; ++b) {
      const double p = joint[a * nb + b] / n;
      if (p > 0) mi += p * std::log2(p / ((px[a] / n) * (py[b] / n)));
    }
  return mi;
}

CrossModalStats cross_modal_stats(const Frame& frame, const DomainStatsSettings& s) {
  s.validate();
  CrossModalStats r;
  if (frame.image.empty()) throw Error("cross_modal_stats: the frame has no image");
  const Projection proj = project_points(frame.cloud, frame.camera, frame.T_cam_lidar);
  r.points_in_image = proj.uv.size();
  r.in_image_share = proj.fraction_in_image();
  if (proj.uv.empty()) {
    r.depth_edge_on_image_edge = r.image_edge_base_rate = r.intensity_grey_mi_bits = kNaN;
    return r;
  }
  const cv::Mat grey = to_grey(frame.image);
  cv::Mat edges, near_edge;
  cv::Canny(grey, edges, s.canny_low, s.canny_high);
  const int k = 2 * s.edge_tolerance_px + 1;
  cv::dilate(edges, near_edge, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));

  std::vector<long> slot(frame.cloud.size(), -1);
  std::vector<double> intensity, grey_level;
  std::size_t near_count = 0;
  for (std::size_t j = 0; j < proj.uv.size(); ++j) {
    slot[proj.index[j]] = static_cast<long>(j);
    const int u = std::clamp(static_cast<int>(proj.uv[j].x()), 0, grey.cols - 1);
    const int v = std::clamp(static_cast<int>(proj.uv[j].y()), 0, grey.rows - 1);
    near_count += near_edge.at<std::uint8_t>(v, u) != 0;
    intensity.push_back(frame.cloud.points[proj.index[j]].intensity);
    grey_level.push_back(grey.at<std::uint8_t>(v, u));
  }
  r.image_edge_base_rate = static_cast<double>(near_count) / static_cast<double>(proj.uv.size());
  r.intensity_grey_mi_bits =
      mutual_information_bits(intensity, grey_level, s.mi_intensity_max, 256.0, s.mi_bins);

  const std::vector<int> ring = assign_rings(frame.cloud, s.ring_elevations_deg);
  std::size_t on = 0;
  for (std::size_t i : depth_edge_points(frame.cloud, ring, s)) {
    if (slot[i] < 0) continue;
    ++r.depth_edges;
    const Eigen::Vector2f& uv = proj.uv[static_cast<std::size_t>(slot[i])];
    const int u = std::clamp(static_cast<int>(uv.x()), 0, grey.cols - 1);
    const int v = std::clamp(static_cast<int>(uv.y()), 0, grey.rows - 1);
    on += near_edge.at<std::uint8_t>(v, u) != 0;
  }
  r.depth_edge_on_image_edge =
      r.depth_edges > 0 ? static_cast<double>(on) / static_cast<double>(r.depth_edges) : kNaN;
  return r;
}

FrameDomainStats frame_domain_stats(const Frame& frame, const DomainStatsSettings& s) {
  FrameDomainStats f;
  f.dataset = frame.dataset;
  f.id = frame.id;
  const LidarStats l = lidar_stats(frame.cloud, s);
  f.cropped = l.azimuth_coverage < s.min_azimuth_coverage;
  f.scalars["azimuth_coverage"] = l.azimuth_coverage;
  f.scalars["intensity_mean"] = l.points ? l.intensity_mean : kNaN;
  f.scalars["zero_intensity_share"] = l.points ? l.zero_intensity_share : kNaN;
  f.scalars["range_median_m"] = l.range_median_m;
  f.scalars["range_p95_m"] = l.range_p95_m;
  if (l.points) {
    f.histograms["intensity"] = l.intensity;
    f.histograms["range_m"] = l.range;
  }
  if (!f.cropped) {
    f.scalars["points"] = static_cast<double>(l.points);
    f.scalars["return_share"] = l.return_share;
  }
  if (!f.cropped && l.points) f.histograms["returns_per_ring"] = l.returns_per_ring;
  if (!f.cropped && l.drops_azimuth.total() > 0) {
    f.histograms["drops_azimuth_deg"] = l.drops_azimuth;
    f.histograms["drops_ring"] = l.drops_elevation;
  }
  if (frame.image.empty()) return f;
  f.has_image = true;
  const ImageStats im = image_stats(frame.image, s);
  f.scalars["grey_mean"] = im.grey_mean;
  f.scalars["grey_std"] = im.grey_std;
  f.scalars["gradient_energy"] = im.gradient_energy;
  f.scalars["laplacian_var"] = im.laplacian_var;
  f.scalars["edge_density"] = im.edge_density;
  f.scalars["noise_sigma"] = im.noise_sigma;
  f.scalars["saturation_share"] = im.saturation_share;
  f.scalars["black_share"] = im.black_share;
  f.histograms["grey"] = im.grey;
  if (!im.blue.counts.empty()) {
    f.histograms["blue"] = im.blue;
    f.histograms["green"] = im.green;
    f.histograms["red"] = im.red;
  }
  const CrossModalStats c = cross_modal_stats(frame, s);
  if (!f.cropped) f.scalars["in_image_share"] = c.in_image_share;
  f.scalars["depth_edge_on_image_edge"] = c.depth_edge_on_image_edge;
  f.scalars["image_edge_base_rate"] = c.image_edge_base_rate;
  f.scalars["intensity_grey_mi_bits"] = c.intensity_grey_mi_bits;
  return f;
}

}  // namespace calibench::validate
