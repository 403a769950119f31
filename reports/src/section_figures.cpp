// Sections made of figures: 2 distributions and 5 robustness sweeps. Every figure is drawn by
// gnuplot from data taken from the summary (box plots, robustness curves) or the records
// (ECDFs, error against initial decalibration).
#include <algorithm>
#include <map>
#include <set>

#include <fmt/format.h>

#include "context.hpp"

namespace calibench::reports {

namespace {

const char* kDomainColor[] = {"#0072B2", "#D55E00", "#009E73"};

std::string domain_color(const ReportModel& m, const std::string& domain) {
  // Fixed per domain, so "real" is the same colour in every report.
  if (domain == "sim") return kDomainColor[0];
  if (domain == "real") return kDomainColor[1];
  (void)m;
  return kDomainColor[2];
}

std::string domain_title(const std::string& d) {
  return d == "sim" ? "synthetic" : d == "real" ? "real KITTI" : d;
}

std::string xtics(const std::vector<std::string>& labels) {
  std::string s = "set xtics (";
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (i) s += ", ";
    std::string l;
    for (char c : labels[i]) l += c == '"' ? std::string("'") : std::string(1, c);
    s += "\"" + l + "\" " + std::to_string(i);
  }
  return s + ") font ',9'";
}

// Candlestick box plot from summary statistics: box p25-p75, whiskers p5-p95, bar at median.
FigureScript box_figure(const ReportModel& m, const std::string& metric, const std::string& name,
                        const std::string& title) {
  FigureScript f;
  f.name = name;
  f.title = title;
  f.ylabel = metric_label(metric);
  f.logy = true;
  std::vector<std::string> cats;
  std::map<std::string, std::size_t> cat_index;
  std::map<std::string, std::vector<std::vector<double>>> by_domain;
  for (const GroupRef& g : m.groups) {
    if (g.varied()) continue;
    const std::string cat = m.label(g.method(), g.run) + "\\n" + g.range();
    if (!cat_index.count(cat)) {
      cat_index[cat] = cats.size();
      cats.push_back(cat);
    }
  }
  const double nd = static_cast<double>(std::max<std::size_t>(1, m.domains.size()));
  const double width = 0.7 / nd;
  for (const GroupRef& g : m.groups) {
    if (g.varied()) continue;
    const auto di = static_cast<double>(std::find(m.domains.begin(), m.domains.end(), g.domain()) -
                                        m.domains.begin());
    const double x =
        static_cast<double>(cat_index[m.label(g.method(), g.run) + "\\n" + g.range()]) - 0.35 +
        width * (di + 0.5);
    // Log axis: zero errors are drawn at a floor well below the data (times are microseconds).
    const double floor = metric == "seconds" ? 1e-7 : 1e-4;
    auto floor_log = [floor](double v) { return std::isnan(v) ? v : std::max(v, floor); };
    by_domain[g.domain()].push_back(
        {x, floor_log(g.stat(metric, "p25")), floor_log(g.stat(metric, "p5")),
         floor_log(g.stat(metric, "p95")), floor_log(g.stat(metric, "p75")),
         floor_log(g.stat(metric, "median")), floor_log(g.stat(metric, "mean"))});
  }
  f.settings.push_back(fmt::format("set boxwidth {:.3f} absolute", width * 0.9));
  f.settings.push_back(xtics(cats));
  f.settings.push_back(fmt::format("set xrange [-0.6:{}]", static_cast<double>(cats.size()) - 0.4));
  f.settings.push_back("set key inside left top");
  f.settings.push_back("set bmargin 5");
  f.width_px = std::max(900, static_cast<int>(cats.size()) * 110 + 200);
  f.wide = cats.size() > 6;
  for (const std::string& d : m.domains) {
    if (!by_domain.count(d)) continue;
    const std::string c = domain_color(m, d);
    f.layers.push_back({by_domain[d], "1:2:3:4:5",
                        "candlesticks whiskerbars 0.6 fs solid 0.35 border lc rgb '" + c +
                            "' lw 1.5 lc rgb '" + c + "'",
                        domain_title(d)});
    f.layers.push_back({by_domain[d], "1:6:6:6:6", "candlesticks lw 2.5 lc rgb '#222222'", ""});
    f.layers.push_back({by_domain[d], "1:7", "points pt 1 ps 0.8 lc rgb '#222222'", ""});
  }
  return f;
}

std::vector<double> record_values(const ReportModel& m, const std::string& field,
                                  const std::string& method, const std::string& run,
                                  const std::string& domain, const std::string& range,
                                  std::size_t& n_total) {
  std::vector<double> v;
  n_total = 0;
  for (const RecordRef& r : m.records) {
    const json& j = *r.r;
    if (r.run != run || json_string(j, "method") != method || json_string(j, "domain") != domain)
      continue;
    if (!range.empty() && json_string(j, "range") != range) continue;
    if (!json_string(j, "varied_param").empty()) continue;
    ++n_total;
    if (!j.value("ok", true)) continue;
    const double x = json_number(j, field);
    if (!std::isnan(x)) v.push_back(x);
  }
  return v;
}

std::vector<std::string> run_labels(const ReportModel& m) {
  std::vector<std::string> out;
  for (const ResultsFolder* r : m.runs) out.push_back(r->label);
  return out;
}

FigureScript ecdf_figure(const ReportModel& m, const std::string& metric, const std::string& range,
                         const std::string& name) {
  FigureScript f;
  f.name = name;
  f.title = fmt::format("ECDF, {} ({})", metric == "rot_deg" ? "rotation" : "translation", range);
  f.xlabel = metric_label(metric);
  f.ylabel = "fraction of trials";
  f.logx = true;
  f.settings = {"set yrange [0:1.02]", "set key outside right top"};
  const std::string field = metric == "rot_deg" ? "rot_err_deg" : "trans_err_cm";
  for (const std::string& run : run_labels(m)) {
    for (const std::string& method : m.methods) {
      for (const std::string& d : m.domains) {
        std::size_t n = 0;
        std::vector<double> v = record_values(m, field, method, run, d, range, n);
        if (v.empty()) continue;
        std::sort(v.begin(), v.end());
        std::vector<std::vector<double>> rows;
        rows.push_back({std::max(v.front(), 1e-4), 0.0});
        for (std::size_t i = 0; i < v.size(); ++i) {
          rows.push_back(
              {std::max(v[i], 1e-4), static_cast<double>(i + 1) / static_cast<double>(n)});
        }
        f.layers.push_back({rows, "1:2",
                            fmt::format("steps lw 2 dt {} lc rgb '{}'", d == "real" ? 2 : 1,
                                        palette_color(m.method_index(method))),
                            m.label(method, run) + " (" + d + ")"});
      }
    }
  }
  return f;
}

// Median and IQR of the error in bins of the initial error, pooled over ranges.
FigureScript binned_figure(const ReportModel& m, const std::string& metric,
                           const std::string& name) {
  const std::string field = metric == "rot_deg" ? "rot_err_deg" : "trans_err_cm";
  const std::string init_field = metric == "rot_deg" ? "init_rot_err_deg" : "init_trans_err_cm";
  FigureScript f;
  f.name = name;
  f.title = fmt::format("{} against initial decalibration",
                        metric == "rot_deg" ? "Rotation error" : "Translation error");
  f.xlabel = "initial " + metric_label(metric);
  f.ylabel = metric_label(metric);
  f.logy = true;
  f.settings = {"set key outside right top"};
  double max_init = 0.0;
  for (const RecordRef& r : m.records) max_init = std::max(max_init, json_number(*r.r, init_field));
  if (!(max_init > 0.0)) return f;
  const int n_bins = 8;
  const double w = max_init / n_bins;
  for (const std::string& run : run_labels(m)) {
    for (const std::string& method : m.methods) {
      for (const std::string& d : m.domains) {
        std::vector<std::vector<double>> bins(n_bins);
        for (const RecordRef& r : m.records) {
          const json& j = *r.r;
          if (r.run != run || json_string(j, "method") != method || json_string(j, "domain") != d)
            continue;
          if (!json_string(j, "varied_param").empty() || !j.value("ok", true)) continue;
          const double x = json_number(j, init_field), y = json_number(j, field);
          if (std::isnan(x) || std::isnan(y)) continue;
          bins[std::min(n_bins - 1, static_cast<int>(x / w))].push_back(y);
        }
        std::vector<std::vector<double>> rows;
        for (int b = 0; b < n_bins; ++b) {
          if (bins[b].size() < 2) continue;
          std::sort(bins[b].begin(), bins[b].end());
          auto fl = [](double v) { return std::max(v, 1e-4); };
          rows.push_back({(b + 0.5) * w, fl(sorted_quantile(bins[b], 0.5)),
                          fl(sorted_quantile(bins[b], 0.25)), fl(sorted_quantile(bins[b], 0.75))});
        }
        if (rows.empty()) continue;
        f.layers.push_back({rows, "1:2:3:4",
                            fmt::format("yerrorlines lw 2 pt 7 ps 0.8 dt {} lc rgb '{}'",
                                        d == "real" ? 2 : 1, palette_color(m.method_index(method))),
                            m.label(method, run) + " (" + d + ")"});
      }
    }
  }
  return f;
}

std::string slug(const std::string& s) {
  std::string out;
  for (char c : s) out += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return out;
}

}  // namespace

