#include "calibench/reports/domain_report.hpp"

#include <cmath>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "calibench/core/io_util.hpp"
#include "figures.hpp"

namespace calibench::reports {

namespace {

std::string num(double x) {
  if (!std::isfinite(x)) return "-";
  const double a = std::abs(x);
  if (a != 0 && (a < 1e-3 || a >= 1e5)) return fmt::format("{:.3g}", x);
  if (a >= 100) return fmt::format("{:.0f}", x);
  if (a >= 1) return fmt::format("{:.2f}", x);
  return fmt::format("{:.4f}", x);
}

// One layer per histogram: bin centre, share of the total (steps through the bin edges).
PlotLayer histogram_layer(const validate::Histogram& h, const std::string& title,
                          const std::string& style) {
  PlotLayer layer;
  const std::vector<double> p = h.normalized();
  for (std::size_t i = 0; i < p.size(); ++i)
    layer.rows.push_back({h.lo + static_cast<double>(i) * h.bin_width(), p[i]});
  if (!p.empty()) layer.rows.push_back({h.hi, p.back()});
  layer.using_spec = "1:2";
  layer.with_spec = "steps " + style;
  layer.title = title;
  return layer;
}

FigureScript histogram_figure(const validate::DomainComparison& c, const std::string& name) {
  FigureScript f;
  f.name = "domain-" + name;
  f.title = name + ": simulated datasets against the real frames";
  f.xlabel = validate::statistic_unit(name);
  f.ylabel = "share";
  std::size_t colour = 0;
  for (const validate::DatasetDomainStats& d : c.sim) {
    const auto it = d.pooled.find(name);
    if (it == d.pooled.end() || it->second.total() <= 0) continue;
    f.layers.push_back(histogram_layer(it->second, "sim " + d.label,
                                       "lw 2 lc rgb '" + palette_color(colour++) + "'"));
  }
  const auto rp = c.real_pooled.pooled.find(name);
  if (rp != c.real_pooled.pooled.end() && rp->second.total() > 0)
    f.layers.push_back(histogram_layer(rp->second, "real (pooled)", "lw 3 lc rgb '#000000'"));
  bool first = true;
  for (const validate::FrameDomainStats& fr : c.real_pooled.frames) {
    const auto it = fr.histograms.find(name);
    if (it == fr.histograms.end() || it->second.total() <= 0) continue;
    f.layers.push_back(
        histogram_layer(it->second, first ? "real frames" : "", "lw 1 dt 2 lc rgb '#7f7f7f'"));
    first = false;
  }
  return f;
}

}  // namespace

std::string domain_table_markdown(const validate::DomainComparison& c) {
  std::string s =
      "| statistic | unit | sim mean (min-max) | real mean (min-max) | W1 | KS | real spread "
      "W1 / KS | within |\n|---|---|---|---|---|---|---|---|\n";
  for (const validate::StatisticComparison& sc : c.statistics) {
    s += fmt::format("| {}{} | {} | {} ({}-{}) | {} ({}-{}) | {} | {} | {} / {} | {} |\n", sc.name,
                     sc.histogram ? " (histogram)" : "", validate::statistic_unit(sc.name),
                     num(sc.sim.mean), num(sc.sim.min), num(sc.sim.max), num(sc.real.mean),
                     num(sc.real.min), num(sc.real.max), num(sc.w1), num(sc.ks), num(sc.real_w1),
                     num(sc.real_ks), sc.within ? "yes" : "**no**");
  }
  return s;
}

DomainReportResult write_domain_report(const validate::DomainComparison& c, const fs::path& dir,
                                       const DomainReportSettings& settings) {
  fs::create_directories(dir);
  DomainReportResult r;
  r.json = dir / "compare-domains.json";
  write_file_atomic(r.json, validate::to_json(c).dump(1) + "\n");

  std::string md = "# Domain statistics: simulated against real\n\n";
  md += "Simulated datasets:\n\n";
  for (const auto& d : c.sim)
    md += fmt::format("- `{}` ({} frames): {}\n", d.label, d.frames.size(), d.path);
  md += "\nReal datasets:\n\n";
  for (const auto& d : c.real)
    md += fmt::format("- `{}` ({} frames): {}\n", d.label, d.frames.size(), d.path);
  md += fmt::format(
      "\n{} of {} statistics lie within the real frame-to-frame spread. A scalar is within when "
      "the simulated mean over frames lies between the smallest and the largest real frame; a "
      "histogram when its Wasserstein-1 distance from the pooled real histogram is at most the "
      "largest distance of one real frame from the other real frames pooled (leave one out). "
      "W1 is in the statistic's unit; KS is the largest CDF difference. Rings come from the "
      "elevation angle (nearest nominal HDL-64E beam); a ray drop is a firing without a return "
      "in a (ring, 5 degree azimuth) cell, against {} firings per ring and turn. The cross-modal "
      "statistics use each frame's ground-truth T_cam_lidar.\n\n",
      c.within_count(), c.statistics.size(), c.settings.firings_per_revolution);
  md += domain_table_markdown(c);
  if (settings.figures) {
    md += "\n## Histograms\n\n";
    for (const std::string& name : validate::histogram_statistic_names()) {
      const FigureScript f = histogram_figure(c, name);
      if (f.layers.empty()) continue;
      const DrawnFigure drawn = draw_figure(f, dir / "figures", settings.gnuplot);
      r.figures.push_back(drawn.png);
      md += fmt::format("![{}](figures/{}.svg)\n\n", name, f.name);
    }
  }
  r.markdown = dir / "compare-domains.md";
  write_file_atomic(r.markdown, md);
  return r;
}

}  // namespace calibench::reports
