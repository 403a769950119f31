#include "calibench/validate/stats.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "calibench/core/random.hpp"

namespace calibench::validate {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Median of a sample drawn with replacement from `data`, using `scratch` as storage.
double resample_median(const std::vector<double>& data, Rng& rng, std::vector<double>& scratch) {
  scratch.resize(data.size());
  for (double& v : scratch) v = data[rng.below(data.size())];
  return median(scratch);
}

std::pair<double, double> percentile_interval(std::vector<double> draws, double confidence) {
  std::sort(draws.begin(), draws.end());
  const double alpha = 0.5 * (1.0 - confidence);
  return {quantile_sorted(draws, alpha), quantile_sorted(draws, 1.0 - alpha)};
}

}  // namespace

double quantile_sorted(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return kNaN;
  const double h = (static_cast<double>(sorted.size()) - 1.0) * std::clamp(q, 0.0, 1.0);
  const auto lo = static_cast<std::size_t>(std::floor(h));
  const std::size_t hi = std::min(lo + 1, sorted.size() - 1);
  return sorted[lo] + (h - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
}

double median(std::vector<double> values) {
  if (values.empty()) return kNaN;
  const std::size_t n = values.size();
  const std::size_t mid = n / 2;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid), values.end());
  const double upper = values[mid];
  if (n % 2 == 1) return upper;
  const double lower =
      *std::max_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid));
  return 0.5 * (lower + upper);
}

double mean(const std::vector<double>& values) {
  if (values.empty()) return kNaN;
  return std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(values.size());
}

Stats compute_stats(const std::vector<double>& values, const StatsSettings& settings) {
  Stats s;
  s.n = values.size();
  if (values.empty()) {
    s.mean = s.median = s.std = s.rmse = s.p5 = s.p25 = s.p75 = s.p95 = s.max = kNaN;
    s.mean_ci = s.median_ci = {kNaN, kNaN};
    return s;
  }
  std::vector<double> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  const double n = static_cast<double>(s.n);
  s.mean = mean(values);
  double ss = 0, sq = 0;
  for (double v : values) {
    ss += (v - s.mean) * (v - s.mean);
    sq += v * v;
  }
  s.std = s.n > 1 ? std::sqrt(ss / (n - 1.0)) : 0.0;
  s.rmse = std::sqrt(sq / n);
  s.median = quantile_sorted(sorted, 0.5);
  s.p5 = quantile_sorted(sorted, 0.05);
  s.p25 = quantile_sorted(sorted, 0.25);
  s.p75 = quantile_sorted(sorted, 0.75);
  s.p95 = quantile_sorted(sorted, 0.95);
  s.max = sorted.back();

  // Percentile bootstrap (Efron): resample n values with replacement B times; the CI is the
  // central `confidence` interval of the resampled statistic. One RNG stream serves both.
  const int B = std::max(1, settings.bootstrap_resamples);
  Rng rng(settings.seed);
  std::vector<double> means(static_cast<std::size_t>(B)), medians(static_cast<std::size_t>(B));
  std::vector<double> scratch;
  for (int b = 0; b < B; ++b) {
    scratch.resize(sorted.size());
    double sum = 0;
    for (double& v : scratch) {
      v = sorted[rng.below(sorted.size())];
      sum += v;
    }
    means[static_cast<std::size_t>(b)] = sum / n;
    medians[static_cast<std::size_t>(b)] = median(scratch);
  }
  s.mean_ci = percentile_interval(std::move(means), settings.confidence);
  s.median_ci = percentile_interval(std::move(medians), settings.confidence);
  return s;
}

std::pair<double, double> bootstrap_median_diff_ci(const std::vector<double>& a,
                                                   const std::vector<double>& b,
                                                   const StatsSettings& settings) {
  if (a.empty() || b.empty()) return {kNaN, kNaN};
  const int B = std::max(1, settings.bootstrap_resamples);
  Rng rng(settings.seed ^ 0xD1FFULL);
  std::vector<double> diffs(static_cast<std::size_t>(B));
  std::vector<double> scratch;
  for (int i = 0; i < B; ++i) {
    const double ma = resample_median(a, rng, scratch);
    const double mb = resample_median(b, rng, scratch);
    diffs[static_cast<std::size_t>(i)] = ma - mb;
  }
  return percentile_interval(std::move(diffs), settings.confidence);
}

double kolmogorov_survival(double x) {
  if (x <= 0) return 1.0;
  // The alternating series converges fast for x > ~0.3; below that Q is 1 to double
  // precision (Q(0.3) = 0.99999...).
  if (x < 0.27) return 1.0;
  double sum = 0, sign = 1;
  for (int k = 1; k <= 100; ++k) {
    const double term = std::exp(-2.0 * k * k * x * x);
    sum += sign * term;
    if (term < 1e-16) break;
    sign = -sign;
  }
  return std::clamp(2.0 * sum, 0.0, 1.0);
}

