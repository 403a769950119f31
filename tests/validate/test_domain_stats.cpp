// Domain statistics (validate/domain_stats.hpp): each statistic on inputs where its value is
// known analytically, the cross-modal statistics against the real KITTI calibration, and
// `calibench compare-domains` on the shared KITTI frames and a generated fixture sequence.
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"
#include "calibench/validate/domain_stats.hpp"

namespace calibench::validate {
namespace {

namespace fs = std::filesystem;

LidarPoint at(double range, double azimuth_deg, double elevation_deg, float intensity) {
  const double az = azimuth_deg * M_PI / 180, el = elevation_deg * M_PI / 180;
  return {static_cast<float>(range * std::cos(el) * std::cos(az)),
          static_cast<float>(range * std::cos(el) * std::sin(az)),
          static_cast<float>(range * std::sin(el)), intensity};
}

TEST(DomainStats, ScanWithTwentyPercentZeroReturns) {
  PointCloud cloud;
  for (int i = 0; i < 1000; ++i)
    cloud.points.push_back(at(5.0 + i % 20, i * 0.36 - 180, -5.0, i % 5 == 0 ? 0.0f : 0.3f));
  const LidarStats s = lidar_stats(cloud);
  EXPECT_EQ(s.points, 1000u);
  EXPECT_NEAR(s.zero_intensity_share, 0.2, 1e-12);
  EXPECT_NEAR(s.intensity_mean, 0.8 * 0.3, 1e-6);
  // Ranges 5..24 m, 50 of each: the median is 14 or 15 m, the 95th percentile 24 m.
  EXPECT_NEAR(s.range_median_m, 15.0, 1.0 + 1e-4);
  EXPECT_NEAR(s.range_p95_m, 24.0, 1e-4);
  EXPECT_DOUBLE_EQ(s.intensity.total(), 1000.0);
  EXPECT_DOUBLE_EQ(s.intensity.counts[0], 200.0);
}

TEST(DomainStats, RingsFromElevationFollowTheHdl64eTable) {
  std::vector<double> el = hdl64e_elevations_deg();
  ASSERT_EQ(el.size(), 64u);
  PointCloud cloud;
  for (double e : el) cloud.points.push_back(at(12.0, 30.0, e, 0.2f));
  const std::vector<int> ring = assign_rings(cloud, el);
  std::vector<double> sorted = el;
  std::sort(sorted.begin(), sorted.end(), std::greater<>());
  for (std::size_t i = 0; i < el.size(); ++i) {
    const auto expected = std::find(sorted.begin(), sorted.end(), el[i]) - sorted.begin();
    EXPECT_EQ(ring[i], expected) << "laser " << i << " at " << el[i] << " deg";
  }
  EXPECT_EQ(ring[2], 5);    // laser 2 (+0.318 deg): below 2.021, 1.680, 1.339, 0.999, 0.658
  EXPECT_EQ(ring[38], 63);  // laser 38 (-24.711 deg) is the lowest beam
}

TEST(DomainStats, RayDropPatternOfAScanMissingAQuarterTurn) {
  // 64 rings, 360 firings per turn (one per degree); the quarter 0..90 deg returns nothing.
  DomainStatsSettings s;
  s.firings_per_revolution = 360;
  s.azimuth_bins = 36;
  PointCloud cloud;
  for (double e : hdl64e_elevations_deg())
    for (int a = -180; a < 180; ++a)
      if (!(a >= 0 && a < 90)) cloud.points.push_back(at(20.0, a + 0.5, e, 0.1f));
  const LidarStats l = lidar_stats(cloud, s);
  EXPECT_NEAR(l.return_share, 0.75, 1e-12);
  EXPECT_NEAR(l.azimuth_coverage, 0.75, 1e-12);
  for (int c = 0; c < 36; ++c) {
    const double expected = (c >= 18 && c < 27) ? 64 * 10.0 : 0.0;
    EXPECT_NEAR(l.drops_azimuth.counts[static_cast<std::size_t>(c)], expected, 1e-9) << c;
  }
  for (int g = 0; g < 64; ++g) {
    EXPECT_NEAR(l.drops_elevation.counts[static_cast<std::size_t>(g)], 90.0, 1e-9) << g;
    EXPECT_NEAR(l.returns_per_ring.counts[static_cast<std::size_t>(g)], 270.0, 1e-9) << g;
  }
  // Below min_azimuth_coverage the scan counts as cropped to the camera's view.
  Frame frame;
  frame.cloud = cloud;
  s.min_azimuth_coverage = 0.8;
  const FrameDomainStats f = frame_domain_stats(frame, s);
  EXPECT_TRUE(f.cropped);
  EXPECT_EQ(f.scalars.count("return_share"), 0u);
  EXPECT_EQ(f.histograms.count("drops_azimuth_deg"), 0u);
  EXPECT_EQ(f.scalars.count("intensity_mean"), 1u);
}

TEST(DomainStats, DepthEdgesAreTheNearEndsOfAForegroundSegment) {
  // One ring at 0.5 deg steps: a wall at 20 m with a pole at 8 m over 10 firings.
  DomainStatsSettings s;
  s.firings_per_revolution = 720;
  PointCloud cloud;
  for (int k = 0; k < 100; ++k)
    cloud.points.push_back(at(k >= 40 && k < 50 ? 8.0 : 20.0, -25 + 0.5 * k, -2.0, 0.2f));
  const std::vector<int> ring(cloud.size(), 0);
  const std::vector<std::size_t> e = depth_edge_points(cloud, ring, s);
  ASSERT_EQ(e.size(), 2u);
  EXPECT_EQ(e[0], 40u);
  EXPECT_EQ(e[1], 49u);
  // A gap of dropped rays is no edge.
  PointCloud gap;
  for (int k = 0; k < 100; ++k)
    if (k < 40 || k >= 60) gap.points.push_back(at(k < 40 ? 20.0 : 8.0, -25 + 0.5 * k, -2.0, 0.2f));
  EXPECT_TRUE(depth_edge_points(gap, std::vector<int>(gap.size(), 0), s).empty());
}

TEST(DomainStats, LaplacianAndGradientEnergyOfKnownImages) {
  // Pixel checkerboard 128 +- 10: the 4-neighbour Laplacian is -+80 everywhere (reflect-101
  // borders keep the pattern), so its variance is 6400; the Sobel x and y responses vanish.
  cv::Mat checker(60, 80, CV_8UC1);
  for (int y = 0; y < checker.rows; ++y)
    for (int x = 0; x < checker.cols; ++x) checker.at<std::uint8_t>(y, x) = (x + y) % 2 ? 138 : 118;
  EXPECT_NEAR(laplacian_variance(checker), 6400.0, 1e-6);
  ImageStats c = image_stats(checker);
  EXPECT_NEAR(c.gradient_energy, 0.0, 1e-9);
  EXPECT_NEAR(c.grey_mean, 128.0, 1e-9);
  EXPECT_NEAR(c.grey_std, 10.0, 1e-9);
  // Horizontal ramp of slope 2: Sobel/8 gives gx = 2 inside and 0 on the two border columns
  // (reflect-101), so the energy is 4 (W - 2) / W; the Laplacian is 0 inside and -+4 on them.
  cv::Mat ramp(50, 100, CV_8UC1);
  for (int y = 0; y < ramp.rows; ++y)
    for (int x = 0; x < ramp.cols; ++x)
      ramp.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(2 * x);
  const ImageStats r = image_stats(ramp);
  EXPECT_NEAR(r.gradient_energy, 4.0 * 98 / 100, 1e-9);
  // Laplacian: +4 at x = 0 (2*1 - 0 ... reflect: 2 I(1) - 2 I(0) = 4), -4 at x = 99, 0 inside.
  const double mean = 0.0, var = (16.0 + 16.0) / 100.0 - mean * mean;
  EXPECT_NEAR(laplacian_variance(ramp), var, 1e-9);
}

TEST(DomainStats, ConstantImageHasNoTextureEdgesOrNoise) {
  const cv::Mat grey(40, 60, CV_8UC3, cv::Scalar(100, 100, 100));
  const ImageStats s = image_stats(grey);
  EXPECT_NEAR(s.grey_mean, 100.0, 1e-9);
  EXPECT_EQ(s.grey_std, 0.0);
  EXPECT_EQ(s.gradient_energy, 0.0);
  EXPECT_EQ(s.laplacian_var, 0.0);
  EXPECT_EQ(s.edge_density, 0.0);
  EXPECT_EQ(s.noise_sigma, 0.0);
  EXPECT_EQ(s.saturation_share, 0.0);
  EXPECT_EQ(s.grey.counts[100], 2400.0);
  EXPECT_EQ(s.blue.counts[100 / 4], 2400.0);  // 64 bins of 4 levels
  const ImageStats white = image_stats(cv::Mat(10, 10, CV_8UC3, cv::Scalar(10, 255, 10)));
  EXPECT_EQ(white.saturation_share, 1.0);
  const ImageStats black = image_stats(cv::Mat(10, 10, CV_8UC3, cv::Scalar(0, 0, 0)));
  EXPECT_EQ(black.black_share, 1.0);
}

TEST(DomainStats, ImmerkaerRecoversTheSigmaOfGaussianNoise) {
  cv::Mat noisy(400, 600, CV_64F);
  cv::RNG rng(27);
  rng.fill(noisy, cv::RNG::NORMAL, 128.0, 6.0);
  cv::Mat grey;
  noisy.convertTo(grey, CV_8U);  // rounding adds 1/12 grey levels^2 of variance
  const double expected = std::sqrt(36.0 + 1.0 / 12.0);
  EXPECT_NEAR(immerkaer_noise_sigma(grey), expected, 0.03 * expected);
  // A smooth gradient is (nearly) invisible to the estimator.
  cv::Mat ramp(100, 100, CV_8UC1);
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 100; ++x) ramp.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(x + y);
  EXPECT_NEAR(immerkaer_noise_sigma(ramp), 0.0, 1e-12);
}

TEST(DomainStats, WassersteinAndKsOfKnownHistogramsAndSamples) {
  Histogram a(0, 10, 10), b(0, 10, 10);
  a.add(2.5);
  b.add(5.5);
  EXPECT_NEAR(wasserstein1(a, b), 3.0, 1e-12);
  EXPECT_NEAR(ks_statistic(a, b), 1.0, 1e-12);
  EXPECT_NEAR(wasserstein1(a, a), 0.0, 1e-12);
  Histogram c(0, 10, 10), d(0, 10, 10);
  c.add(0.5, 1);
  c.add(4.5, 1);
  d.add(0.5, 7);  // weights are normalised
  EXPECT_NEAR(wasserstein1(c, d), 2.0, 1e-12);
  EXPECT_NEAR(ks_statistic(c, d), 0.5, 1e-12);
  EXPECT_THROW(wasserstein1(a, Histogram(0, 10, 20)), Error);
  EXPECT_THROW(ks_statistic(a, Histogram(0, 10, 10)), Error);  // empty

  EXPECT_NEAR(wasserstein1(std::vector<double>{0, 1}, std::vector<double>{0, 3}), 1.0, 1e-12);
  EXPECT_NEAR(ks_statistic(std::vector<double>{0, 1}, std::vector<double>{0, 3}), 0.5, 1e-12);
  EXPECT_NEAR(wasserstein1(std::vector<double>{1, 2, 3}, std::vector<double>{11, 12, 13}), 10.0,
              1e-12);
  EXPECT_NEAR(ks_statistic(std::vector<double>{1, 2, 3}, std::vector<double>{11, 12, 13}), 1.0,
              1e-12);
}

TEST(DomainStats, MutualInformationOfDependentAndIndependentSamples) {
  std::vector<double> x, y, z;
  for (int i = 0; i < 32 * 200; ++i) {
    x.push_back((i % 32 + 0.5) / 32.0);
    y.push_back((i % 32 + 0.5) * 8.0);         // a function of x: log2(32) = 5 bits
    z.push_back(((i / 32) % 32 + 0.5) * 8.0);  // independent of x: 0 bits
  }
  EXPECT_NEAR(mutual_information_bits(x, y, 1.0, 256.0, 32), 5.0, 1e-9);
  EXPECT_NEAR(mutual_information_bits(x, z, 1.0, 256.0, 32), 0.0, 1e-9);
}

fs::path kitti_object() {
  return fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";
}

TEST(DomainStats, DepthEdgesMeetImageEdgesBestAtTheTrueKittiCalibration) {
  ASSERT_TRUE(fs::exists(kitti_object()))
      << kitti_object() << " is missing: the shared KITTI frames (tests/CMakeLists.txt)";
  const auto ds = open_dataset(kitti_object());
  ASSERT_EQ(ds->size(), 3u);
  double at_truth = 0, off_truth = 0;
  for (std::size_t i = 0; i < ds->size(); ++i) {
    Frame f = ds->load(i);
    const CrossModalStats truth = cross_modal_stats(f);
    EXPECT_GT(truth.depth_edges, 200u) << f.id;
    // Depth edges land on image edges far more often than points at random do.
    EXPECT_GT(truth.depth_edge_on_image_edge, truth.image_edge_base_rate + 0.1) << f.id;
    at_truth += truth.depth_edge_on_image_edge;
    // 3 degrees of yaw (about the camera's y axis) off the real calibration.
    SE3 delta = SE3::Identity();
    delta.linear() =
        Eigen::AngleAxisd(3.0 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
    f.T_cam_lidar = delta * f.T_cam_lidar;
    off_truth += cross_modal_stats(f).depth_edge_on_image_edge;
  }
  EXPECT_GT(at_truth, off_truth + 0.1) << "summed over the three frames";
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(DomainStats, CompareDomainsCommandOnTheSharedFramesAndAGeneratedSequence) {
  ASSERT_TRUE(fs::exists(kitti_object()))
      << kitti_object() << " is missing: the shared KITTI frames (tests/CMakeLists.txt)";
  const fs::path exe = fs::path(CALIBENCH_BINARY_DIR) / "bin" / "calibench";
  ASSERT_TRUE(fs::exists(exe)) << exe;
  const fs::path root =
      fs::temp_directory_path() / ("calibench-test-domains-" + std::to_string(::getpid()));
  fs::remove_all(root);
  fs::create_directories(root);
  const std::string gen = exe.string() + " generate --preset fixture --frames 2 --quiet --out " +
                          (root / "sim").string() + " > " + (root / "gen.log").string() + " 2>&1";
  ASSERT_EQ(std::system(gen.c_str()), 0) << slurp(root / "gen.log");
  const std::string cmd = exe.string() + " compare-domains " + (root / "sim").string() +
                          " --real " + kitti_object().string() + " --quiet --out " +
                          (root / "out").string() + " > " + (root / "cmp.log").string() + " 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << slurp(root / "cmp.log");
  const nlohmann::json j = nlohmann::json::parse(slurp(root / "out" / "compare-domains.json"));
  const nlohmann::json& real = j.at("pooled").at("real");
  ASSERT_EQ(real.at("frames").size(), 3u);
  ASSERT_EQ(j.at("pooled").at("sim").at("frames").size(), 2u);
  // The shared frames: 000008's scan is cropped to the camera's view, the other two are not.
  int cropped = 0;
  for (const auto& f : real.at("frames")) cropped += f.at("cropped_scan").get<bool>();
  EXPECT_EQ(cropped, 1);
  // KITTI's reflectance: mean about 0.25-0.28 and 8-20% zero returns on these frames (issue #27
  // measured 0.25-0.30 and 5.5-20% on six frames); grey level 85-104.
  const auto& rs = real.at("summary");
  EXPECT_GT(rs.at("intensity_mean").at("min").get<double>(), 0.2);
  EXPECT_LT(rs.at("intensity_mean").at("max").get<double>(), 0.32);
  EXPECT_GT(rs.at("zero_intensity_share").at("min").get<double>(), 0.05);
  EXPECT_GT(rs.at("grey_mean").at("min").get<double>(), 80.0);
  EXPECT_LT(rs.at("grey_mean").at("max").get<double>(), 110.0);
  // Every statistic is compared, with a yardstick from the real frames.
  std::size_t n = 0;
  for (const auto& s : j.at("statistics")) {
    ++n;
    EXPECT_FALSE(s.at("w1").is_null()) << s.at("name");
    EXPECT_GE(s.at("ks").get<double>(), 0.0);
    EXPECT_LE(s.at("ks").get<double>(), 1.0);
  }
  EXPECT_EQ(n, scalar_statistic_names().size() + histogram_statistic_names().size());
  EXPECT_EQ(j.at("within_real_spread").get<std::size_t>() <= n, true);
  const std::string md = slurp(root / "out" / "compare-domains.md");
  EXPECT_NE(md.find("| intensity_mean |"), std::string::npos) << md;
  if (std::system("gnuplot --version > /dev/null 2>&1") == 0) {
    EXPECT_TRUE(fs::exists(root / "out" / "figures" / "domain-intensity.png"));
  }
  fs::remove_all(root);
}

TEST(DomainStats, CompareRefusesAnEmptySide) {
  DatasetDomainStats sim;
  sim.frames.push_back({});
  EXPECT_THROW(compare_domains({sim}, {}), ConfigError);
  DomainStatsSettings bad;
  bad.mi_bins = 1;
  EXPECT_THROW(bad.validate(), ConfigError);
}

}  // namespace
}  // namespace calibench::validate
