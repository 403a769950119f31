#pragma once
// The report section of `calibench compare-domains`: a Markdown page with the statistics
// table (sim against the real frame-to-frame spread) and overlaid histograms drawn by gnuplot,
// beside the comparison's JSON file. Reads validate's DomainComparison only.
#include <filesystem>
#include <string>
#include <vector>

#include "calibench/reports/gnuplot.hpp"
#include "calibench/validate/domain_stats.hpp"

namespace calibench::reports {

struct DomainReportSettings {
  bool figures = true;  ///< draw the histograms with gnuplot (off: table and JSON only)
  GnuplotSettings gnuplot;
};

struct DomainReportResult {
  fs::path json, markdown;
  std::vector<fs::path> figures;  ///< PNG files, one per histogram statistic
};

/// The statistics table as Markdown (one row per statistic, pass/fail against the spread).
std::string domain_table_markdown(const validate::DomainComparison& comparison);

/// Writes DIR/compare-domains.json, DIR/compare-domains.md and DIR/figures/domain-*.{gp,svg,png}
/// atomically. Throws Error when gnuplot fails (with figures on).
DomainReportResult write_domain_report(const validate::DomainComparison& comparison,
                                       const fs::path& dir,
                                       const DomainReportSettings& settings = {});

}  // namespace calibench::reports
