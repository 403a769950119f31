#include "calibench/validate/summary.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <tuple>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/version.hpp"

namespace calibench::validate {

using nlohmann::json;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

json number(double v) {
  return std::isfinite(v) ? json(v) : json(nullptr);
}
json pair_json(const std::pair<double, double>& p) {
  return json::array({number(p.first), number(p.second)});
}
json opt_str(const std::optional<std::string>& s) {
  return s ? json(*s) : json(nullptr);
}
json opt_num(const std::optional<double>& v) {
  return v ? number(*v) : json(nullptr);
}

// Group identity; varied value -inf stands for "no axis" so that it sorts first.
using GroupKey =
    std::tuple<std::string, std::string, std::string, std::string, std::string, double>;
GroupKey group_key(const TrialRecord& r) {
  return {r.dataset,
          r.method,
          r.range,
          r.protocol,
          r.varied_param.value_or(""),
          r.varied_value.value_or(-std::numeric_limits<double>::infinity())};
}
using GapKey = std::tuple<std::string, std::string, std::string, std::string, double>;
GapKey gap_key(const TrialRecord& r) {
  return {r.method, r.range, r.protocol, r.varied_param.value_or(""),
          r.varied_value.value_or(-std::numeric_limits<double>::infinity())};
}

std::vector<InitBin> bin_by_init(const std::vector<double>& init, const std::vector<double>& err,
                                 int bins) {
  std::vector<InitBin> out;
  if (init.empty() || bins < 1) return out;
  const double hi = *std::max_element(init.begin(), init.end());
  const double lo = 0.0;
  const double width = hi > lo ? (hi - lo) / bins : 1.0;
  std::vector<std::vector<double>> members(static_cast<std::size_t>(bins));
  for (std::size_t i = 0; i < init.size(); ++i) {
    long k = static_cast<long>(std::floor((init[i] - lo) / width));
    k = std::clamp<long>(k, 0, bins - 1);
    members[static_cast<std::size_t>(k)].push_back(err[i]);
  }
  for (int b = 0; b < bins; ++b) {
    InitBin bin;
    bin.init_lo = lo + b * width;
    bin.init_hi = lo + (b + 1) * width;
    const auto& m = members[static_cast<std::size_t>(b)];
    bin.n = m.size();
    bin.mean = mean(m);
    bin.median = median(m);
    out.push_back(bin);
  }
  return out;
}

std::vector<double> rounded(std::vector<double> v) {
  for (double& x : v) x = std::round(x * 1e6) / 1e6;
  return v;
}

json hist_json(const Histogram& h) {
  return {{"lo", number(h.lo)}, {"hi", number(h.hi)}, {"counts", h.counts}};
}
json cdf_json(const std::vector<std::pair<double, double>>& c) {
  json a = json::array();
  for (const auto& [v, f] : c) a.push_back(json::array({v, f}));
  return a;
}
json bins_json(const std::vector<InitBin>& bins) {
  json a = json::array();
  for (const auto& b : bins)
    a.push_back({{"init_lo", b.init_lo},
                 {"init_hi", b.init_hi},
                 {"n", b.n},
                 {"mean", number(b.mean)},
                 {"median", number(b.median)}});
  return a;
}

// One group's samples, gathered from its records in key order.
struct GroupSamples {
  std::vector<double> rot, trans, trans_diff, init_rot, init_trans, secs, init_rot_ok,
      init_trans_ok, rot_cons, trans_cons;
  std::vector<double> axis[6];
  std::vector<std::size_t> successes;  // per success threshold
  std::size_t n_failed = 0;
  // Stage errors by stage name, in the order of first appearance.
  std::vector<std::string> stage_names;
  std::map<std::string, std::array<std::vector<double>, 3>> stage_values;
};

GroupSamples collect_group_samples(const std::vector<const TrialRecord*>& members,
                                   const SummarySettings& settings) {
  GroupSamples s;
  s.successes.assign(settings.success_thresholds.size(), 0);
  for (const TrialRecord* r : members) {
    s.init_rot.push_back(r->init_rot_err_deg);
    s.init_trans.push_back(r->init_trans_err_cm);
    s.secs.push_back(r->seconds);
    // A failure has no estimate: it is counted, and left out of the error statistics; the
    // conservative statistics count it with its initial error.
    s.rot_cons.push_back(r->ok ? r->rot_err_deg : r->init_rot_err_deg);
    s.trans_cons.push_back(r->ok ? r->trans_err_cm : r->init_trans_err_cm);
    if (!r->ok) {
      ++s.n_failed;
      continue;
    }
    s.rot.push_back(r->rot_err_deg);
    s.trans.push_back(r->trans_err_cm);
    s.trans_diff.push_back(r->trans_diff_cm);
    s.init_rot_ok.push_back(r->init_rot_err_deg);
    s.init_trans_ok.push_back(r->init_trans_err_cm);
    const AxisErrors& a = r->axis_err;
    const double comps[6] = {a.x_cm, a.y_cm, a.z_cm, a.roll_deg, a.pitch_deg, a.yaw_deg};
    for (int k = 0; k < 6; ++k) s.axis[k].push_back(std::abs(comps[k]));
    for (const StageRecord& st : r->stages) {
      auto [it, added] = s.stage_values.try_emplace(st.name);
      if (added) s.stage_names.push_back(st.name);
      it->second[0].push_back(st.rot_err_deg);
      // Stages of records older than metrics v2 carry no pose: no |t(E)| (NaN), skipped.
      if (std::isfinite(st.trans_err_cm)) it->second[1].push_back(st.trans_err_cm);
      it->second[2].push_back(st.seconds);
    }
    for (std::size_t t = 0; t < settings.success_thresholds.size(); ++t)
      if (r->rot_err_deg <= settings.success_thresholds[t].rotation_deg &&
          r->trans_err_cm <= settings.success_thresholds[t].translation_cm)
        ++s.successes[t];
  }
  return s;
}

GroupSummary summarize_group(const std::vector<const TrialRecord*>& members,
                             const SummarySettings& settings) {
  GroupSummary g;
  const TrialRecord& first = *members.front();
  g.dataset = first.dataset;
  g.domain = first.domain;
  g.method = first.method;
  g.range = first.range;
  g.protocol = first.protocol;
  g.varied_param = first.varied_param;
  g.varied_value = first.varied_value;
  g.n = members.size();
  const GroupSamples s = collect_group_samples(members, settings);
  g.n_failed = s.n_failed;
  g.rot_deg = compute_stats(s.rot, settings.stats);
  g.trans_cm = compute_stats(s.trans, settings.stats);
  g.trans_diff_cm = compute_stats(s.trans_diff, settings.stats);
  g.rot_deg_conservative = compute_stats(s.rot_cons, settings.stats);
  g.trans_cm_conservative = compute_stats(s.trans_cons, settings.stats);
  g.init_rot_deg = compute_stats(s.init_rot, settings.stats);
  g.init_trans_cm = compute_stats(s.init_trans, settings.stats);
  g.init_rot_deg_ok = compute_stats(s.init_rot_ok, settings.stats);
  g.init_trans_cm_ok = compute_stats(s.init_trans_ok, settings.stats);
  g.seconds = compute_stats(s.secs, settings.stats);
  for (int k = 0; k < 6; ++k) g.axis_abs[k] = compute_stats(s.axis[k], settings.stats);
  for (std::size_t t = 0; t < settings.success_thresholds.size(); ++t)
    g.success.emplace_back(settings.success_thresholds[t].label(),
                           static_cast<double>(s.successes[t]) / static_cast<double>(g.n));
  const double rot_hi =
      s.rot.empty() ? 1.0 : std::max(1e-9, *std::max_element(s.rot.begin(), s.rot.end()));
  const double trans_hi =
      s.trans.empty() ? 1.0 : std::max(1e-9, *std::max_element(s.trans.begin(), s.trans.end()));
  g.rot_hist = histogram(s.rot, 0.0, rot_hi, settings.histogram_bins);
  g.trans_hist = histogram(s.trans, 0.0, trans_hi, settings.histogram_bins);
  g.rot_cdf = ecdf(s.rot, settings.ecdf_points);
  g.trans_cdf = ecdf(s.trans, settings.ecdf_points);
  g.rot_by_init = bin_by_init(s.init_rot_ok, s.rot, settings.init_bins);
  g.trans_by_init = bin_by_init(s.init_trans_ok, s.trans, settings.init_bins);
  for (const std::string& name : s.stage_names) {
    const auto& v = s.stage_values.at(name);
    g.stages.push_back({name, compute_stats(v[0], settings.stats),
                        compute_stats(v[1], settings.stats), compute_stats(v[2], settings.stats)});
  }
  return g;
}

// Gaps: pool all sim datasets against all real datasets, per (method, range, protocol,
// varied value), successful trials only.
std::vector<GapSummary> sim_real_gaps(const std::vector<TrialRecord>& records,
                                      const SummarySettings& settings) {
  struct Pool {
    std::vector<double> rot[2], trans[2];  // [0] sim, [1] real
    const TrialRecord* any = nullptr;
  };
  std::map<GapKey, Pool> pools;
  for (const auto& r : records) {
    if (!r.ok) continue;
    Pool& p = pools[gap_key(r)];
    p.any = &r;
    const int side = r.domain == "real" ? 1 : 0;
    p.rot[side].push_back(r.rot_err_deg);
    p.trans[side].push_back(r.trans_err_cm);
  }
  std::vector<GapSummary> gaps;
  for (const auto& [key, p] : pools) {
    for (int metric = 0; metric < 2; ++metric) {
      const auto& sim = metric == 0 ? p.rot[0] : p.trans[0];
      const auto& real = metric == 0 ? p.rot[1] : p.trans[1];
      if (sim.empty() || real.empty()) continue;
      GapSummary g;
      g.method = p.any->method;
      g.range = p.any->range;
      g.protocol = p.any->protocol;
      g.varied_param = p.any->varied_param;
      g.varied_value = p.any->varied_value;
      g.metric = metric == 0 ? "rot_deg" : "trans_cm";
      g.n_sim = sim.size();
      g.n_real = real.size();
      g.median_sim = median(sim);
      g.median_real = median(real);
      g.median_diff = g.median_real - g.median_sim;
      g.median_diff_ci = bootstrap_median_diff_ci(real, sim, settings.stats);
      const double ms = mean(sim);
      g.ratio_of_means = ms > 0 ? mean(real) / ms : kNaN;
      // The rank tests see the errors rounded to 1e-6 (deg or cm): a point mass such as the
      // fixed protocol's initial error differs between trials only by rounding noise and by
      // KITTI's Tr being orthonormal to ~1e-7 only, which would otherwise read as a
      // "significant" difference of a millionth of a degree.
      g.ks_p = ks_two_sample(rounded(sim), rounded(real)).p_value;
      g.mannwhitney_p = mann_whitney_u(rounded(sim), rounded(real)).p_value;
      gaps.push_back(std::move(g));
    }
  }
  return gaps;
}

json summary_provenance(const std::vector<TrialRecord>& records, const SummarySettings& settings) {
  std::size_t n_recomputed = 0;
  for (const auto& r : records) n_recomputed += r.recomputed ? 1 : 0;
  return {{"calibench_version", version()},
          {"metrics_version", kMetricsVersion},
          {"metrics", metrics_definitions()},
          {"n_records", records.size()},
          {"n_records_recomputed", n_recomputed},
          {"bootstrap_resamples", settings.stats.bootstrap_resamples},
          {"bootstrap_seed", settings.stats.seed},
          {"confidence", settings.stats.confidence}};
}

}  // namespace

