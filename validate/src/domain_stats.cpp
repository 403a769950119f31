#include "calibench/validate/domain_stats.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/projection.hpp"
#include "calibench/core/version.hpp"

namespace calibench::validate {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void check_same_bins(const Histogram& a, const Histogram& b, const char* what) {
  if (a.bins() != b.bins() || a.lo != b.lo || a.hi != b.hi)
    throw Error(fmt::format("{}: histograms on different bins ({} on [{}, {}) vs {} on [{}, {}))",
                            what, a.bins(), a.lo, a.hi, b.bins(), b.lo, b.hi));
  if (a.total() <= 0 || b.total() <= 0) throw Error(fmt::format("{}: an empty histogram", what));
}

// |CDF_a - CDF_b| at the upper edge of each bin.
std::vector<double> cdf_differences(const Histogram& a, const Histogram& b) {
  const std::vector<double> pa = a.normalized(), pb = b.normalized();
  std::vector<double> d(pa.size());
  double ca = 0, cb = 0;
  for (std::size_t i = 0; i < pa.size(); ++i) {
    ca += pa[i];
    cb += pb[i];
    d[i] = std::abs(ca - cb);
  }
  return d;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return kNaN;
  const std::size_t k = std::min(
      v.size() - 1, static_cast<std::size_t>(std::floor(q * static_cast<double>(v.size()))));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

double histogram_mean(const Histogram& h) {
  double s = 0, n = 0;
  for (std::size_t i = 0; i < h.bins(); ++i) {
    s += h.centre(i) * h.counts[i];
    n += h.counts[i];
  }
  return n > 0 ? s / n : kNaN;
}

DatasetDomainStats::Summary summarize(const std::vector<double>& v) {
  DatasetDomainStats::Summary s;
  s.n = v.size();
  if (v.empty()) {
    s.mean = s.min = s.max = s.stddev = kNaN;
    return s;
  }
  s.mean = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  s.min = *std::min_element(v.begin(), v.end());
  s.max = *std::max_element(v.begin(), v.end());
  double ss = 0;
  for (double x : v) ss += (x - s.mean) * (x - s.mean);
  s.stddev = v.size() > 1 ? std::sqrt(ss / static_cast<double>(v.size() - 1)) : 0.0;
  return s;
}

std::vector<double> scalar_samples(const std::vector<FrameDomainStats>& frames,
                                   const std::string& name) {
  std::vector<double> v;
  for (const FrameDomainStats& f : frames) {
    const auto it = f.scalars.find(name);
    if (it != f.scalars.end() && std::isfinite(it->second)) v.push_back(it->second);
  }
  return v;
}

nlohmann::json number(double x) {
  return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json();
}

nlohmann::json to_json(const DatasetDomainStats::Summary& s) {
  return {{"mean", number(s.mean)},
          {"min", number(s.min)},
          {"max", number(s.max)},
          {"stddev", number(s.stddev)},
          {"n", s.n}};
}

nlohmann::json dataset_json(const DatasetDomainStats& d) {
  nlohmann::json j;
  j["label"] = d.label;
  j["path"] = d.path;
  j["real"] = d.real;
  nlohmann::json frames = nlohmann::json::array();
  for (const FrameDomainStats& f : d.frames) {
    nlohmann::json fj;
    fj["dataset"] = f.dataset;
    fj["id"] = f.id;
    fj["cropped_scan"] = f.cropped;
    for (const auto& [k, v] : f.scalars) fj["scalars"][k] = number(v);
    frames.push_back(fj);
  }
  j["frames"] = frames;
  for (const auto& [k, s] : d.summary) j["summary"][k] = to_json(s);
  for (const auto& [k, h] : d.pooled) j["pooled_histograms"][k] = to_json(h);
  return j;
}

void summarize_dataset_scalars(DatasetDomainStats& d) {
  d.summary.clear();
  for (const std::string& name : scalar_statistic_names()) {
    const std::vector<double> v = scalar_samples(d.frames, name);
    if (!v.empty()) d.summary[name] = summarize(v);
  }
  d.pooled.clear();
  for (const FrameDomainStats& f : d.frames)
    for (const auto& [k, h] : f.histograms) {
      auto it = d.pooled.find(k);
      if (it == d.pooled.end())
        d.pooled.emplace(k, h);
      else
        it->second += h;
    }
}

}  // namespace

// --- Histograms and distances ----------------------------------------------------------------

void Histogram::add(double value, double weight) {
  if (!std::isfinite(value) || counts.empty()) return;
  const double t = (value - lo) / bin_width();
  const long i = static_cast<long>(std::floor(t));
  const long last = static_cast<long>(counts.size()) - 1;
  counts[static_cast<std::size_t>(std::clamp(i, 0L, last))] += weight;
}

double Histogram::total() const {
  return std::accumulate(counts.begin(), counts.end(), 0.0);
}

std::vector<double> Histogram::normalized() const {
  const double t = total();
  std::vector<double> p(counts.size(), 0.0);
  if (t > 0)
    for (std::size_t i = 0; i < p.size(); ++i) p[i] = counts[i] / t;
  return p;
}

Histogram& Histogram::operator+=(const Histogram& o) {
  if (bins() != o.bins() || lo != o.lo || hi != o.hi)
    throw Error("Histogram +=: histograms on different bins");
  for (std::size_t i = 0; i < counts.size(); ++i) counts[i] += o.counts[i];
  return *this;
}

double wasserstein1(const Histogram& a, const Histogram& b) {
  check_same_bins(a, b, "wasserstein1");
  const std::vector<double> d = cdf_differences(a, b);
  return std::accumulate(d.begin(), d.end(), 0.0) * a.bin_width();
}

double ks_statistic(const Histogram& a, const Histogram& b) {
  check_same_bins(a, b, "ks_statistic");
  const std::vector<double> d = cdf_differences(a, b);
  return *std::max_element(d.begin(), d.end());
}

namespace {
// Walks the merged sorted samples; f(x_prev, x, |Fa - Fb| on [x_prev, x)).
template <typename F>
void walk_cdfs(std::vector<double>& a, std::vector<double>& b, F&& f) {
  if (a.empty() || b.empty()) throw Error("distance between samples: an empty sample");
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  std::size_t i = 0, j = 0;
  const double na = static_cast<double>(a.size()), nb = static_cast<double>(b.size());
  double prev = std::min(a.front(), b.front());
  while (i < a.size() || j < b.size()) {
    const double x = j >= b.size() || (i < a.size() && a[i] <= b[j]) ? a[i] : b[j];
    f(prev, x, std::abs(static_cast<double>(i) / na - static_cast<double>(j) / nb));
    while (i < a.size() && a[i] == x) ++i;
    while (j < b.size() && b[j] == x) ++j;
    prev = x;
  }
  f(prev, prev, std::abs(static_cast<double>(i) / na - static_cast<double>(j) / nb));
}
}  // namespace

double wasserstein1(std::vector<double> a, std::vector<double> b) {
  double w = 0;
  walk_cdfs(a, b, [&](double x0, double x1, double d) { w += (x1 - x0) * d; });
  return w;
}

double ks_statistic(std::vector<double> a, std::vector<double> b) {
  double k = 0;
  walk_cdfs(a, b, [&](double, double, double d) { k = std::max(k, d); });
  return k;
}

// --- Settings and names ----------------------------------------------------------------------

std::vector<double> hdl64e_elevations_deg() {
  // SENSORS.md: 64e_utexas.yaml vert_correction, laser ids 0-31 (upper) and 32-63 (lower).
  return {-7.158,  -6.818,  0.318,   0.658,   -6.478,  -6.138,  -8.521,  -8.180,  -5.798,  -5.458,
          -7.839,  -7.499,  -3.080,  -2.741,  -5.118,  -4.778,  -2.401,  -2.061,  -4.439,  -4.099,
          -1.722,  -1.382,  -3.759,  -3.420,  0.999,   1.339,   -1.042,  -0.702,  1.680,   2.021,
          -0.362,  -0.022,  -22.738, -22.226, -11.514, -11.002, -21.715, -21.204, -24.711, -24.276,
          -20.693, -20.183, -23.763, -23.250, -16.615, -16.106, -19.673, -19.163, -15.596, -15.087,
          -18.558, -18.144, -14.577, -14.067, -17.634, -17.125, -10.490, -9.977,  -13.557, -13.047,
          -9.464,  -8.950,  -12.536, -12.025};
}

void DomainStatsSettings::validate() const {
  auto fail = [](const std::string& field, const std::string& expected) {
    throw ConfigError(fmt::format("domain statistics settings: '{}' must be {}", field, expected));
  };
  if (intensity_bins < 2) fail("intensity_bins", ">= 2");
  if (!(range_max_m > 0)) fail("range_max_m", "> 0");
  if (range_bins < 2) fail("range_bins", ">= 2");
  if (!(zero_intensity >= 0 && zero_intensity < 1)) fail("zero_intensity", "in [0, 1)");
  if (ring_elevations_deg.empty()) fail("ring_elevations_deg", "non-empty");
  if (!(firings_per_revolution > 0)) fail("firings_per_revolution", "> 0");
  if (azimuth_bins < 1) fail("azimuth_bins", ">= 1");
  if (!(min_azimuth_coverage >= 0 && min_azimuth_coverage <= 1))
    fail("min_azimuth_coverage", "in [0, 1]");
  if (!(canny_low >= 0 && canny_low <= canny_high)) fail("canny_low/high", "0 <= low <= high");
  if (colour_bins < 2 || colour_bins > 256) fail("colour_bins", "in [2, 256]");
  if (!(depth_edge_jump_m > 0)) fail("depth_edge_jump_m", "> 0");
  if (!(depth_edge_jump_rel >= 0)) fail("depth_edge_jump_rel", ">= 0");
  if (edge_tolerance_px < 0) fail("edge_tolerance_px", ">= 0");
  if (mi_bins < 2) fail("mi_bins", ">= 2");
  if (!(mi_intensity_max > 0)) fail("mi_intensity_max", "> 0");
}

const std::vector<std::string>& scalar_statistic_names() {
  static const std::vector<std::string> names = {"points",
                                                 "intensity_mean",
                                                 "zero_intensity_share",
                                                 "range_median_m",
                                                 "range_p95_m",
                                                 "return_share",
                                                 "azimuth_coverage",
                                                 "in_image_share",
                                                 "grey_mean",
                                                 "grey_std",
                                                 "gradient_energy",
                                                 "laplacian_var",
                                                 "edge_density",
                                                 "noise_sigma",
                                                 "saturation_share",
                                                 "black_share",
                                                 "depth_edge_on_image_edge",
                                                 "image_edge_base_rate",
                                                 "intensity_grey_mi_bits"};
  return names;
}

const std::vector<std::string>& histogram_statistic_names() {
  static const std::vector<std::string> names = {
      "intensity", "range_m", "returns_per_ring", "drops_azimuth_deg", "drops_ring", "grey", "blue",
      "green",     "red"};
  return names;
}

std::string statistic_unit(const std::string& name) {
  static const std::map<std::string, std::string> units = {
      {"points", "points per scan"},
      {"intensity_mean", "reflectance [0, 1]"},
      {"zero_intensity_share", "share of returns"},
      {"range_median_m", "m"},
      {"range_p95_m", "m"},
      {"return_share", "returns / (rings x firings)"},
      {"azimuth_coverage", "share of 5 degree cells with returns"},
      {"in_image_share", "share of points"},
      {"grey_mean", "grey level"},
      {"grey_std", "grey level"},
      {"gradient_energy", "(grey levels / px)^2"},
      {"laplacian_var", "grey levels^2"},
      {"edge_density", "share of pixels (Canny)"},
      {"noise_sigma", "grey levels (Immerkaer)"},
      {"saturation_share", "share of pixels at 255"},
      {"black_share", "share of pixels at 0"},
      {"depth_edge_on_image_edge", "share of depth edges"},
      {"image_edge_base_rate", "share of projected points"},
      {"intensity_grey_mi_bits", "bits"},
      {"intensity", "reflectance"},
      {"range_m", "m"},
      {"returns_per_ring", "ring (0 = top)"},
      {"drops_azimuth_deg", "azimuth (deg)"},
      {"drops_ring", "ring (0 = top)"},
      {"grey", "grey level"},
      {"blue", "blue level"},
      {"green", "green level"},
      {"red", "red level"}};
  const auto it = units.find(name);
  return it == units.end() ? std::string() : it->second;
}

// --- LiDAR -----------------------------------------------------------------------------------

std::vector<int> assign_rings(const PointCloud& cloud, const std::vector<double>& elevations_deg) {
  std::vector<double> el = elevations_deg;
  std::sort(el.begin(), el.end(), std::greater<>());  // ring 0 = highest beam
  // Midpoints between neighbouring beams: a point belongs to the beam whose interval holds it.
  std::vector<double> cut;
  for (std::size_t i = 1; i < el.size(); ++i) cut.push_back(0.5 * (el[i - 1] + el[i]));
  std::vector<int> ring(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const LidarPoint& p = cloud.points[i];
    const double e = std::atan2(p.z, std::hypot(p.x, p.y)) * 180.0 / M_PI;
    // cut is descending: count the cuts above e.
    const auto it = std::lower_bound(cut.begin(), cut.end(), e, std::greater<>());
    ring[i] = static_cast<int>(it - cut.begin());
  }
  return ring;
}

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

// --- Cross-modal -----------------------------------------------------------------------------

std::vector<std::size_t> depth_edge_points(const PointCloud& cloud, const std::vector<int>& ring,
                                           const DomainStatsSettings& s) {
  if (ring.size() != cloud.size()) throw Error("depth_edge_points: one ring per point expected");
  const int rings = ring.empty() ? 0 : *std::max_element(ring.begin(), ring.end()) + 1;
  std::vector<std::vector<std::pair<double, std::size_t>>> by_ring(static_cast<std::size_t>(rings));
  std::vector<double> range(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const LidarPoint& p = cloud.points[i];
    range[i] = std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z);
    by_ring[static_cast<std::size_t>(ring[i])].emplace_back(std::atan2(p.y, p.x), i);
  }
  // Neighbours on a ring are a few azimuth steps apart at most; farther apart there was a gap
  // (dropped rays), which says nothing about depth.
  const double max_gap = 3.0 * 2.0 * M_PI / s.firings_per_revolution;
  std::vector<char> edge(cloud.size(), 0);
  for (auto& pts : by_ring) {
    std::sort(pts.begin(), pts.end());
    for (std::size_t k = 1; k < pts.size(); ++k) {
      if (pts[k].first - pts[k - 1].first > max_gap) continue;
      const std::size_t a = pts[k - 1].second, b = pts[k].second;
      const double near = std::min(range[a], range[b]), far = std::max(range[a], range[b]);
      if (far - near > std::max(s.depth_edge_jump_m, s.depth_edge_jump_rel * near))
        edge[range[a] < range[b] ? a : b] = 1;
    }
  }
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < edge.size(); ++i)
    if (edge[i]) out.push_back(i);
  return out;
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