std::string section_distributions(ReportContext& ctx) {
  const ReportModel& m = ctx.model;
  std::string html;
  html += "<h3>Error distributions per method and range</h3><div class=\"figrow\">";
  html += ctx.figure(
      box_figure(m, "rot_deg", "box_rot", "Rotation error per method and range"),
      "Rotation error. Box: 25th-75th percentile; whiskers: 5th-95th; black bar: median; +: mean.");
  html +=
      ctx.figure(box_figure(m, "trans_cm", "box_trans", "Translation error per method and range"),
                 "Translation error, drawn the same way.");
  html += "</div>\n<h3>Empirical CDFs</h3><div class=\"figrow\">";
  for (std::size_t i = 0; i < m.ranges.size(); ++i) {
    for (const std::string metric : {"rot_deg", "trans_cm"}) {
      html += ctx.figure(
          ecdf_figure(m, metric, m.ranges[i], fmt::format("ecdf_{}_{}", metric, slug(m.ranges[i]))),
          fmt::format(
              "ECDF of the {} at {}; solid: synthetic, dashed: real. Failed trials count in "
              "the denominator, so a curve that stops below 1 shows the failure rate.",
              metric_label(metric), m.ranges[i]));
    }
  }
  html += "</div>\n<h3>Error against initial decalibration</h3><div class=\"figrow\">";
  for (const std::string metric : {"rot_deg", "trans_cm"}) {
    html += ctx.figure(
        binned_figure(m, metric, "binned_" + metric),
        "Median (points) and interquartile range (bars) of the final error in eight equal-width "
        "bins of the initial error, all ranges pooled. A flat curve means the method's result "
        "does not depend on how far off it started.");
  }
  return html + "</div>\n";
}

