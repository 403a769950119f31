// calibench report RESULTS_DIR [--compare OTHER_DIR ...] --out REPORT_DIR
#if __has_include("calibench/reports/report.hpp")
#include <memory>

#include <fmt/format.h>

#include "calibench/core/progress.hpp"
#include "calibench/reports/report.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

struct ReportOptions {
  std::string results;
  std::vector<std::string> compare;
  std::string out;
  std::string published;
  std::string title = reports::ReportSettings{}.title;
  bool no_grid = false;
  bool quiet = false;
};

int run_report(const ReportOptions& o) {
  reports::ReportSettings settings;
  settings.results_dir = o.results;
  for (const std::string& c : o.compare) settings.compare_dirs.emplace_back(c);
  settings.out_dir = o.out;
  settings.published_path = o.published;
  settings.title = o.title;
  settings.visual_grid = !o.no_grid;
  if (!reports::gnuplot_available(settings.gnuplot)) {
    fmt::print(stderr,
               "calibench: warning: gnuplot (with the pngcairo and svg terminals) was not found; "
               "the report will have no figures (install Debian's gnuplot-nox)\n");
  }
  ProgressBar bar("report", !o.quiet);
  const reports::ReportResult r = reports::write_report(settings, bar.callback());
  bar.finish();
  if (r.partial) {
    fmt::print(stderr, "calibench: the results are incomplete; the report is marked PARTIAL:\n");
    for (const std::string& w : r.warnings) fmt::print(stderr, "  - {}\n", w);
  } else {
    for (const std::string& w : r.warnings) fmt::print(stderr, "calibench: warning: {}\n", w);
  }
  fmt::print("report   {} trials, {} figures, {} tables, {} grid images{}\n", r.n_records,
             r.figures.size() / 2, r.csv_files.size(), r.overlay_images.size(),
             r.partial ? " (PARTIAL)" : "");
  fmt::print("markdown {}\n", r.markdown.string());
  fmt::print("html     {}\n", r.html.string());
  return 0;
}

CALIBENCH_COMMAND(
    "report", "Write an HTML report (plus Markdown and CSV tables) from sweep results folders",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<ReportOptions>();
      sub.add_option("results", o->results, "Results folder of a sweep (calibench sweep --out)")
          ->required();
      sub.add_option("--compare", o->compare, "Further results folders shown beside it");
      sub.add_option("--out", o->out,
                     "Report folder to write (index.html, summary.md, tables/, figures/)")
          ->required();
      sub.add_option(
          "--published", o->published,
          "Literature numbers (YAML); default: the repository's reports/data/published.yaml");
      sub.add_option("--title", o->title, "Report title")->capture_default_str();
      sub.add_flag("--no-grid", o->no_grid, "Skip the visual grid (no frames are loaded)");
      sub.add_flag("--quiet", o->quiet, "No progress bar");
      return [o] { return run_report(*o); };
    });

}  // namespace
}  // namespace calibench::cli
#endif
