// Sections made of tables: 1 paper-style table, 3 per-axis errors and success rates, 4 the
// sim-vs-real gap, 7 runtime, 8 provenance.
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>
#include <tuple>

#include <fmt/format.h>

#include "calibench/core/version.hpp"
#include "context.hpp"

namespace calibench::reports {

std::string metric_label(const std::string& metric) {
  if (metric == "rot_deg") return "rotation error (°)";
  if (metric == "trans_cm") return "translation error (cm)";
  if (metric == "seconds") return "time per trial (s)";
  return metric;
}

namespace {

struct RowKey {
  std::string run, method, range, protocol;
  bool operator<(const RowKey& o) const {
    return std::tie(run, method, range, protocol) < std::tie(o.run, o.method, o.range, o.protocol);
  }
};

// Non-varied groups by (run, method, range, protocol) and domain, in model order.
std::vector<std::pair<RowKey, std::map<std::string, const GroupRef*>>> main_rows(
    const ReportModel& m) {
  std::vector<std::pair<RowKey, std::map<std::string, const GroupRef*>>> rows;
  std::map<RowKey, std::size_t> at;
  for (const GroupRef& g : m.groups) {
    if (g.varied()) continue;
    const RowKey key{g.run, g.method(), g.range(), g.protocol()};
    auto it = at.find(key);
    if (it == at.end()) {
      it = at.emplace(key, rows.size()).first;
      rows.push_back({key, {}});
    }
    auto& by_domain = rows[it->second].second;
    if (!by_domain.count(g.domain())) by_domain[g.domain()] = &g;
  }
  return rows;
}

std::string literature_text(const ReportContext& ctx, const std::string& method,
                            const std::string& kind) {
  std::string out;
  for (const PublishedEntry* e : ctx.published.for_method(method, kind)) {
    if (!out.empty()) out += "; ";
    out += fmt::format("{}° / {} cm @ {} [{}]", format_number(e->rot_deg),
                       format_number(e->trans_cm), e->range, e->source);
  }
  return out.empty() ? "–" : out;
}

// The spec entry of a method label in a run's manifest, or null.
const json* spec_entry(const ReportModel& m, const std::string& run, const std::string& method) {
  for (const ResultsFolder* f : m.runs) {
    if (f->label != run || !f->manifest.is_object() || !f->manifest.contains("spec")) continue;
    const json& spec = f->manifest["spec"];
    if (!spec.is_object() || !spec.contains("methods") || !spec["methods"].is_array()) continue;
    for (const json& e : spec["methods"])
      if (e.is_object() && e.value("label", std::string()) == method) return &e;
  }
  return nullptr;
}

// Whether the manifest's spec lets a method label see the decalibration range.
bool knows_range(const ReportModel& m, const std::string& run, const std::string& method) {
  const json* e = spec_entry(m, run, method);
  return e != nullptr && e->value("knows_range", false);
}

// The `profile` a method label's spec entry sets in its settings (Calib-Anything: calibench or
// paper), or "" when it sets none and the method ran its default.
std::string spec_profile(const ReportModel& m, const std::string& run, const std::string& method) {
  const json* e = spec_entry(m, run, method);
  if (e == nullptr || !e->contains("settings") || !(*e)["settings"].is_object()) return "";
  const json& settings = (*e)["settings"];
  return settings.contains("profile") && settings["profile"].is_string()
             ? settings["profile"].get<std::string>()
             : "";
}

// A JSON value as the YAML flow text a spec would hold it in: {search: {schedule: x}}.
std::string flow_text(const json& v) {
  std::string out;
  if (v.is_object()) {
    for (const auto& [key, item] : v.items())
      out += (out.empty() ? "" : ", ") + key + ": " + flow_text(item);
    return "{" + out + "}";
  }
  if (v.is_array()) {
    for (const json& item : v) out += (out.empty() ? "" : ", ") + flow_text(item);
    return "[" + out + "]";
  }
  return v.is_string() ? v.get<std::string>() : v.dump();
}

// The settings a spec entry gives besides its profile and where it runs (weights, device,
// threads: provenance has those), e.g. the demo's faster Calib-Anything schedule
// {search: {rounds_samples: 800, schedule: random-rounds}}; "" when none.
std::string spec_other_settings(const ReportModel& m, const std::string& run,
                                const std::string& method) {
  const json* e = spec_entry(m, run, method);
  if (e == nullptr || !e->contains("settings") || !(*e)["settings"].is_object()) return "";
  json rest = (*e)["settings"];
  for (const char* key : {"profile", "weights", "device", "threads"}) rest.erase(key);
  return rest.empty() ? "" : flow_text(rest);
}

std::string table2_html(ReportContext& ctx) {
  const ReportModel& m = ctx.model;
  Table t;
  t.id = "table2";
  t.title = "Table 2: calibench beside the literature";
  t.caption =
      "Laid out as the seed study's Table 2. Published: the figures each paper published, "
      "as the seed study quotes them, with their range. Re-run: the seed study's own re-run of "
      "the public code. calibench: mean over trials with its 95% bootstrap CI, at the range "
      "and protocol the row names; translation |t(E)| and rotation angle of E = T_est T_gt^-1, "
      "the papers' metrics. Failed trials are left out of those means and counted in the "
      "failure rate; the conservative mean counts each failed trial with its initial error.";
  t.columns = {{"Method", "method"},
               {"Range", "published_range", 3, false, "Published"},
               {"t (cm)", "published_trans_cm", 4, false, "Published"},
               {"r (°)", "published_rot_deg", 4, false, "Published"},
               {"Range", "rerun_range", 3, false, "Re-run (seed study)"},
               {"t (cm)", "rerun_trans_cm", 4, false, "Re-run (seed study)"},
               {"r (°)", "rerun_rot_deg", 4, false, "Re-run (seed study)"},
               {"Range", "range", 3, false, "calibench"},
               {"Protocol", "protocol", 3, false, "calibench"}};
  if (m.multi_run()) t.columns.push_back({"Run", "run", 3, false, "calibench"});
  for (const std::string& d : m.domains) {
    const std::string grp =
        d == "sim" ? "calibench, synthetic" : d == "real" ? "calibench, real KITTI" : d;
    t.columns.push_back({"n", d + "_n", 6, false, grp});
    t.columns.push_back({"t mean (cm)", d + "_trans_mean_cm", 3, true, grp});
    t.columns.push_back({"r mean (°)", d + "_rot_mean_deg", 3, true, grp});
    t.columns.push_back({"failed (%)", d + "_failed_pct", 3, false, grp});
    t.columns.push_back({"conservative t (cm)", d + "_trans_conservative_mean_cm", 3, false, grp});
    t.columns.push_back({"conservative r (°)", d + "_rot_conservative_mean_deg", 3, false, grp});
  }
  t.columns.push_back({"Note", "note"});
  std::vector<std::string> seeing;
  for (const auto& [key, by_domain] : main_rows(m)) {
    std::vector<Cell> row{Cell::str(key.method)};
    for (const char* kind : {"published", "rerun"}) {
      const PublishedEntry* e = ctx.published.table2(key.method, kind);
      row.push_back(Cell::str(e ? e->range : "–"));
      // The literature's figures as printed there (no padding to a fixed precision).
      row.push_back(Cell::str(e ? fmt::format("{:g}", e->trans_cm) : "–"));
      row.push_back(Cell::str(e ? fmt::format("{:g}", e->rot_deg) : "–"));
      for (std::size_t k = row.size() - 3; k < row.size(); ++k) row[k].css = "litnum";
    }
    row.push_back(Cell::str(key.range));
    row.push_back(Cell::str(key.protocol));
    if (m.multi_run()) row.push_back(Cell::str(key.run));
    for (const std::string& d : m.domains) {
      auto it = by_domain.find(d);
      if (it == by_domain.end()) {
        for (int i = 0; i < 6; ++i) row.push_back(Cell::str("–"));
        continue;
      }
      const GroupRef& g = *it->second;
      const double n = json_number(*g.g, "n");
      row.push_back(Cell::num(n));
      row.push_back(Cell::num(g.stat("trans_cm", "mean"), g.ci("trans_cm", "mean_ci", 0),
                              g.ci("trans_cm", "mean_ci", 1)));
      row.push_back(Cell::num(g.stat("rot_deg", "mean"), g.ci("rot_deg", "mean_ci", 0),
                              g.ci("rot_deg", "mean_ci", 1)));
      row.push_back(Cell::num(n > 0 ? 100.0 * json_number(*g.g, "n_failed") / n : kNaN));
      row.push_back(Cell::num(g.stat("trans_cm_conservative", "mean")));
      row.push_back(Cell::num(g.stat("rot_deg_conservative", "mean")));
    }
    std::vector<std::string> notes;
    const auto [trained_rot, trained_trans] = m.trained_range(key.run, key.method);
    if (m.starts_outside_trained_range(key.run, key.method, key.range))
      notes.push_back(fmt::format(
          "starts outside the trained range: the first stage was trained for {}deg/{}m",
          format_number(trained_rot), format_number(trained_trans)));
    const PublishedEntry* rerun = ctx.published.table2(key.method, "rerun");
    if (rerun && rerun->range != key.range)
      notes.push_back("not the re-run's range (" + rerun->range + ")");
    if (const std::string profile = spec_profile(m, key.run, key.method); !profile.empty())
      notes.push_back("settings profile: " + profile);
    if (const std::string other = spec_other_settings(m, key.run, key.method); !other.empty())
      notes.push_back("settings: " + other);
    if (knows_range(m, key.run, key.method)) {
      notes.push_back("was told the range (knows_range)");
      if (std::find(seeing.begin(), seeing.end(), key.method) == seeing.end())
        seeing.push_back(key.method);
    }
    std::string note;
    for (const std::string& n : notes) note += (note.empty() ? "" : "; ") + n;
    row.push_back(Cell::str(note.empty() ? "–" : note));
    t.rows.push_back(std::move(row));
  }
  std::string seen;
  for (const std::string& s : seeing) seen += (seen.empty() ? "" : ", ") + s;
  t.caption += seeing.empty()
                   ? " No method was told the decalibration range: each searched or regressed "
                     "over its own configured range (each method's default configuration, "
                     "with its profile where the spec names one; method READMEs)."
                   : " Told the decalibration range of each trial (knows_range: true): " + seen +
                         "; every other method searched its own configured range.";
  return ctx.table(std::move(t), true);
}

}  // namespace

std::string metric_definitions_html() {
  return "<div class=\"metrics\" id=\"metrics\"><b>Metrics.</b> With E = T_est T_gt<sup>-1</sup> "
         "(the residual decalibration in the camera frame): rotation error = the geodesic "
         "angle of R_E; <b>translation error = |t(E)|</b>, the norm of E's translation, as "
         "LCCNet's evaluation and the re-implementations the literature compares against "
         "report it. The translation difference |t_est - t_gt| is kept as a second, named "
         "figure (trans_diff); it differs from |t(E)| by the rotated lever arm "
         "(R_E - I) t_gt.</div>\n";
}

std::string metric_definitions_markdown() {
  return "**Metrics.** With E = T_est T_gt^-1: rotation error = the geodesic angle of R_E; "
         "**translation error = |t(E)|** (as LCCNet's evaluation reports it); the translation "
         "difference |t_est - t_gt| is a second, named figure (trans_diff), which differs from "
         "|t(E)| by the rotated lever arm (R_E - I) t_gt.\n";
}

std::string section_paper_table(ReportContext& ctx) {
  const ReportModel& m = ctx.model;
  std::string table2 = table2_html(ctx);
  Table t;
  t.id = "paper";
  t.title = "Errors per method and decalibration range";
  t.caption =
      "Mean and median over trials, with 95% bootstrap confidence intervals in brackets "
      "(as computed by the validator). Rotation error is the geodesic angle of R_E, "
      "translation error |t(E)| with E = T_est T_gt^-1; the last column of each domain is "
      "the mean translation difference |t_est - t_gt|. Failed trials are excluded here and "
      "counted in the failure rate. The last two columns quote the literature for the same "
      "method, with the range it was measured from and its source (see the list below).";
  t.columns = {{"Method", "method"}, {"Range", "range"}, {"Protocol", "protocol"}};
  if (m.multi_run()) t.columns.push_back({"Run", "run"});
  for (const std::string& d : m.domains) {
    const std::string grp = d == "sim" ? "Synthetic (sim)" : d == "real" ? "Real (KITTI)" : d;
    t.columns.push_back({"n", d + "_n", 6, false, grp});
    t.columns.push_back({"rot mean (°)", d + "_rot_mean_deg", 3, true, grp});
    t.columns.push_back({"rot median (°)", d + "_rot_median_deg", 3, true, grp});
    t.columns.push_back({"trans mean (cm)", d + "_trans_mean_cm", 3, true, grp});
    t.columns.push_back({"trans median (cm)", d + "_trans_median_cm", 3, true, grp});
    t.columns.push_back({"|t_est - t_gt| mean (cm)", d + "_trans_diff_mean_cm", 3, true, grp});
  }
  t.columns.push_back({"Published", "published", 3, false, "Literature"});
  t.columns.push_back({"Independent re-run", "rerun", 3, false, "Literature"});
  for (const auto& [key, by_domain] : main_rows(m)) {
    std::vector<Cell> row{Cell::str(key.method), Cell::str(key.range), Cell::str(key.protocol)};
    if (m.multi_run()) row.push_back(Cell::str(key.run));
    for (const std::string& d : m.domains) {
      auto it = by_domain.find(d);
      if (it == by_domain.end()) {
        for (int i = 0; i < 6; ++i) row.push_back(Cell::str("–"));
        continue;
      }
      const GroupRef& g = *it->second;
      row.push_back(Cell::num(json_number(*g.g, "n")));
      for (const std::string metric : {"rot_deg", "trans_cm"}) {
        row.push_back(Cell::num(g.stat(metric, "mean"), g.ci(metric, "mean_ci", 0),
                                g.ci(metric, "mean_ci", 1)));
        row.push_back(Cell::num(g.stat(metric, "median"), g.ci(metric, "median_ci", 0),
                                g.ci(metric, "median_ci", 1)));
      }
      row.push_back(Cell::num(g.stat("trans_diff_cm", "mean"), g.ci("trans_diff_cm", "mean_ci", 0),
                              g.ci("trans_diff_cm", "mean_ci", 1)));
    }
    row.push_back(Cell::str(literature_text(ctx, key.method, "published")));
    row.push_back(Cell::str(literature_text(ctx, key.method, "rerun")));
    row.back().css = "lit";
    row[row.size() - 2].css = "lit";
    t.rows.push_back(std::move(row));
  }
  std::string html = table2 + ctx.table(std::move(t), true);

  Table lit;
  lit.id = "literature";
  lit.title = "Numbers from the literature";
  lit.caption =
      "Mean errors as published by each method's authors and as measured by independent "
      "re-runs (reports/data/published.yaml). Ranges and protocols differ between "
      "sources; compare like with like.";
  lit.columns = {{"Method", "method"},
                 {"Kind", "kind"},
                 {"Range", "range"},
                 {"rot (°)", "rot_deg", 3},
                 {"trans (cm)", "trans_cm", 3},
                 {"Source", "source"},
                 {"Note", "note"}};
  for (const PublishedEntry& e : ctx.published.entries) {
    lit.rows.push_back({Cell::str(e.method), Cell::str(e.kind), Cell::str(e.range),
                        Cell::num(e.rot_deg), Cell::num(e.trans_cm), Cell::str(e.source),
                        Cell::str(e.note)});
  }
  html += ctx.table(std::move(lit), true);
  html += "<div class=\"sources\"><b>Sources.</b><ol>";
  for (const auto& [key, citation] : ctx.published.sources) {
    html += fmt::format("<li><code>[{}]</code> {}</li>", html_escape(key), html_escape(citation));
  }
  return html + "</ol></div>\n";
}

std::string section_axes_success(ReportContext& ctx) {
  const ReportModel& m = ctx.model;
  Table axes;
  axes.id = "per_axis";
  axes.title = "Per-axis errors";
  axes.caption =
      "Median absolute error per axis of E = T_est T_gt^-1, each over all trials "
      "of the group (x, y, z in the camera frame; roll, pitch, yaw with "
      "R = Rz(yaw) Ry(pitch) Rx(roll)).";
  axes.columns = {
      {"Method", "method"}, {"Dataset", "dataset"}, {"Range", "range"}, {"Domain", "domain"}};
  if (m.multi_run()) axes.columns.push_back({"Run", "run"});
  axes.columns.push_back({"n", "n", 6});
  const std::vector<std::pair<std::string, std::string>> axis_keys{
      {"x_cm", "|x| (cm)"},       {"y_cm", "|y| (cm)"},         {"z_cm", "|z| (cm)"},
      {"roll_deg", "|roll| (°)"}, {"pitch_deg", "|pitch| (°)"}, {"yaw_deg", "|yaw| (°)"}};
  for (const auto& [k, name] : axis_keys) axes.columns.push_back({name, k + "_median", 3});

  Table success;
  success.id = "success";
  success.title = "Success rates";
  success.caption =
      "Share of trials with rotation and translation error both under the "
      "threshold; failed trials (no estimate) count as misses.";
  success.columns = {
      {"Method", "method"}, {"Dataset", "dataset"}, {"Range", "range"}, {"Domain", "domain"}};
  if (m.multi_run()) success.columns.push_back({"Run", "run"});
  success.columns.push_back({"n", "n", 6});
  success.columns.push_back({"failed", "n_failed", 6});
  std::vector<std::string> thresholds;
  for (const GroupRef& g : m.groups) {
    if (!g.g->contains("success") || !(*g.g)["success"].is_object()) continue;
    for (const auto& kv : (*g.g)["success"].items()) {
      if (std::find(thresholds.begin(), thresholds.end(), kv.key()) == thresholds.end())
        thresholds.push_back(kv.key());
    }
  }
  for (const std::string& th : thresholds)
    success.columns.push_back({"< " + th + " (%)", "success_" + th, 3});

  for (const GroupRef& g : m.groups) {
    if (g.varied()) continue;
    std::vector<Cell> head{Cell::str(g.method()), Cell::str(g.dataset()), Cell::str(g.range()),
                           Cell::str(g.domain())};
    if (m.multi_run()) head.push_back(Cell::str(g.run));
    std::vector<Cell> arow = head;
    arow.push_back(Cell::num(json_number(*g.g, "n")));
    const json axis = g.g->value("axis_abs", json::object());
    for (const auto& ak : axis_keys) {
      arow.push_back(
          Cell::num(axis.contains(ak.first) ? json_number(axis[ak.first], "median") : kNaN));
    }
    axes.rows.push_back(std::move(arow));
    std::vector<Cell> srow = head;
    srow.push_back(Cell::num(json_number(*g.g, "n")));
    srow.push_back(Cell::num(json_number(*g.g, "n_failed")));
    const json s = g.g->value("success", json::object());
    for (const std::string& th : thresholds) srow.push_back(Cell::num(100.0 * json_number(s, th)));
    success.rows.push_back(std::move(srow));
  }
  return ctx.table(std::move(axes)) + ctx.table(std::move(success), true);
}

std::string section_gap(ReportContext& ctx) {
  Table t;
  t.id = "gap";
  t.title = "Sim-vs-real gap";
  t.caption =
      "Median error on real frames minus median error on synthetic frames, with its "
      "95% bootstrap CI, the ratio of mean errors (real / sim), and the p-values of "
      "the two-sample Kolmogorov-Smirnov and Mann-Whitney U tests. A positive "
      "difference means the method does worse on real data.";
  t.columns = {{"Method", "method"}, {"Range", "range"}, {"Protocol", "protocol"}};
  if (ctx.model.multi_run()) t.columns.push_back({"Run", "run"});
  t.columns.insert(t.columns.end(), {{"Metric", "metric"},
                                     {"median sim", "median_sim", 3},
                                     {"median real", "median_real", 3},
                                     {"real - sim", "median_diff", 3, true},
                                     {"ratio of means", "ratio_of_means", 3},
                                     {"KS p", "ks_p", 3},
                                     {"Mann-Whitney p", "mannwhitney_p", 3}});
  for (const ResultsFolder* run : ctx.model.runs) {
    for (const json& gap : run->summary["gaps"]) {
      std::vector<Cell> row{Cell::str(json_string(gap, "method")),
                            Cell::str(json_string(gap, "range")),
                            Cell::str(json_string(gap, "protocol"))};
      if (ctx.model.multi_run()) row.push_back(Cell::str(run->label));
      const std::string metric = json_string(gap, "metric");
      row.push_back(Cell::str(metric == "rot_deg"    ? "rotation (°)"
                              : metric == "trans_cm" ? "translation (cm)"
                                                     : metric));
      row.push_back(Cell::num(json_number(gap, "median_sim")));
      row.push_back(Cell::num(json_number(gap, "median_real")));
      double lo = kNaN, hi = kNaN;
      if (gap.contains("median_diff_ci") && gap["median_diff_ci"].is_array() &&
          gap["median_diff_ci"].size() == 2 && gap["median_diff_ci"][0].is_number() &&
          gap["median_diff_ci"][1].is_number()) {
        lo = gap["median_diff_ci"][0].get<double>();
        hi = gap["median_diff_ci"][1].get<double>();
      }
      row.push_back(Cell::num(json_number(gap, "median_diff"), lo, hi));
      row.push_back(Cell::num(json_number(gap, "ratio_of_means")));
      for (const char* p : {"ks_p", "mannwhitney_p"}) {
        Cell c = Cell::num(json_number(gap, p));
        if (c.value < 0.05) c.css = "sig";
        row.push_back(c);
      }
      t.rows.push_back(std::move(row));
    }
  }
  if (t.rows.empty()) {
    return "<p class=\"note\">No gap to show: the gap needs the same method and range on both "
           "synthetic and real data.</p>\n" +
           ctx.table(std::move(t));
  }
  return ctx.table(std::move(t), true);
}

namespace {

/// Median error after each stage of the multi-stage methods (two stages or more), stage 0
/// being the initial error: one line per method, range and domain (solid: synthetic, dashed:
/// real), pooled over the domain's successful trials. Empty when no method has two stages.
std::string stage_figures(ReportContext& ctx) {
  const ReportModel& m = ctx.model;
  // (run, method, range, domain) -> per stage (0 = initial): values of the rot and trans errors.
  using Key = std::tuple<std::string, std::string, std::string, std::string>;
  std::map<Key, std::vector<std::array<std::vector<double>, 2>>> lines;
  for (const RecordRef& r : m.records) {
    const json& rec = *r.r;
    if (!rec.value("ok", false) || !rec.contains("stages") || !rec["stages"].is_array() ||
        rec["stages"].size() < 2 || !rec.value("varied_param", json()).is_null())
      continue;
    auto& stages = lines[{r.run, json_string(rec, "method"), json_string(rec, "range"),
                          json_string(rec, "domain")}];
    if (stages.size() < rec["stages"].size() + 1) stages.resize(rec["stages"].size() + 1);
    stages[0][0].push_back(json_number(rec, "init_rot_err_deg"));
    stages[0][1].push_back(json_number(rec, "init_trans_err_cm"));
    for (std::size_t k = 0; k < rec["stages"].size(); ++k) {
      stages[k + 1][0].push_back(json_number(rec["stages"][k], "rot_err_deg"));
      stages[k + 1][1].push_back(json_number(rec["stages"][k], "trans_err_cm"));
    }
  }
  if (lines.empty()) return {};
  std::string html = "<div class=\"figrow\">";
  const char* metrics[2] = {"rot_deg", "trans_cm"};
  for (int which = 0; which < 2; ++which) {
    FigureScript f;
    f.name = std::string("stages_") + metrics[which];
    f.title = metric_label(metrics[which]) + " after each stage";
    f.xlabel = "stage (0: initial decalibration)";
    f.ylabel = metric_label(metrics[which]) + ", median";
    f.logy = true;
    f.settings = {"set key outside right top", "set xtics 1"};
    for (auto& [key, stages] : lines) {
      const auto& [run, method, range, domain] = key;
      std::vector<std::vector<double>> rows;
      for (std::size_t k = 0; k < stages.size(); ++k) {
        std::vector<double> v = stages[k][static_cast<std::size_t>(which)];
        v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }),
                v.end());
        std::sort(v.begin(), v.end());
        rows.push_back({static_cast<double>(k), std::max(sorted_quantile(v, 0.5), 1e-4)});
      }
      f.layers.push_back(
          {rows, "1:2",
           fmt::format("linespoints lw 2 pt 7 dt {} lc rgb '{}'", domain == "real" ? 2 : 1,
                       palette_color(m.method_index(method))),
           m.label(method, run) + " " + domain + " " + range});
    }
    html += ctx.figure(f, fmt::format("Median {} over the successful trials after each stage of "
                                      "the methods with two stages or more; solid: synthetic, "
                                      "dashed: real.",
                                      metric_label(metrics[which])));
  }
  return html + "</div>\n";
}

}  // namespace

