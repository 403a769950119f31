#pragma once
// Template implementations for stats.hpp.
#include <algorithm>
#include <cmath>

namespace calibench::validate {

template <typename Cdf>
TestResult ks_one_sample(std::vector<double> data, Cdf cdf) {
  TestResult r;
  if (data.empty()) return r;
  std::sort(data.begin(), data.end());
  const double n = static_cast<double>(data.size());
  double d = 0;
  for (std::size_t i = 0; i < data.size(); ++i) {
    const double f = cdf(data[i]);
    d = std::max({d, (static_cast<double>(i) + 1) / n - f, f - static_cast<double>(i) / n});
  }
  r.statistic = d;
  const double sn = std::sqrt(n);
  r.p_value = kolmogorov_survival((sn + 0.12 + 0.11 / sn) * d);
  return r;
}

}  // namespace calibench::validate