Summary compute_summary(std::vector<TrialRecord> records, const SummarySettings& settings) {
  std::sort(records.begin(), records.end(),
            [](const TrialRecord& a, const TrialRecord& b) { return a.key < b.key; });
  std::map<GroupKey, std::vector<const TrialRecord*>> groups;
  for (const auto& r : records) groups[group_key(r)].push_back(&r);

  Summary summary;
  for (const auto& [key, members] : groups)
    summary.groups.push_back(summarize_group(members, settings));
  summary.gaps = sim_real_gaps(records, settings);
  summary.provenance = summary_provenance(records, settings);
  return summary;
}

json metrics_definitions() {
  return {{"rot_deg", "geodesic angle of R_E, E = T_est * T_gt^-1 (degrees)"},
          {"trans_cm", "|t(E)|, the translation of E = T_est * T_gt^-1 (centimetres; "
                       "LCCNet's evaluate_calib.py)"},
          {"trans_diff_cm", "|t_est - t_gt| (centimetres); differs from |t(E)| by the "
                            "rotated lever arm (R_E - I) t_gt"},
          {"conservative", "mean over every trial, a failed trial counted with its initial "
                           "error"}};
}

json to_json(const Stats& s) {
  return {{"n", s.n},
          {"mean", number(s.mean)},
          {"median", number(s.median)},
          {"std", number(s.std)},
          {"rmse", number(s.rmse)},
          {"p5", number(s.p5)},
          {"p25", number(s.p25)},
          {"p75", number(s.p75)},
          {"p95", number(s.p95)},
          {"max", number(s.max)},
          {"mean_ci", pair_json(s.mean_ci)},
          {"median_ci", pair_json(s.median_ci)}};
}

