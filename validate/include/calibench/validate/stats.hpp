#pragma once
// Descriptive statistics, bootstrap confidence intervals and two-sample tests.
// Pure functions of their inputs (and a seed): same numbers on every platform.
#include <cstdint>
#include <utility>
#include <vector>

namespace calibench::validate {

struct StatsSettings {
  int bootstrap_resamples = 1000;   ///< B for the percentile bootstrap
  double confidence = 0.95;         ///< level of mean_ci / median_ci
  std::uint64_t seed = 0x5EEDB007;  ///< bootstrap seed (fixed: summaries are reproducible)
};

/// STATS of the results contract. All NaN when n == 0 (written as null in JSON).
struct Stats {
  std::size_t n = 0;
  double mean = 0, median = 0, std = 0, rmse = 0;
  double p5 = 0, p25 = 0, p75 = 0, p95 = 0, max = 0;
  std::pair<double, double> mean_ci{0, 0};    ///< percentile bootstrap
  std::pair<double, double> median_ci{0, 0};  ///< percentile bootstrap
};

/// The q-quantile (0..1) of sorted data by linear interpolation between order statistics
/// (Hyndman-Fan type 7, numpy's default). NaN for empty input.
double quantile_sorted(const std::vector<double>& sorted, double q);
double median(std::vector<double> values);
double mean(const std::vector<double>& values);

/// Mean, median, std (n-1), RMSE (sqrt of the mean square), percentiles, max and bootstrap CIs.
Stats compute_stats(const std::vector<double>& values, const StatsSettings& settings = {});

/// Percentile-bootstrap CI of median(a) - median(b), resampling each sample independently.
std::pair<double, double> bootstrap_median_diff_ci(const std::vector<double>& a,
                                                   const std::vector<double>& b,
                                                   const StatsSettings& settings = {});

/// Two-sample Kolmogorov-Smirnov test. Returns the statistic D and the p-value from the
/// asymptotic Kolmogorov distribution with Stephens' small-sample correction,
///   p = Q_KS((sqrt(n_e) + 0.12 + 0.11 / sqrt(n_e)) * D),  n_e = n m / (n + m).
/// Approximate for small samples (n_e < ~4 is unreliable).
struct TestResult {
  double statistic = 0;
  double p_value = 1;
};
TestResult ks_two_sample(std::vector<double> a, std::vector<double> b);
/// Q_KS(x) = 2 sum_{k>=1} (-1)^(k-1) exp(-2 k^2 x^2), the Kolmogorov survival function.
double kolmogorov_survival(double x);

/// Two-sided Mann-Whitney U test. statistic = U of sample a. The p-value uses the normal
/// approximation with tie correction and a continuity correction of 0.5 (not the exact
/// distribution; fine for n, m >= ~8).
TestResult mann_whitney_u(const std::vector<double>& a, const std::vector<double>& b);

/// One-sample KS test of data against a continuous CDF (for tests and self-checks).
template <typename Cdf>
TestResult ks_one_sample(std::vector<double> data, Cdf cdf);

/// Histogram with `bins` equal-width bins over [lo, hi]; values outside are clamped into the
/// end bins.
struct Histogram {
  double lo = 0, hi = 0;
  std::vector<std::size_t> counts;
};
Histogram histogram(const std::vector<double>& values, double lo, double hi, int bins);

/// Empirical CDF at up to `max_points` evenly spaced order statistics: (value, F(value)).
std::vector<std::pair<double, double>> ecdf(std::vector<double> values,
                                            std::size_t max_points = 200);

}  // namespace calibench::validate

#include "calibench/validate/stats_inl.hpp"
