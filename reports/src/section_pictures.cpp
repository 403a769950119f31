// Section 2, pictures for comparisons: success rates as a heatmap (method x range, synthetic
// and real side by side), the sim-vs-real gap as a dot plot (sim median against real median
// with their CIs, the diagonal drawn), and robustness as small multiples (one panel per method
// and domain, the varied value on x, one line per range, a shared y axis, the key outside the
// data). All from the groups pooled per domain; all drawn by gnuplot.
#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include <fmt/format.h>

#include "context.hpp"

namespace calibench::reports {

namespace {

std::string domain_name(const std::string& d) {
  return d == "sim" ? "synthetic" : d == "real" ? "real KITTI" : d;
}

std::string quote_tic(const std::string& s) {
  std::string out;
  for (char c : s) out += c == '"' ? '\'' : c;
  return "\"" + out + "\"";
}

std::string tics(const char* axis, const std::vector<std::string>& labels) {
  std::string s = fmt::format("set {}tics (", axis);
  for (std::size_t i = 0; i < labels.size(); ++i)
    s += fmt::format("{}{} {}", i ? ", " : "", quote_tic(labels[i]), i);
  return s + ") font ',9'";
}

std::string file_slug(const std::string& s) {
  std::string out;
  for (char c : s) out += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return out;
}

// Methods and ranges that have at least one non-varied pooled group.
struct Axes {
  std::vector<std::string> methods, ranges;
};
Axes headline_axes(const ReportModel& m) {
  std::set<std::string> ms, rs;
  for (const GroupRef& g : m.pooled)
    if (!g.varied()) {
      ms.insert(m.label(g.method(), g.run));
      rs.insert(g.range());
    }
  Axes a;
  for (const ResultsFolder* run : m.runs)
    for (const std::string& method : m.methods)
      if (ms.count(m.label(method, run->label)) &&
          std::find(a.methods.begin(), a.methods.end(), m.label(method, run->label)) ==
              a.methods.end())
        a.methods.push_back(m.label(method, run->label));
  for (const std::string& r : m.ranges)
    if (rs.count(r)) a.ranges.push_back(r);
  return a;
}

std::string success_heatmap(ReportContext& ctx) {
  const ReportModel& m = ctx.model;
  const Axes axes = headline_axes(m);
  std::vector<std::string> thresholds;
  for (const GroupRef& g : m.pooled) {
    if (g.varied() || !g.g->contains("success")) continue;
    for (const auto& kv : (*g.g)["success"].items())
      if (std::find(thresholds.begin(), thresholds.end(), kv.key()) == thresholds.end())
        thresholds.push_back(kv.key());
  }
  if (axes.methods.empty() || thresholds.empty()) return {};
  FigureScript f;
  f.name = "success_heatmap";
  f.title = "Success rate (%): both errors under the threshold, failures count as misses";
  f.panel_rows = static_cast<int>(thresholds.size());
  f.panel_cols = static_cast<int>(m.domains.size());
  f.width_px = std::min(1300, 260 + 150 * static_cast<int>(axes.ranges.size() * m.domains.size()));
  f.height_px = 90 + static_cast<int>(thresholds.size()) *
                         (70 + 26 * static_cast<int>(axes.methods.size()));
  f.wide = true;
  f.settings = {"set palette defined (0 '#fff5f0', 50 '#9ecae1', 100 '#08519c')",
                "set cbrange [0:100]", "unset colorbox", "unset key", "set grid noytics",
                "set border 0", "set tics scale 0",
                fmt::format("set xrange [-0.5:{}]", axes.ranges.size() - 0.5),
                fmt::format("set yrange [{}:-0.5]", axes.methods.size() - 0.5),
                tics("x", axes.ranges), tics("y", axes.methods)};
  for (const std::string& th : thresholds)
    for (const std::string& d : m.domains) {
      FigureScript p;
      p.title = fmt::format("{}, under {}", domain_name(d), th);
      std::vector<std::vector<double>> cells;
      for (std::size_t mi = 0; mi < axes.methods.size(); ++mi)
        for (std::size_t ri = 0; ri < axes.ranges.size(); ++ri) {
          double rate = kNaN;
          for (const GroupRef& g : m.pooled)
            if (!g.varied() && m.label(g.method(), g.run) == axes.methods[mi] &&
                g.range() == axes.ranges[ri] && g.domain() == d && g.g->contains("success"))
              rate = 100.0 * json_number((*g.g)["success"], th);
          cells.push_back({static_cast<double>(ri), static_cast<double>(mi), rate});
        }
      p.layers.push_back({cells, "1:2:3", "image", ""});
      p.layers.push_back({cells, "1:2:(sprintf('%.0f', $3))", "labels font ',10' tc rgb '#222222'", ""});
      f.panels.push_back(std::move(p));
    }
  return ctx.figure(f, "Share of trials with rotation and translation error both under the "
                       "threshold, per method and range; synthetic and real side by side. An "
                       "empty cell: no trial there.");
}

std::string gap_dot_plot(ReportContext& ctx) {
  const ReportModel& m = ctx.model;
  if (std::find(m.domains.begin(), m.domains.end(), "sim") == m.domains.end() ||
      std::find(m.domains.begin(), m.domains.end(), "real") == m.domains.end())
    return "<p class=\"note\">No sim-vs-real picture: the results hold only one domain.</p>\n";
  FigureScript f;
  f.name = "gap_dots";
  f.title = "Sim against real: median error per method and range (bars: 95% CIs)";
  f.panel_rows = 1;
  f.panel_cols = 2;
  f.width_px = 1200;
  f.height_px = 520;
  f.wide = true;
  f.settings = {"set key outside right top vertical font ',9'", "set size ratio -1"};
  bool any = false;
  for (const std::string metric : {"rot_deg", "trans_cm"}) {
    FigureScript p;
    p.title = metric == "rot_deg" ? "rotation (°)" : "translation (cm)";
    p.xlabel = "synthetic median";
    p.ylabel = "real KITTI median";
    p.logx = p.logy = true;
    double lo = 1e30, hi = 0;
    std::map<std::string, std::vector<std::vector<double>>> by_method;
    std::vector<std::string> order;
    for (const GroupRef& g : m.pooled) {
      if (g.varied() || g.domain() != "sim") continue;
      const GroupRef* r = m.pooled_group(g.run, g.method(), g.range(), g.protocol(), "real");
      if (!r) continue;
      const auto fl = [](double v) { return std::isfinite(v) ? std::max(v, 1e-3) : v; };
      const double x = fl(g.stat(metric, "median")), y = fl(r->stat(metric, "median"));
      if (!std::isfinite(x) || !std::isfinite(y)) continue;
      const std::string label = m.label(g.method(), g.run);
      if (!by_method.count(label)) order.push_back(label);
      by_method[label].push_back({x, y, fl(g.ci(metric, "median_ci", 0)),
                                  fl(g.ci(metric, "median_ci", 1)),
                                  fl(r->ci(metric, "median_ci", 0)),
                                  fl(r->ci(metric, "median_ci", 1))});
      for (double v : {x, y, fl(g.ci(metric, "median_ci", 1)), fl(r->ci(metric, "median_ci", 1))})
        if (std::isfinite(v)) hi = std::max(hi, v);
      for (double v : {x, y, fl(g.ci(metric, "median_ci", 0)), fl(r->ci(metric, "median_ci", 0))})
        if (std::isfinite(v) && v > 0) lo = std::min(lo, v);
      any = true;
    }
    if (hi <= 0) continue;
    lo = std::max(1e-3, lo / 1.5);
    hi *= 1.5;
    p.settings = {fmt::format("set xrange [{:g}:{:g}]", lo, hi),
                  fmt::format("set yrange [{:g}:{:g}]", lo, hi), "set format x '%g'",
                  "set grid xtics ytics lc rgb '#eeeeee'"};
    p.layers.push_back({{{lo}, {hi}},
                        "1:1",
                        "lines dt 2 lc rgb '#888888'",
                        metric == "rot_deg" ? "real = sim" : ""});
    for (const std::string& label : order) {
      std::string method = label.substr(0, label.find(" ("));
      p.layers.push_back({by_method[label], "1:2:3:4:5:6",
                          fmt::format("xyerrorbars pt 7 ps 1.2 lc rgb '{}'",
                                      palette_color(m.method_index(method))),
                          metric == "rot_deg" ? label : ""});
    }
    f.panels.push_back(std::move(p));
  }
  if (!any) return "<p class=\"note\">No sim-vs-real picture: no method and range ran on both.</p>\n";
  return ctx.figure(f, "Each point is one method at one range: its median error on synthetic "
                       "data (x) against real KITTI (y), bars the 95% bootstrap CIs of the "
                       "medians. Above the dashed diagonal the method does worse on real data.");
}

std::string robustness_multiples(ReportContext& ctx) {
  const ReportModel& m = ctx.model;
  std::vector<std::string> params;
  for (const GroupRef& g : m.pooled)
    if (g.varied() && std::find(params.begin(), params.end(), g.varied_param()) == params.end())
      params.push_back(g.varied_param());
  if (params.empty())
    return "<p class=\"note\">This sweep varied no parameter: no robustness curves.</p>\n";
  std::string html;
  for (const std::string& param : params) {
    std::vector<std::string> methods, domains, ranges;
    for (const GroupRef& g : m.pooled) {
      if (g.varied_param() != param) continue;
      const std::string label = m.label(g.method(), g.run);
      if (std::find(methods.begin(), methods.end(), label) == methods.end()) methods.push_back(label);
      if (std::find(domains.begin(), domains.end(), g.domain()) == domains.end())
        domains.push_back(g.domain());
      if (std::find(ranges.begin(), ranges.end(), g.range()) == ranges.end()) ranges.push_back(g.range());
    }
    for (const std::string metric : {"rot_deg", "trans_cm"}) {
      FigureScript f;
      f.name = "robust_" + file_slug(param) + "_" + metric;
      f.title = fmt::format("{}: median {} against {}", param, metric_label(metric), param);
      f.panel_rows = static_cast<int>(domains.size());
      f.panel_cols = static_cast<int>(methods.size());
      f.width_px = std::min(1300, 120 + 230 * static_cast<int>(methods.size()));
      f.height_px = 80 + 240 * static_cast<int>(domains.size());
      f.wide = true;
      double lo = 1e30, hi = 0;
      const auto fl = [](double v) { return std::isfinite(v) ? std::max(v, 1e-4) : v; };
      for (const GroupRef& g : m.pooled)
        if (g.varied_param() == param)
          for (const char* s : {"p25", "p75", "median"}) {
            const double v = fl(g.stat(metric, s));
            if (std::isfinite(v)) {
              lo = std::min(lo, v);
              hi = std::max(hi, v);
            }
          }
      if (hi <= 0) continue;
      // The varied values themselves as x tics, so narrow panels stay legible.
      std::vector<double> values;
      for (const GroupRef& g : m.pooled)
        if (g.varied_param() == param &&
            std::find(values.begin(), values.end(), g.varied_value()) == values.end())
          values.push_back(g.varied_value());
      std::sort(values.begin(), values.end());
      std::string xt = "set xtics (";
      for (std::size_t i = 0; i < values.size(); ++i) xt += fmt::format("{}{:g}", i ? ", " : "", values[i]);
      xt += ") font ',8'";
      f.settings = {fmt::format("set yrange [{:g}:{:g}]", lo / 1.5, hi * 1.5), xt,
                    "set key at screen 0.995, 0.995 right top horizontal font ',9' box",
                    "set title font ',10'", "set lmargin 8", "set rmargin 2"};
      for (const std::string& d : domains)
        for (std::size_t mi = 0; mi < methods.size(); ++mi) {
          FigureScript p;
          p.title = methods[mi] + ", " + domain_name(d);
          p.xlabel = param;
          p.ylabel = mi == 0 ? metric_label(metric) : "";
          p.logy = true;
          for (std::size_t ri = 0; ri < ranges.size(); ++ri) {
            std::vector<std::vector<double>> rows;
            for (const GroupRef& g : m.pooled)
              if (g.varied_param() == param && m.label(g.method(), g.run) == methods[mi] &&
                  g.domain() == d && g.range() == ranges[ri])
                rows.push_back({g.varied_value(), fl(g.stat(metric, "median")),
                                fl(g.stat(metric, "p25")), fl(g.stat(metric, "p75"))});
            std::sort(rows.begin(), rows.end());
            const bool titled = &d == &domains.front() && mi == 0;
            p.layers.push_back({rows, "1:2:3:4",
                                fmt::format("yerrorlines lw 2 pt 7 lc rgb '{}'", palette_color(ri)),
                                titled ? ranges[ri] : ""});
          }
          f.panels.push_back(std::move(p));
        }
      html += ctx.figure(f, fmt::format("Median {} (bars: interquartile range) against {}, one "
                                        "panel per method and domain, one line per range, the "
                                        "same y axis in every panel.",
                                        metric_label(metric), param));
    }
  }
  return html;
}

}  // namespace

std::string section_pictures(ReportContext& ctx) {
  std::string html = "<h3>Success rates</h3>\n" + success_heatmap(ctx);
  html += "<h3>The sim-vs-real gap</h3>\n" + gap_dot_plot(ctx);
  html += "<h3>Robustness</h3>\n" + robustness_multiples(ctx);
  return html;
}

}  // namespace calibench::reports