// --- Datasets and comparison -----------------------------------------------------------------

DatasetDomainStats dataset_domain_stats(const Dataset& dataset, bool real,
                                        const CompareDomainsSettings& settings,
                                        const ProgressCallback& progress) {
  settings.stats.validate();
  DatasetDomainStats d;
  d.label = dataset.label.empty() ? dataset.root().filename().string() : dataset.label;
  d.path = dataset.root().string();
  d.real = real;
  const std::size_t n = dataset.size();
  const std::size_t m = settings.max_frames == 0 ? n : std::min(n, settings.max_frames);
  LoadOptions load;
  load.ground_truth_extras = false;
  for (std::size_t k = 0; k < m; ++k) {
    // Evenly spaced from the first to the last frame.
    const std::size_t index = m <= 1 ? 0 : k * (n - 1) / (m - 1);
    Frame frame = dataset.load(index, load);
    frame.dataset = d.label;
    d.frames.push_back(frame_domain_stats(frame, settings.stats));
    if (progress) progress(k + 1, m, d.label + " " + frame.id);
  }
  summarize_dataset_scalars(d);
  return d;
}

DatasetDomainStats pool_datasets(const std::vector<DatasetDomainStats>& datasets,
                                 const std::string& label, bool real) {
  DatasetDomainStats p;
  p.label = label;
  p.real = real;
  for (const DatasetDomainStats& d : datasets) {
    p.path += (p.path.empty() ? "" : ";") + d.path;
    p.frames.insert(p.frames.end(), d.frames.begin(), d.frames.end());
  }
  summarize_dataset_scalars(p);
  return p;
}

