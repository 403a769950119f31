// The JSON form of a domain comparison (`calibench compare-domains --json`): settings, each
// statistic's comparison, every dataset's frames and summaries.
#include "calibench/validate/domain_stats.hpp"

#include <cmath>

#include <nlohmann/json.hpp>

#include "calibench/core/version.hpp"

namespace calibench::validate {

namespace {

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

}  // namespace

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