std::string section_runtime(ReportContext& ctx) {
  const ReportModel& m = ctx.model;
  Table t;
  t.id = "runtime";
  t.title = "Runtime per method";
  t.caption = "Wall time of one estimate() call per trial (seconds), as recorded by the validator.";
  t.columns = {
      {"Method", "method"}, {"Dataset", "dataset"}, {"Range", "range"}, {"Domain", "domain"}};
  if (m.multi_run()) t.columns.push_back({"Run", "run"});
  t.columns.insert(t.columns.end(), {{"n", "n", 6},
                                     {"median (s)", "seconds_median", 3},
                                     {"mean (s)", "seconds_mean", 3},
                                     {"p95 (s)", "seconds_p95", 3},
                                     {"max (s)", "seconds_max", 3}});
  for (const GroupRef& g : m.groups) {
    if (g.varied()) continue;
    std::vector<Cell> row{Cell::str(g.method()), Cell::str(g.dataset()), Cell::str(g.range()),
                          Cell::str(g.domain())};
    if (m.multi_run()) row.push_back(Cell::str(g.run));
    row.push_back(Cell::num(json_number(*g.g, "n")));  // every trial, failed ones included
    for (const char* f : {"median", "mean", "p95", "max"})
      row.push_back(Cell::num(g.stat("seconds", f)));
    t.rows.push_back(std::move(row));
  }
  std::string html = runtime_figure(ctx) + ctx.table(std::move(t));

  // Stages: the summary's per-stage statistics of each group, after its initial errors, as the
  // papers tabulate their iterations.
  Table st;
  st.id = "stages";
  st.title = "Error after each stage";
  st.caption =
      "For multi-stage methods (network ladders, search phases), per dataset and range: the "
      "initial error, then the median error after each stage and the stage's median time, over "
      "the successful trials.";
  st.columns = {{"Method", "method"}, {"Dataset", "dataset"}, {"Range", "range"}};
  if (m.multi_run()) st.columns.push_back({"Run", "run"});
  st.columns.insert(st.columns.end(), {{"Stage", "stage"},
                                       {"n", "n", 6},
                                       {"median rot (°)", "rot_deg_median", 3},
                                       {"median trans (cm)", "trans_cm_median", 3},
                                       {"median time (s)", "seconds_median", 3}});
  for (const GroupRef& g : m.groups) {
    if (g.varied() || !g.g->contains("stages") || !(*g.g)["stages"].is_array() ||
        (*g.g)["stages"].empty())
      continue;
    auto row = [&](const std::string& stage, double n, double rot, double trans, double secs) {
      std::vector<Cell> r{Cell::str(g.method()), Cell::str(g.dataset()), Cell::str(g.range())};
      if (m.multi_run()) r.push_back(Cell::str(g.run));
      r.insert(r.end(),
               {Cell::str(stage), Cell::num(n), Cell::num(rot), Cell::num(trans), Cell::num(secs)});
      st.rows.push_back(std::move(r));
    };
    row("initial", g.stat("init_rot_deg_ok", "n"), g.stat("init_rot_deg_ok", "median"),
        g.stat("init_trans_cm_ok", "median"), kNaN);
    for (const json& stage : (*g.g)["stages"])
      row(json_string(stage, "name"), json_number(stage["rot_deg"], "n"),
          json_number(stage["rot_deg"], "median"), json_number(stage["trans_cm"], "median"),
          json_number(stage["seconds"], "median"));
  }
  if (!st.rows.empty()) html += stage_figures(ctx) + ctx.table(std::move(st));
  return html;
}

