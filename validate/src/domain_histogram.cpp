// Histograms and the distances between two distributions (Wasserstein-1, Kolmogorov-Smirnov),
// binned or from samples.
#include "calibench/validate/domain_stats.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <fmt/format.h>

#include "calibench/core/error.hpp"

namespace calibench::validate {

namespace {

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

}  // namespace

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

}  // namespace calibench::validate
