#pragma once
// Domain statistics: what a LiDAR scan, a camera image and the two together look like, so that
// synthetic data can be measured against real data at the source (issue #27) rather than only
// through method errors. Every statistic is a pure function of a Frame (or of a cv::Mat or a
// PointCloud); compare_domains() reduces frames to per-dataset and pooled summaries and to
// distribution distances (Wasserstein-1 and Kolmogorov-Smirnov) whose yardstick is the real
// data's own frame-to-frame spread.
#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>
#include <opencv2/core.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/frame.hpp"
#include "calibench/core/point_cloud.hpp"
#include "calibench/core/progress.hpp"
#include "calibench/core/scan_rings.hpp"

namespace calibench::validate {

/// A histogram on equal bins over [lo, hi); values outside are clamped into the end bins.
struct Histogram {
  double lo = 0.0, hi = 1.0;
  std::vector<double> counts;  ///< raw counts (or summed counts when pooled)

  Histogram() = default;
  Histogram(double lo, double hi, std::size_t bins) : lo(lo), hi(hi), counts(bins, 0.0) {}
  std::size_t bins() const { return counts.size(); }
  double bin_width() const { return (hi - lo) / static_cast<double>(counts.size()); }
  double centre(std::size_t i) const { return lo + (static_cast<double>(i) + 0.5) * bin_width(); }
  void add(double value, double weight = 1.0);
  double total() const;
  /// Counts divided by their total (all zeros when empty).
  std::vector<double> normalized() const;
  /// Adds another histogram on the same bins; throws Error when the bins differ.
  Histogram& operator+=(const Histogram& other);
};

/// Wasserstein-1 (earth mover's) distance between two histograms on the same bins, in the
/// histogram's unit: sum over bins of |CDF_a - CDF_b| * bin width. Both are normalised first.
/// Throws Error when the bins differ or either is empty.
double wasserstein1(const Histogram& a, const Histogram& b);
/// Kolmogorov-Smirnov statistic max |CDF_a - CDF_b| over bin edges, in [0, 1].
double ks_statistic(const Histogram& a, const Histogram& b);
/// The same two distances between two samples of scalars (exact empirical CDFs).
double wasserstein1(std::vector<double> a, std::vector<double> b);
double ks_statistic(std::vector<double> a, std::vector<double> b);

/// How rings are assigned when a scan has no ring field (KITTI's .bin has none): core's
/// assign_rings (calibench/core/scan_rings.hpp), by default with the HDL-64E's beam table.
using calibench::assign_rings;
using calibench::hdl64e_elevations_deg;

struct DomainStatsSettings {
  // LiDAR.
  int intensity_bins = 50;              ///< over [0, 1]
  double range_max_m = 100.0;           ///< range histogram upper edge (m)
  int range_bins = 100;                 ///< 1 m bins by default
  double zero_intensity = 0.5 / 255.0;  ///< intensities below this count as zero returns
  std::vector<double> ring_elevations_deg = hdl64e_elevations_deg();
  double firings_per_revolution = 2083.0;  ///< expected firings per laser and turn (HDL-64E)
  int azimuth_bins = 72;                   ///< 5 degree cells for the ray-drop pattern
  /// A scan whose returns cover less than this share of the azimuth cells was cropped to the
  /// camera's field of view (some KITTI object scans are): its points per scan, return share,
  /// share in the image, returns per ring and ray drops are left out.
  double min_azimuth_coverage = 0.75;
  // Image.
  double canny_low = 50.0, canny_high = 150.0;  ///< cv::Canny thresholds on the grey image
  int colour_bins = 64;                         ///< per channel, over [0, 256)
  // Cross-modal, at the ground-truth T_cam_lidar.
  double depth_edge_jump_m = 0.5;    ///< a neighbour on the ring this much farther ...
  double depth_edge_jump_rel = 0.1;  ///< ... and this share of the range farther
  int edge_tolerance_px = 2;         ///< a depth edge lands on an image edge this close
  int mi_bins = 32;                  ///< bins per axis of the intensity / grey joint histogram
  double mi_intensity_max = 1.0;     ///< intensity axis [0, max]