namespace {
json stages_json(const std::vector<StageSummary>& stages) {
  json out = json::array();
  for (const StageSummary& st : stages)
    out.push_back({{"name", st.name},
                   {"rot_deg", to_json(st.rot_deg)},
                   {"trans_cm", to_json(st.trans_cm)},
                   {"seconds", to_json(st.seconds)}});
  return out;
}
}  // namespace

json to_json(const Summary& summary) {
  json groups = json::array();
  static const char* kAxis[6] = {"x_cm", "y_cm", "z_cm", "roll_deg", "pitch_deg", "yaw_deg"};
  for (const auto& g : summary.groups) {
    json success = json::object();
    for (const auto& [label, rate] : g.success) success[label] = rate;
    json axis = json::object();
    for (int k = 0; k < 6; ++k) axis[kAxis[k]] = to_json(g.axis_abs[k]);
    groups.push_back(
        {{"dataset", g.dataset},
         {"domain", g.domain},
         {"method", g.method},
         {"range", g.range},
         {"protocol", g.protocol},
         {"varied_param", opt_str(g.varied_param)},
         {"varied_value", opt_num(g.varied_value)},
         {"n", g.n},
         {"n_failed", g.n_failed},
         {"failure_rate", g.failure_rate()},
         {"rot_deg", to_json(g.rot_deg)},
         {"trans_cm", to_json(g.trans_cm)},
         {"trans_diff_cm", to_json(g.trans_diff_cm)},
         {"rot_deg_conservative", to_json(g.rot_deg_conservative)},
         {"trans_cm_conservative", to_json(g.trans_cm_conservative)},
         {"init_rot_deg", to_json(g.init_rot_deg)},
         {"init_trans_cm", to_json(g.init_trans_cm)},
         {"init_rot_deg_ok", to_json(g.init_rot_deg_ok)},
         {"init_trans_cm_ok", to_json(g.init_trans_cm_ok)},
         {"success", success},
         {"axis_abs", axis},
         {"seconds", to_json(g.seconds)},
         {"hist", {{"rot_deg", hist_json(g.rot_hist)}, {"trans_cm", hist_json(g.trans_hist)}}},
         {"cdf", {{"rot_deg", cdf_json(g.rot_cdf)}, {"trans_cm", cdf_json(g.trans_cdf)}}},
         {"binned_by_init",
          {{"rot_deg", bins_json(g.rot_by_init)}, {"trans_cm", bins_json(g.trans_by_init)}}},
         {"stages", stages_json(g.stages)}});
  }
  json gaps = json::array();
  for (const auto& g : summary.gaps)
    gaps.push_back({{"method", g.method},
                    {"range", g.range},
                    {"protocol", g.protocol},
                    {"varied_param", opt_str(g.varied_param)},
                    {"varied_value", opt_num(g.varied_value)},
                    {"metric", g.metric},
                    {"n_sim", g.n_sim},
                    {"n_real", g.n_real},
                    {"median_sim", number(g.median_sim)},
                    {"median_real", number(g.median_real)},
                    {"median_diff", number(g.median_diff)},
                    {"median_diff_ci", pair_json(g.median_diff_ci)},
                    {"ratio_of_means", number(g.ratio_of_means)},
                    {"ks_p", number(g.ks_p)},
                    {"mannwhitney_p", number(g.mannwhitney_p)}});
  return {{"groups", groups}, {"gaps", gaps}, {"provenance", summary.provenance}};
}