std::string runtime_figure(ReportContext& ctx) {
  return "<div class=\"figrow\">" +
         ctx.figure(
             box_figure(ctx.model, "seconds", "runtime", "Time per trial"),
             "Wall time of one estimate() call. Box: 25th-75th percentile; whiskers: 5th-95th; "
             "black bar: median; +: mean.") +
         "</div>\n";
}

std::string section_robustness(ReportContext& ctx) {
  const ReportModel& m = ctx.model;
  std::set<std::string> params;
  for (const GroupRef& g : m.groups) {
    if (g.varied()) params.insert(g.varied_param());
  }
  if (params.empty()) {
    return "<p class=\"note\">This sweep varied no parameter (no robustness study in these "
           "results). "
           "Sweeps with <code>vary:</code> in their spec add error-against-parameter curves "
           "here.</p>\n";
  }
  // The curves are the small multiples of the pictures section; here the numbers behind them.
  std::string html;
  Table t;
  t.id = "robustness";
  t.title = "Robustness: median error against the varied parameter";
  t.columns = {{"Parameter", "varied_param"},
               {"Value", "varied_value", 3},
               {"Method", "method"},
               {"Domain", "domain"},
               {"Range", "range"},
               {"n", "n", 6},
               {"rot median (°)", "rot_median_deg", 3, true},
               {"trans median (cm)", "trans_median_cm", 3, true}};
  for (const GroupRef& g : m.groups) {
    if (!g.varied()) continue;
    t.rows.push_back({Cell::str(g.varied_param()), Cell::num(g.varied_value()),
                      Cell::str(m.label(g.method(), g.run)), Cell::str(g.domain()),
                      Cell::str(g.range()), Cell::num(json_number(*g.g, "n")),
                      Cell::num(g.stat("rot_deg", "median"), g.ci("rot_deg", "median_ci", 0),
                                g.ci("rot_deg", "median_ci", 1)),
                      Cell::num(g.stat("trans_cm", "median"), g.ci("trans_cm", "median_ci", 0),
                                g.ci("trans_cm", "median_ci", 1))});
  }
  return html + ctx.table(std::move(t));
}

}  // namespace calibench::reports