std::size_t DomainComparison::within_count() const {
  return static_cast<std::size_t>(std::count_if(
      statistics.begin(), statistics.end(), [](const StatisticComparison& c) { return c.within; }));
}

DomainComparison compare_domains(std::vector<DatasetDomainStats> sim,
                                 std::vector<DatasetDomainStats> real,
                                 const DomainStatsSettings& settings) {
  DomainComparison c;
  c.settings = settings;
  c.sim = std::move(sim);
  c.real = std::move(real);
  c.sim_pooled = pool_datasets(c.sim, "sim", false);
  c.real_pooled = pool_datasets(c.real, "real", true);
  if (c.sim_pooled.frames.empty()) throw ConfigError("compare-domains: no simulated frames");
  if (c.real_pooled.frames.empty()) throw ConfigError("compare-domains: no real frames");
  const std::vector<FrameDomainStats>& rf = c.real_pooled.frames;

  for (const std::string& name : scalar_statistic_names()) {
    std::vector<double> a = scalar_samples(c.sim_pooled.frames, name);
    std::vector<double> b = scalar_samples(rf, name);
    if (a.empty() || b.empty()) continue;
    StatisticComparison sc;
    sc.name = name;
    sc.sim = summarize(a);
    sc.real = summarize(b);
    sc.w1 = wasserstein1(a, b);
    sc.ks = ks_statistic(a, b);
    sc.real_w1 = sc.real_ks = kNaN;
    if (b.size() >= 2) {
      sc.real_w1 = sc.real_ks = 0;
      for (std::size_t i = 0; i < b.size(); ++i) {
        std::vector<double> rest = b;
        rest.erase(rest.begin() + static_cast<std::ptrdiff_t>(i));
        sc.real_w1 = std::max(sc.real_w1, wasserstein1({b[i]}, rest));
        sc.real_ks = std::max(sc.real_ks, ks_statistic({b[i]}, rest));
      }
    }
    sc.within = sc.sim.mean >= sc.real.min && sc.sim.mean <= sc.real.max;
    c.statistics.push_back(sc);
  }

  for (const std::string& name : histogram_statistic_names()) {
    const auto sp = c.sim_pooled.pooled.find(name);
    const auto rp = c.real_pooled.pooled.find(name);
    if (sp == c.sim_pooled.pooled.end() || rp == c.real_pooled.pooled.end()) continue;
    if (sp->second.total() <= 0 || rp->second.total() <= 0) continue;
    StatisticComparison sc;
    sc.name = name;
    sc.histogram = true;
    auto means = [&](const std::vector<FrameDomainStats>& frames, const Histogram& pooled) {
      std::vector<double> v;
      for (const FrameDomainStats& f : frames) {
        const auto it = f.histograms.find(name);
        if (it != f.histograms.end() && it->second.total() > 0)
          v.push_back(histogram_mean(it->second));
      }
      DatasetDomainStats::Summary s = summarize(v);
      s.mean = histogram_mean(pooled);
      return s;
    };
    sc.sim = means(c.sim_pooled.frames, sp->second);
    sc.real = means(rf, rp->second);
    sc.w1 = wasserstein1(sp->second, rp->second);
    sc.ks = ks_statistic(sp->second, rp->second);
    // Leave-one-out: each real frame against the pooled other real frames.
    std::vector<const Histogram*> per_frame;
    for (const FrameDomainStats& f : rf) {
      const auto it = f.histograms.find(name);
      if (it != f.histograms.end() && it->second.total() > 0) per_frame.push_back(&it->second);
    }
    sc.real_w1 = sc.real_ks = kNaN;
    if (per_frame.size() >= 2) {
      sc.real_w1 = sc.real_ks = 0;
      for (std::size_t i = 0; i < per_frame.size(); ++i) {
        Histogram rest(per_frame[i]->lo, per_frame[i]->hi, per_frame[i]->bins());
        for (std::size_t j = 0; j < per_frame.size(); ++j)
          if (j != i) rest += *per_frame[j];
        sc.real_w1 = std::max(sc.real_w1, wasserstein1(*per_frame[i], rest));
        sc.real_ks = std::max(sc.real_ks, ks_statistic(*per_frame[i], rest));
      }
    }
    sc.within = std::isfinite(sc.real_w1) && sc.w1 <= sc.real_w1;
    c.statistics.push_back(sc);
  }
  return c;
}

