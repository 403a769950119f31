#pragma once
// Figure scripts for gnuplot. A FigureScript is a description of one plot (axes, layers of
// data with gnuplot `using`/`with` clauses); draw_figure() writes it as a self-contained
// gnuplot script (data inline as datablocks) and runs gnuplot to produce NAME.svg and
// NAME.png. All drawing is gnuplot's: this only writes its input.
#include <filesystem>
#include <string>
#include <vector>

#include "calibench/reports/gnuplot.hpp"

namespace calibench::reports {

struct PlotLayer {
  std::vector<std::vector<double>> rows;  ///< data columns (NaN rows become blank lines)
  std::string using_spec;                 ///< e.g. "1:2"
  std::string with_spec;                  ///< e.g. "steps lw 2 lc rgb '#1f77b4'"
  std::string title;                      ///< legend entry; empty = notitle
};

struct FigureScript {
  std::string name;  ///< file stem
  std::string title, xlabel, ylabel;
  bool logx = false, logy = false;
  int width_px = 900, height_px = 480;
  bool wide = false;                  ///< shown across the page rather than two per row
  std::vector<std::string> settings;  ///< extra gnuplot `set ...` lines
  std::vector<PlotLayer> layers;
  /// Small multiples: when not empty, the figure is a gnuplot multiplot of these panels
  /// (each with its own title, labels, settings and layers; `layers` above is then unused),
  /// laid out `panel_rows` x `panel_cols`, with `settings` applied before every panel.
  std::vector<FigureScript> panels;
  int panel_rows = 1, panel_cols = 1;
};

struct DrawnFigure {
  fs::path png, svg;
};

/// Writes figures_dir/NAME.gp and runs gnuplot; throws Error when gnuplot fails.
DrawnFigure draw_figure(const FigureScript& figure, const fs::path& figures_dir,
                        const GnuplotSettings& settings);

/// A fixed, colour-blind-friendly palette; the same method gets the same colour everywhere.
std::string palette_color(std::size_t index);

}  // namespace calibench::reports
