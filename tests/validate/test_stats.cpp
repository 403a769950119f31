// Tests of the validator's statistics: descriptives, Mann-Whitney U and KS against hand and
// scipy values, their rejection rates, bootstrap coverage, histograms and ECDFs, and the
// sim-to-real gaps that compute_summary derives from them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "calibench/core/random.hpp"
#include "calibench/validate/record.hpp"
#include "calibench/validate/stats.hpp"
#include "calibench/validate/summary.hpp"
#include "validate_fixtures.hpp"

namespace calibench::validate {
namespace {

// Two-sided exact binomial test p-value of k successes in n at rate p.
double binomial_two_sided_p(int k, int n, double p) {
  auto logpmf = [&](int i) {
    return std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) +
           i * std::log(p) + (n - i) * std::log1p(-p);
  };
  const double pk = std::exp(logpmf(k));
  double total = 0;
  for (int i = 0; i <= n; ++i) {
    const double pi = std::exp(logpmf(i));
    if (pi <= pk * (1 + 1e-9)) total += pi;
  }
  return std::min(1.0, total);
}

// --- statistics ------------------------------------------------------------------------

TEST(Stats, HandComputedDescriptives) {
  const Stats s = compute_stats({5, 1, 4, 2, 3});
  EXPECT_EQ(s.n, 5u);
  EXPECT_DOUBLE_EQ(s.mean, 3.0);
  EXPECT_DOUBLE_EQ(s.median, 3.0);
  EXPECT_NEAR(s.std, std::sqrt(2.5), 1e-12);
  EXPECT_NEAR(s.rmse, std::sqrt(11.0), 1e-12);
  EXPECT_NEAR(s.p5, 1.2, 1e-12);  // type 7: 1 + 0.05 * 4 * (2 - 1)
  EXPECT_NEAR(s.p25, 2.0, 1e-12);
  EXPECT_NEAR(s.p75, 4.0, 1e-12);
  EXPECT_NEAR(s.p95, 4.8, 1e-12);
  EXPECT_DOUBLE_EQ(s.max, 5.0);
  EXPECT_LE(s.mean_ci.first, s.mean);
  EXPECT_GE(s.mean_ci.second, s.mean);
  EXPECT_DOUBLE_EQ(median({4, 1, 3, 2}), 2.5);
  const Stats empty = compute_stats({});
  EXPECT_EQ(empty.n, 0u);
  EXPECT_TRUE(std::isnan(empty.mean));
  // Same seed, same CI.
  const Stats again = compute_stats({5, 1, 4, 2, 3});
  EXPECT_EQ(again.median_ci, s.median_ci);
}

TEST(Stats, MannWhitneyAndKsHandCases) {
  // scipy.stats.mannwhitneyu([1,2,3],[4,5,6], method='asymptotic'): U = 0, p = 0.080856.
  const TestResult mw = mann_whitney_u({1, 2, 3}, {4, 5, 6});
  EXPECT_DOUBLE_EQ(mw.statistic, 0.0);
  EXPECT_NEAR(mw.p_value, 0.080856, 1e-5);
  // Ties: [1,2,2,3] vs [2,3,3,4]: ranks of a are 1, 3, 3, 6 (average ranks), so
  // U = 13 - 4 * 5 / 2 = 3 (pairs with a > b, ties counted one half).
  EXPECT_DOUBLE_EQ(mann_whitney_u({1, 2, 2, 3}, {2, 3, 3, 4}).statistic, 3.0);
  EXPECT_DOUBLE_EQ(mann_whitney_u({1, 1}, {1, 1}).p_value, 1.0);
  // Disjoint samples: D = 1; identical samples: D = 0, p = 1.
  EXPECT_DOUBLE_EQ(ks_two_sample({1, 2, 3}, {4, 5, 6}).statistic, 1.0);
  const TestResult same = ks_two_sample({1, 2, 3, 4}, {1, 2, 3, 4});
  EXPECT_DOUBLE_EQ(same.statistic, 0.0);
  EXPECT_DOUBLE_EQ(same.p_value, 1.0);
  // Kolmogorov distribution: Q(1.36) = 0.0505 (the 5% critical value), Q(1.63) = 0.0098.
  EXPECT_NEAR(kolmogorov_survival(1.36), 0.0495, 1e-3);
  EXPECT_NEAR(kolmogorov_survival(1.63), 0.0098, 1e-3);
}

TEST(Stats, GapTestsSameVersusShiftedDistributions) {
  // Same distribution: p-values are uniform, so about 5% fall below 0.05.
  Rng rng(7);
  int ks_reject = 0, mw_reject = 0;
  const int reps = 300;
  for (int r = 0; r < reps; ++r) {
    std::vector<double> a(60), b(60);
    for (double& v : a) v = rng.normal(1.0, 0.5);
    for (double& v : b) v = rng.normal(1.0, 0.5);
    ks_reject += ks_two_sample(a, b).p_value < 0.05;
    mw_reject += mann_whitney_u(a, b).p_value < 0.05;
  }
  // The asymptotic KS p-value is conservative for n = 60 (rejects somewhat less than 5%);
  // test that neither test rejects too often (binomial test at 0.001 against 5%).
  EXPECT_GT(binomial_two_sided_p(std::max(mw_reject, 15), reps, 0.05), 0.001) << mw_reject;
  EXPECT_GT(binomial_two_sided_p(std::max(ks_reject, 15), reps, 0.05), 0.001) << ks_reject;
  EXPECT_GT(mw_reject, 3);
  // Shifted by one sigma: both reject essentially always.
  std::vector<double> a(100), b(100);
  for (double& v : a) v = rng.normal(1.0, 0.5);
  for (double& v : b) v = rng.normal(1.5, 0.5);
  EXPECT_LT(ks_two_sample(a, b).p_value, 1e-4);
  EXPECT_LT(mann_whitney_u(a, b).p_value, 1e-4);

  // Through compute_summary: sim and real records of one method and range.
  auto record = [](const std::string& domain, int i, double rot, double trans) {
    TrialRecord r;
    r.dataset = domain == "sim" ? "synthetic" : "kitti";
    r.domain = domain;
    r.frame = std::to_string(i);
    r.method = "m";
    r.range = "10deg/0.5m";
    r.protocol = "uniform";
    r.rot_err_deg = rot;
    r.trans_err_cm = trans;
    r.key = trial_key(r.dataset, r.frame, r.method, r.range, r.protocol, "-", 0);
    return r;
  };
  for (double shift : {0.0, 2.0}) {
    std::vector<TrialRecord> records;
    Rng g(11);
    std::vector<double> rot_sim, rot_real, trans_sim, trans_real;
    for (int i = 0; i < 200; ++i) {
      rot_sim.push_back(g.uniform(0, 2));
      trans_sim.push_back(g.uniform(0, 4));
      records.push_back(record("sim", i, rot_sim.back(), trans_sim.back()));
    }
    for (int i = 0; i < 200; ++i) {
      rot_real.push_back(g.uniform(0, 2) + shift);
      trans_real.push_back(2 * g.uniform(0, 4));
      records.push_back(record("real", i, rot_real.back(), trans_real.back()));
    }
    const Summary s = compute_summary(records);
    ASSERT_EQ(s.groups.size(), 2u);
    ASSERT_EQ(s.gaps.size(), 2u);
    const GapSummary& rot = s.gaps[0].metric == "rot_deg" ? s.gaps[0] : s.gaps[1];
    const GapSummary& trans = s.gaps[0].metric == "rot_deg" ? s.gaps[1] : s.gaps[0];
    EXPECT_EQ(rot.n_sim, 200u);
    EXPECT_LE(rot.median_diff_ci.first, shift + 0.0);
    EXPECT_GE(rot.median_diff_ci.second, shift - 0.0);
    EXPECT_NEAR(rot.median_diff, shift, 0.3);
    EXPECT_NEAR(rot.ratio_of_means, mean(rot_real) / mean(rot_sim), 1e-12);
    EXPECT_NEAR(rot.ratio_of_means, (1.0 + shift) / 1.0, 0.4);
    EXPECT_NEAR(rot.median_diff, median(rot_real) - median(rot_sim), 1e-12);
    if (shift == 0.0) {
      EXPECT_GT(rot.ks_p, 0.001);
      EXPECT_GT(rot.mannwhitney_p, 0.001);
    } else {
      EXPECT_LT(rot.ks_p, 1e-6);
      EXPECT_LT(rot.mannwhitney_p, 1e-6);
    }
    // Translation: real is the sim distribution scaled by 2 in both runs.
    EXPECT_NEAR(trans.ratio_of_means, mean(trans_real) / mean(trans_sim), 1e-12);
    EXPECT_NEAR(trans.ratio_of_means, 2.0, 0.4);
    EXPECT_NEAR(trans.median_sim, median(trans_sim), 1e-12);
    EXPECT_LT(trans.mannwhitney_p, 1e-6);
  }
}

TEST(Stats, BootstrapIntervalsCoverTheTruthAtTheirNominalRate) {
  // Exponential(1) samples of n = 80: true mean 1, true median ln 2. Over 300 seeds each 95%
  // interval should cover the truth about 285 times. The percentile bootstrap undercovers a
  // little at this n for a skewed law, so the test is two-sided at significance 0.001
  // against 93% (a real defect, e.g. a 68% interval, fails by a wide margin).
  const int reps = 300;
  int cover_mean = 0, cover_median = 0;
  StatsSettings settings;
  settings.bootstrap_resamples = 400;
  for (int r = 0; r < reps; ++r) {
    Rng rng(1000 + r);
    std::vector<double> x(80);
    for (double& v : x) v = -std::log(1.0 - rng.uniform());
    settings.seed = 77 + r;
    const Stats s = compute_stats(x, settings);
    cover_mean += s.mean_ci.first <= 1.0 && 1.0 <= s.mean_ci.second;
    cover_median += s.median_ci.first <= std::log(2.0) && std::log(2.0) <= s.median_ci.second;
  }
  EXPECT_GT(binomial_two_sided_p(cover_mean, reps, 0.93), 0.001) << cover_mean;
  EXPECT_GT(binomial_two_sided_p(cover_median, reps, 0.93), 0.001) << cover_median;
  EXPECT_GE(cover_mean, 270);
  EXPECT_GE(cover_median, 270);
}

TEST(Stats, HistogramAndEcdf) {
  const Histogram h = histogram({0.1, 0.2, 0.6, 0.9, 1.0, 5.0}, 0.0, 1.0, 2);
  ASSERT_EQ(h.counts.size(), 2u);
  EXPECT_EQ(h.counts[0], 2u);
  EXPECT_EQ(h.counts[1], 4u);  // 1.0 and the clamped 5.0 land in the last bin
  const auto c = ecdf({3, 1, 2, 4}, 200);
  ASSERT_EQ(c.size(), 4u);
  EXPECT_DOUBLE_EQ(c.front().first, 1.0);
  EXPECT_DOUBLE_EQ(c.front().second, 0.25);
  EXPECT_DOUBLE_EQ(c.back().second, 1.0);
}

}  // namespace
}  // namespace calibench::validate