nlohmann::json to_json(const Histogram& h) {
  return {{"lo", h.lo}, {"hi", h.hi}, {"counts", h.counts}};
}

nlohmann::json to_json(const DomainComparison& c) {
  nlohmann::json j;
  j["tool"] = "calibench compare-domains";
  j["calibench_version"] = version();
  const DomainStatsSettings& s = c.settings;
  j["settings"] = {
      {"intensity_bins", s.intensity_bins},
      {"range_max_m", s.range_max_m},
      {"range_bins", s.range_bins},
      {"zero_intensity", s.zero_intensity},
      {"ring_method", "nearest nominal elevation (atan2(z, hypot(x, y)) from the sensor origin)"},
      {"ring_elevations_deg", s.ring_elevations_deg},
      {"firings_per_revolution", s.firings_per_revolution},
      {"azimuth_bins", s.azimuth_bins},
      {"min_azimuth_coverage", s.min_azimuth_coverage},
      {"canny_low", s.canny_low},
      {"canny_high", s.canny_high},
      {"colour_bins", s.colour_bins},
      {"depth_edge_jump_m", s.depth_edge_jump_m},
      {"depth_edge_jump_rel", s.depth_edge_jump_rel},
      {"edge_tolerance_px", s.edge_tolerance_px},
      {"mi_bins", s.mi_bins},
      {"mi_intensity_max", s.mi_intensity_max}};
  nlohmann::json stats = nlohmann::json::array();
  for (const StatisticComparison& sc : c.statistics)
    stats.push_back({{"name", sc.name},
                     {"unit", statistic_unit(sc.name)},
                     {"kind", sc.histogram ? "histogram" : "scalar"},
                     {"sim", to_json(sc.sim)},
                     {"real", to_json(sc.real)},
                     {"w1", number(sc.w1)},
                     {"ks", number(sc.ks)},
                     {"real_spread_w1", number(sc.real_w1)},
                     {"real_spread_ks", number(sc.real_ks)},
                     {"within_real_spread", sc.within}});
  j["statistics"] = stats;
  j["within_real_spread"] = c.within_count();
  j["statistics_count"] = c.statistics.size();
  nlohmann::json ds = nlohmann::json::array();
  for (const auto* side : {&c.sim, &c.real})
    for (const DatasetDomainStats& d : *side) ds.push_back(dataset_json(d));
  j["datasets"] = ds;
  j["pooled"] = {{"sim", dataset_json(c.sim_pooled)}, {"real", dataset_json(c.real_pooled)}};
  return j;
}

}  // namespace calibench::validate
