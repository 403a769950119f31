// calibench compare-domains SIM... --real REAL... --out DIR [--frames N] [--no-figures]
//   LiDAR, image and cross-modal statistics of simulated against real datasets (issue #27).
#include <memory>

#include <fmt/format.h>

#include "calibench/core/dataset.hpp"
#include "calibench/core/error.hpp"
#include "calibench/reports/domain_report.hpp"
#include "calibench/validate/domain_stats.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

struct CompareDomainsOptions {
  std::vector<std::string> sim, real;
  std::string out;
  std::size_t frames = 0;
  validate::DomainStatsSettings stats;
  bool no_figures = false, quiet = false;
};

std::vector<validate::DatasetDomainStats> measure(const std::vector<std::string>& paths, bool real,
                                                  const CompareDomainsOptions& o) {
  validate::CompareDomainsSettings settings;
  settings.max_frames = o.frames;
  settings.stats = o.stats;
  std::vector<validate::DatasetDomainStats> out;
  for (const std::string& path : paths) {
    const auto dataset = open_dataset(path);
    ProgressBar bar(std::string(real ? "real " : "sim ") + dataset->label, !o.quiet);
    out.push_back(validate::dataset_domain_stats(*dataset, real, settings, bar.callback()));
    bar.finish();
  }
  return out;
}

int run_compare_domains(const CompareDomainsOptions& o) {
  if (o.sim.empty()) throw ConfigError("compare-domains: give at least one simulated dataset");
  if (o.real.empty()) throw ConfigError("compare-domains: --real needs at least one dataset");
  // Open everything first: a wrong path fails before any statistic is computed.
  for (const auto* list : {&o.sim, &o.real})
    for (const std::string& p : *list) open_dataset(p);
  o.stats.validate();
  validate::DomainComparison c =
      validate::compare_domains(measure(o.sim, false, o), measure(o.real, true, o), o.stats);
  reports::DomainReportSettings rs;
  rs.figures = !o.no_figures;
  const reports::DomainReportResult r = reports::write_domain_report(c, o.out, rs);
  fmt::print("{:<26} {:>11} {:>19} {:>9} {:>7} {:>9}  {}\n", "statistic", "sim", "real (min-max)",
             "W1", "KS", "real W1", "within");
  for (const validate::StatisticComparison& s : c.statistics)
    fmt::print("{:<26} {:>11.4g} {:>9.4g}-{:<9.4g} {:>9.3g} {:>7.3f} {:>9.3g}  {}\n",
               s.name + (s.histogram ? "*" : ""), s.sim.mean, s.real.min, s.real.max, s.w1, s.ks,
               s.real_w1, s.within ? "yes" : "NO");
  fmt::print("(* histogram: sim and real are the pooled means; within = W1 <= real W1)\n");
  fmt::print("{} of {} statistics within the real frame-to-frame spread\n", c.within_count(),
             c.statistics.size());
  fmt::print("wrote {} and {}\n", r.json.string(), r.markdown.string());
  return 0;
}

CALIBENCH_COMMAND(
    "compare-domains",
    "Compare simulated datasets with real ones: LiDAR, image and cross-modal statistics, "
    "Wasserstein-1 and KS distances against the real frame-to-frame spread, JSON and a report",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<CompareDomainsOptions>();
      sub.add_option("sim", o->sim, "Simulated dataset folders (e.g. from calibench generate)")
          ->required()
          ->check(CLI::ExistingDirectory);
      sub.add_option("--real", o->real, "Real dataset folders (KITTI odometry, raw or object)")
          ->required()
          ->check(CLI::ExistingDirectory);
      sub.add_option("--out", o->out, "Output folder (compare-domains.json, .md, figures/)")
          ->required();
      sub.add_option("--frames", o->frames,
                     "Frames per dataset, evenly spaced; 0 reads every frame")
          ->capture_default_str();
      sub.add_option("--canny", o->stats.canny_low, "Canny low threshold (grey levels)")
          ->capture_default_str();
      sub.add_option("--canny-high", o->stats.canny_high, "Canny high threshold (grey levels)")
          ->capture_default_str();
      sub.add_option("--firings", o->stats.firings_per_revolution,
                     "Firings per ring and turn, the ray-drop baseline (HDL-64E: 2083)")
          ->capture_default_str();
      sub.add_flag("--no-figures", o->no_figures, "Skip the gnuplot histograms");
      sub.add_flag("--quiet", o->quiet, "No progress bars");
      return [o] { return run_compare_domains(*o); };
    });

}  // namespace
}  // namespace calibench::cli
