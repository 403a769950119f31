#pragma once
// Reports from sweep results: one self-contained HTML page (inline CSS, figures as relative
// files, opens from disk with no network), a Markdown summary and CSV tables.
//
//   REPORT_DIR/index.html      the report (8 sections, see write_report)
//   REPORT_DIR/summary.md      paper-style table, gaps and success rates, for papers/READMEs
//   REPORT_DIR/tables/*.csv    every table, numbers at full precision
//   REPORT_DIR/figures/*.{png,svg}   gnuplot figures (scripts and data beside them)
//   REPORT_DIR/overlays/*.jpg  the visual grid's cells
#include <filesystem>
#include <string>
#include <vector>

#include "calibench/core/progress.hpp"
#include "calibench/reports/gnuplot.hpp"

namespace calibench::reports {

namespace fs = std::filesystem;

struct ReportSettings {
  fs::path results_dir;                ///< the sweep to report on
  std::vector<fs::path> compare_dirs;  ///< further sweeps shown beside it
  fs::path out_dir;                    ///< written (created when missing)
  fs::path published_path;             ///< literature numbers; empty = the repository's copy
  std::string title = "calibench report";
  int grid_cell_width_px = 620;  ///< width of one visual-grid cell (pixels)
  int max_grid_methods = 8;      ///< columns of the visual grid at most
  bool visual_grid = true;       ///< load frames and draw the projection grid
  GnuplotSettings gnuplot;
};

struct ReportResult {
  fs::path html;      ///< REPORT_DIR/index.html
  fs::path markdown;  ///< REPORT_DIR/summary.md
  std::vector<fs::path> csv_files;
  std::vector<fs::path> figures;  ///< PNG and SVG files
  std::vector<fs::path> overlay_images;
  bool partial = false;               ///< some input was missing or the sweep incomplete
  std::vector<std::string> warnings;  ///< why partial, and figures that could not be drawn
  std::vector<std::string> notes;     ///< not problems: e.g. records recomputed under new metrics
  std::size_t n_records = 0;          ///< trials reported on (all folders)
  std::vector<std::string> sections;  ///< ids of the HTML sections written, in order
};

/// Writes the report. Sections: 1 paper-style table beside the literature, 2 distributions
/// (box plots, ECDFs, error against initial decalibration), 3 per-axis errors and success
/// rates, 4 sim-vs-real gap, 5 robustness sweeps, 6 the visual grid, 7 runtime, 8 provenance.
/// Throws ConfigError when results_dir (or a compare dir) is not a folder; incomplete input
/// yields a report marked PARTIAL with the reasons in `warnings`.
ReportResult write_report(const ReportSettings& settings, const ProgressCallback& progress = {});

}  // namespace calibench::reports