TestResult ks_two_sample(std::vector<double> a, std::vector<double> b) {
  TestResult r;
  if (a.empty() || b.empty()) return r;
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  const double na = static_cast<double>(a.size()), nb = static_cast<double>(b.size());
  std::size_t i = 0, j = 0;
  double d = 0;
  // Walk the merged order statistics; ties advance both samples before comparing the ECDFs.
  while (i < a.size() && j < b.size()) {
    const double v = std::min(a[i], b[j]);
    while (i < a.size() && a[i] <= v) ++i;
    while (j < b.size() && b[j] <= v) ++j;
    d = std::max(d, std::abs(static_cast<double>(i) / na - static_cast<double>(j) / nb));
  }
  r.statistic = d;
  const double ne = std::sqrt(na * nb / (na + nb));
  // Asymptotic Kolmogorov distribution with Stephens' correction (Numerical Recipes 14.3).
  r.p_value = kolmogorov_survival((ne + 0.12 + 0.11 / ne) * d);
  return r;
}

TestResult mann_whitney_u(const std::vector<double>& a, const std::vector<double>& b) {
  TestResult r;
  if (a.empty() || b.empty()) return r;
  const std::size_t n1 = a.size(), n2 = b.size(), n = n1 + n2;
  std::vector<std::pair<double, int>> all;
  all.reserve(n);
  for (double v : a) all.emplace_back(v, 0);
  for (double v : b) all.emplace_back(v, 1);
  std::sort(all.begin(), all.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  // Average ranks over ties; accumulate sum(t^3 - t) for the tie correction.
  double rank_sum_a = 0, tie_term = 0;
  for (std::size_t i = 0; i < n;) {
    std::size_t j = i;
    while (j < n && all[j].first == all[i].first) ++j;
    const double avg_rank = 0.5 * (static_cast<double>(i + 1) + static_cast<double>(j));
    for (std::size_t k = i; k < j; ++k)
      if (all[k].second == 0) rank_sum_a += avg_rank;
    const double t = static_cast<double>(j - i);
    tie_term += t * t * t - t;
    i = j;
  }
  const double d1 = static_cast<double>(n1), d2 = static_cast<double>(n2),
               dn = static_cast<double>(n);
  const double U = rank_sum_a - d1 * (d1 + 1.0) / 2.0;
  r.statistic = U;
  // Normal approximation: mean n1 n2 / 2, variance n1 n2 / 12 * ((n + 1) - sum(t^3 - t) /
  // (n (n - 1))); two-sided p with a continuity correction of 0.5.
  const double mu = d1 * d2 / 2.0;
  const double var = d1 * d2 / 12.0 * ((dn + 1.0) - tie_term / (dn * (dn - 1.0)));
  if (var <= 0) {
    r.p_value = 1.0;  // every value tied: no evidence of a shift
    return r;
  }
  const double z = std::max(0.0, std::abs(U - mu) - 0.5) / std::sqrt(var);
  r.p_value = std::clamp(std::erfc(z / std::sqrt(2.0)), 0.0, 1.0);
  return r;
}

Histogram histogram(const std::vector<double>& values, double lo, double hi, int bins) {
  Histogram h;
  h.lo = lo;
  h.hi = hi;
  h.counts.assign(static_cast<std::size_t>(std::max(1, bins)), 0);
  const double width = (hi - lo) / static_cast<double>(h.counts.size());
  for (double v : values) {
    long k = width > 0 ? static_cast<long>(std::floor((v - lo) / width)) : 0;
    k = std::clamp<long>(k, 0, static_cast<long>(h.counts.size()) - 1);
    ++h.counts[static_cast<std::size_t>(k)];
  }
  return h;
}

std::vector<std::pair<double, double>> ecdf(std::vector<double> values, std::size_t max_points) {
  std::vector<std::pair<double, double>> out;
  if (values.empty() || max_points == 0) return out;
  std::sort(values.begin(), values.end());
  const std::size_t n = values.size();
  const std::size_t points = std::min(n, std::max<std::size_t>(max_points, 2));
  for (std::size_t p = 0; p < points; ++p) {
    // Evenly spaced order statistics, always including the smallest and the largest.
    const std::size_t i = points == 1 ? n - 1 : p * (n - 1) / (points - 1);
    out.emplace_back(values[i], static_cast<double>(i + 1) / static_cast<double>(n));
  }
  return out;
}

}  // namespace calibench::validate
