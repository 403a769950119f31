// Domain statistics of datasets (evenly spaced frames, summaries, pooled histograms) and the
// sim-vs-real comparison of compare_domains. The per-frame statistics are in
// domain_sensor_stats.cpp and domain_frame_stats.cpp, histograms in domain_histogram.cpp.
#include "calibench/validate/domain_stats.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "calibench/core/error.hpp"

namespace calibench::validate {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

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

}  // namespace calibench::validate