void write_summary(const fs::path& results_dir, const Summary& summary) {
  write_file_atomic(results_dir / "summary.json", to_json(summary).dump(2) + "\n");
}

json read_summary_json(const fs::path& results_dir) {
  const fs::path file = results_dir / "summary.json";
  if (!fs::exists(file))
    throw DataError(file.string(), "no summary.json (run `calibench summarize`)");
  try {
    return json::parse(read_file(file));
  } catch (const json::exception& e) {
    throw DataError(file.string(), fmt::format("not valid JSON: {}", e.what()));
  }
}

Summary summarize_folder(const fs::path& results_dir) {
  SummarySettings settings;
  json provenance = json::object();
  if (fs::exists(results_dir / "manifest.json")) {
    const Manifest m = read_manifest(results_dir);
    if (m.spec.is_object() && m.spec.contains("success_thresholds")) {
      settings.success_thresholds.clear();
      for (const auto& t : m.spec["success_thresholds"])
        settings.success_thresholds.push_back(SuccessThreshold::parse(t.get<std::string>()));
    }
    provenance = {{"calibench_version", m.calibench_version},
                  {"seed", m.seed},
                  {"machine", m.machine},
                  {"started_utc", m.started_utc},
                  {"finished_utc", m.finished_utc ? json(*m.finished_utc) : json(nullptr)},
                  {"complete", m.complete},
                  {"shard", m.shard ? json(*m.shard) : json(nullptr)},
                  {"n_trials_expected", m.n_trials_expected}};
    if (!m.method_provenance.empty()) provenance["method_provenance"] = m.method_provenance;
  }
  Summary s = compute_summary(read_records(results_dir), settings);
  for (const auto& [k, v] : provenance.items()) s.provenance[k] = v;
  return s;
}

}  // namespace calibench::validate
