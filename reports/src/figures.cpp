#include "figures.hpp"

#include <cmath>

#include <fmt/format.h>

#include "calibench/core/io_util.hpp"

namespace calibench::reports {

std::string palette_color(std::size_t index) {
  // Okabe-Ito, then a few extras.
  static const char* colors[] = {"#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00",
                                 "#56B4E9", "#000000", "#F0E442", "#8c564b", "#7f7f7f"};
  return colors[index % (sizeof(colors) / sizeof(colors[0]))];
}

namespace {

std::string datablock(const std::string& name, const std::vector<std::vector<double>>& rows) {
  std::string out = fmt::format("${} << EOD\n", name);
  for (const auto& row : rows) {
    bool blank = row.empty();
    for (double v : row) blank |= std::isnan(v) && row.size() == 1;
    if (blank) {
      out += "\n";
      continue;
    }
    for (std::size_t i = 0; i < row.size(); ++i) {
      if (i) out += ' ';
      out += std::isfinite(row[i]) ? fmt::format("{:.9g}", row[i]) : std::string("NaN");
    }
    out += '\n';
  }
  return out + "EOD\n";
}

}  // namespace

namespace {

// The axes and style settings of one plot (a figure or one panel of it).
std::string axes_settings(const FigureScript& f) {
  std::string s = "set title " + gnuplot_quote(f.title) + " font ',13'\n";
  s += "set xlabel " + gnuplot_quote(f.xlabel) + "\nset ylabel " + gnuplot_quote(f.ylabel) + "\n";
  s += "set grid ytics lc rgb '#dddddd' lw 1 lt 1\nset border 3 lc rgb '#444444'\n";
  s += "set tics nomirror out\nset key outside right top box lc rgb '#cccccc' font ',10'\n";
  s += f.logx ? "set logscale x\n" : "unset logscale x\n";
  s += f.logy ? "set logscale y\nset format y '%g'\n" : "unset logscale y\nset format y '% h'\n";
  return s;
}

// The plot command of one plot; its layers' datablocks are named PREFIX0, PREFIX1, ...
std::string plot_command(const FigureScript& f, const std::string& prefix) {
  if (f.layers.empty())
    return "set label 1 'no data' at graph 0.5, 0.5 center\nplot NaN notitle\nunset label 1";
  std::string plot = "plot ";
  for (std::size_t i = 0; i < f.layers.size(); ++i) {
    const PlotLayer& layer = f.layers[i];
    if (i) plot += ", \\\n     ";
    plot += fmt::format("${}{} using {} with {} ", prefix, i, layer.using_spec, layer.with_spec);
    plot += layer.title.empty() ? std::string("notitle") : "title " + gnuplot_quote(layer.title);
  }
  return plot;
}

}  // namespace

DrawnFigure draw_figure(const FigureScript& f, const fs::path& figures_dir,
                        const GnuplotSettings& settings) {
  fs::create_directories(figures_dir);
  std::string s = "# calibench report figure; run with: gnuplot " + f.name + ".gp\n";
  s += "set encoding utf8\nset datafile missing 'NaN'\n";
  std::string body;
  if (f.panels.empty()) {
    for (std::size_t i = 0; i < f.layers.size(); ++i)
      s += datablock(fmt::format("d{}", i), f.layers[i].rows);
    s += axes_settings(f);
    for (const std::string& line : f.settings) s += line + "\n";
    body = plot_command(f, "d") + "\n";
  } else {
    for (std::size_t p = 0; p < f.panels.size(); ++p)
      for (std::size_t i = 0; i < f.panels[p].layers.size(); ++i)
        s += datablock(fmt::format("p{}d{}", p, i), f.panels[p].layers[i].rows);
    // A multiplot cannot be replotted, so each terminal draws every panel again.
    body = fmt::format("set multiplot layout {},{} title {} font ',13'\n", f.panel_rows,
                       f.panel_cols, gnuplot_quote(f.title));
    for (std::size_t p = 0; p < f.panels.size(); ++p) {
      body += "reset\nset datafile missing 'NaN'\n";
      body += axes_settings(f.panels[p]);
      for (const std::string& line : f.settings) body += line + "\n";
      for (const std::string& line : f.panels[p].settings) body += line + "\n";
      body += plot_command(f.panels[p], fmt::format("p{}d", p)) + "\n";
    }
    body += "unset multiplot\n";
  }
  s += fmt::format(
      "set terminal svg size {},{} dynamic noenhanced font 'sans,11' background '#ffffff'\n",
      f.width_px, f.height_px);
  s += "set output " + gnuplot_quote(f.name + ".svg") + "\n" + body;
  s += fmt::format(
      "set terminal pngcairo size {},{} noenhanced font 'sans,10' background '#ffffff'\n",
      f.width_px, f.height_px);
  s += "set output " + gnuplot_quote(f.name + ".png") + "\n";
  s += f.panels.empty() ? std::string("replot\n") : body;
  s += "set output\n";
  const fs::path script = figures_dir / (f.name + ".gp");
  write_file_atomic(script, s);
  run_gnuplot(script, settings);
  return {figures_dir / (f.name + ".png"), figures_dir / (f.name + ".svg")};
}

}  // namespace calibench::reports