std::string section_provenance(ReportContext& ctx) {
  std::string html;
  for (const ResultsFolder* run : ctx.model.runs) {
    Table t;
    t.id = "provenance" + (ctx.model.multi_run() ? "_" + run->label : std::string());
    t.title = "Provenance of " + run->label;
    t.columns = {{"Field", "field"}, {"Value", "value"}};
    const json& man = run->manifest;
    auto add = [&](const std::string& k, const std::string& v) {
      t.rows.push_back({Cell::str(k), Cell::str(v)});
    };
    auto field = [&](const char* key) {
      if (!man.is_object() || !man.contains(key) || man[key].is_null()) return std::string("–");
      return man[key].is_string() ? man[key].get<std::string>() : man[key].dump();
    };
    add("results folder", fs::absolute(run->dir).lexically_normal().string());
    add("calibench version (sweep)", field("calibench_version"));
    add("seed", field("seed"));
    add("started (UTC)", field("started_utc"));
    add("finished (UTC)", field("finished_utc"));
    add("complete", field("complete"));
    add("shard", field("shard"));
    add("trials expected", field("n_trials_expected"));
    add("trials recorded", std::to_string(run->records.size()));
    add("machine (sweep)", field("machine"));
    // What each method said ran (an external worker's method name and version).
    if (man.is_object() && man.contains("method_provenance") &&
        man["method_provenance"].is_object())
      for (const auto& [label, kv] : man["method_provenance"].items()) {
        if (!kv.is_object()) continue;
        std::string v;
        for (const auto& [k, x] : kv.items())
          v += (v.empty() ? "" : ", ") + k + " " +
               (x.is_string() ? x.get<std::string>() : x.dump());
        add("method " + label, v);
      }
    std::set<std::string> protocols;
    for (const json& g : run->summary["groups"]) protocols.insert(json_string(g, "protocol"));
    std::string p;
    for (const std::string& s : protocols) p += (p.empty() ? "" : ", ") + s;
    add("protocols", p.empty() ? "–" : p);
    add("summary",
        run->summary_recomputed ? "recomputed from records.jsonl by the report" : "summary.json");
    html += ctx.table(std::move(t));
    if (man.is_object() && man.contains("spec")) {
      html += "<details><summary>Sweep specification (spec)</summary><pre>" +
              html_escape(man["spec"].dump(2)) + "</pre></details>\n";
    }
    if (run->summary.contains("provenance")) {
      html += "<details><summary>Summary provenance</summary><pre>" +
              html_escape(run->summary["provenance"].dump(2)) + "</pre></details>\n";
    }
  }
  html += fmt::format("<p>Report written by calibench {} on {}.</p>\n", html_escape(version()),
                      html_escape(machine_description()));
  html +=
      "<h3>Metric definitions</h3><ul class=\"defs\">"
      "<li><b>Error transform</b> E = T_est · T_gt<sup>-1</sup>, with T_cam_lidar mapping LiDAR "
      "points into "
      "the rectified camera-0 frame (KITTI's Tr).</li>"
      "<li><b>Rotation error</b>: geodesic angle of R_est R_gt<sup>T</sup>, in degrees.</li>"
      "<li><b>Translation error</b>: |t_est − t_gt|, in centimetres (the LCCNet convention).</li>"
      "<li><b>Per-axis errors</b>: x, y, z of E's translation (camera axes) and roll, pitch, yaw "
      "of R_E with "
      "R = Rz(yaw) Ry(pitch) Rx(roll), each taken over all trials.</li>"
      "<li><b>Decalibration</b>: T_init = T_delta · T_gt with T_delta in the camera frame. "
      "Protocols: "
      "<i>uniform</i> (each Euler angle in [−R, R], each translation axis in [−T, T]; LCCNet, "
      "RegNet), "
      "<i>magnitude</i> (angle in [0, R] and norm in [0, T], random directions; CalibNet_pytorch), "
      "<i>fixed</i> (exactly R and T, random directions).</li>"
      "<li><b>Initial error</b>: the same two errors measured for T_init.</li>"
      "<li><b>Confidence intervals</b>: 95%, bootstrap, as computed by the validator; the gap's "
      "p-values are "
      "two-sample Kolmogorov-Smirnov and Mann-Whitney U tests.</li>"
      "<li><b>Success</b>: rotation and translation errors both under the threshold; failures "
      "count as misses.</li>"
      "</ul>\n";
  return html;
}

}  // namespace calibench::reports