  /// Throws ConfigError naming the field.
  void validate() const;
};

/// The per-frame scalars, by name (units in the name where they are not plain shares).
/// Order and names are those of scalar_statistic_names().
struct FrameDomainStats {
  std::string dataset, id;
  std::map<std::string, double> scalars;
  std::map<std::string, Histogram> histograms;
  bool has_image = false;
  bool cropped = false;  ///< the scan covers only part of the turn (see min_azimuth_coverage)
};

/// Names of the scalar statistics, in report order.
const std::vector<std::string>& scalar_statistic_names();
/// Names of the histogram statistics, in report order.
const std::vector<std::string>& histogram_statistic_names();
/// Unit or short description of a statistic, for tables and axes.
std::string statistic_unit(const std::string& name);

// The statistics themselves, each a pure function of its input.

struct LidarStats {
  std::size_t points = 0;
  double intensity_mean = 0.0;
  double zero_intensity_share = 0.0;
  double range_median_m = 0.0, range_p95_m = 0.0;
  double return_share = 0.0;      ///< points / (rings * firings per revolution)
  double azimuth_coverage = 0.0;  ///< share of azimuth cells with at least one return
  Histogram intensity, range;
  Histogram returns_per_ring;  ///< counts per ring index (0 = top)
  Histogram drops_azimuth;     ///< missing returns per azimuth cell (degrees, [-180, 180))
  Histogram drops_elevation;   ///< missing returns per ring
};
LidarStats lidar_stats(const PointCloud& cloud, const DomainStatsSettings& settings = {});

struct ImageStats {
  double grey_mean = 0.0, grey_std = 0.0;
  double gradient_energy = 0.0;  ///< mean of gx^2 + gy^2, Sobel / 8 (grey levels per pixel)^2
  double laplacian_var = 0.0;    ///< variance of the 4-neighbour Laplacian (cv::Laplacian, ksize 1)
  double edge_density = 0.0;     ///< share of Canny edge pixels
  double noise_sigma = 0.0;      ///< Immerkaer (1996) fast noise estimate, grey levels
  double saturation_share = 0.0;  ///< pixels with some channel at 255
  double black_share = 0.0;       ///< pixels with every channel at 0
  Histogram grey, blue, green, red;
};
/// Grey level of a BGR (CV_8UC3) or grey (CV_8UC1) image; throws Error for other types.
cv::Mat to_grey(const cv::Mat& image);
/// Immerkaer, "Fast Noise Variance Estimation", CVIU 64(2), 1996, eq. (2): the grey image
/// convolved with [1 -2 1; -2 4 -2; 1 -2 1], sigma = sqrt(pi/2) / (6 (W-2)(H-2)) sum |.|.
double immerkaer_noise_sigma(const cv::Mat& grey);
double laplacian_variance(const cv::Mat& grey);
ImageStats image_stats(const cv::Mat& image, const DomainStatsSettings& settings = {});

struct CrossModalStats {
  std::size_t points_in_image = 0;
  double in_image_share = 0.0;
  std::size_t depth_edges = 0;            ///< LiDAR depth-edge points that project into the image
  double depth_edge_on_image_edge = 0.0;  ///< share of them within tolerance of a Canny edge
  double image_edge_base_rate = 0.0;      ///< share of all projected points near a Canny edge
  double intensity_grey_mi_bits = 0.0;    ///< histogram mutual information, bits
};
/// Depth-edge points of a scan (core's depth_edge_points with these settings' jump thresholds,
/// and 3 firings as the largest azimuth step between ring neighbours).
std::vector<std::size_t> depth_edge_points(const PointCloud& cloud, const std::vector<int>& ring,
                                           const DomainStatsSettings& settings = {});
/// Mutual information (bits) of two paired samples from their joint histogram on [0, max_x) x
/// [0, max_y) with `bins` per axis (plug-in estimate).
double mutual_information_bits(const std::vector<double>& x, const std::vector<double>& y,
                               double max_x, double max_y, int bins);
CrossModalStats cross_modal_stats(const Frame& frame, const DomainStatsSettings& settings = {});

/// All of the above for one frame, as named scalars and histograms.
FrameDomainStats frame_domain_stats(const Frame& frame, const DomainStatsSettings& settings = {});

/// One dataset's frames and their pooled summary.
struct DatasetDomainStats {
  std::string label, path;
  bool real = false;
  std::vector<FrameDomainStats> frames;
  std::map<std::string, Histogram> pooled;  ///< histograms summed over frames
  /// Mean, min, max and standard deviation over frames of each scalar.
  struct Summary {
    double mean = 0, min = 0, max = 0, stddev = 0;
    std::size_t n = 0;
  };
  std::map<std::string, Summary> summary;
};

/// One statistic compared between the simulated and the real data.
struct StatisticComparison {
  std::string name;
  bool histogram = false;
  /// Scalars: sim and real per-frame samples (mean, min, max). Histograms: the pooled
  /// histograms' means.
  DatasetDomainStats::Summary sim, real;
  double w1 = 0.0, ks = 0.0;  ///< sim vs real (pooled histograms, or per-frame samples)
  /// The yardstick: the largest leave-one-out distance of a real frame from the other real
  /// frames (the same distance, histograms or samples). NaN with fewer than two real frames.
  double real_w1 = 0.0, real_ks = 0.0;
  /// Scalars: the sim mean lies in [real min, real max]. Histograms: w1 <= real_w1.
  bool within = false;
};

struct DomainComparison {
  DomainStatsSettings settings;
  std::vector<DatasetDomainStats> sim, real;
  DatasetDomainStats sim_pooled, real_pooled;  ///< every frame of each side together
  std::vector<StatisticComparison> statistics;
  std::size_t within_count() const;
};

struct CompareDomainsSettings {
  DomainStatsSettings stats;
  std::size_t max_frames = 0;  ///< per dataset, evenly spaced; 0 = every frame
};

/// Statistics of up to max_frames frames of a dataset (evenly spaced).
DatasetDomainStats dataset_domain_stats(const Dataset& dataset, bool real,
                                        const CompareDomainsSettings& settings = {},
                                        const ProgressCallback& progress = {});
/// Pools datasets' frames into one.
DatasetDomainStats pool_datasets(const std::vector<DatasetDomainStats>& datasets,
                                 const std::string& label, bool real);
/// Compares pooled sim against pooled real, statistic by statistic. Throws ConfigError when a
/// side has no frames.
DomainComparison compare_domains(std::vector<DatasetDomainStats> sim,
                                 std::vector<DatasetDomainStats> real,
                                 const DomainStatsSettings& settings = {});

nlohmann::json to_json(const Histogram& h);
nlohmann::json to_json(const DomainComparison& comparison);

}  // namespace calibench::validate
