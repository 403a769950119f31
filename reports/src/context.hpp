#pragma once
// State shared by the section writers while one report is written.
#include <string>
#include <vector>

#include "calibench/reports/published.hpp"
#include "calibench/reports/report.hpp"
#include "figures.hpp"
#include "model.hpp"
#include "table.hpp"

namespace calibench::reports {

struct ReportContext {
  const ReportSettings& settings;
  ReportModel model;
  PublishedNumbers published;
  fs::path figures_dir, tables_dir, overlays_dir;
  std::vector<Table> tables;  ///< every table, written as CSV at the end
  ReportResult& result;
  std::vector<std::string> markdown_tables;  ///< ids of tables that go into summary.md

  /// Draws the figure; returns its HTML (or a visible note when gnuplot failed, which is
  /// also added to the warnings).
  std::string figure(const FigureScript& figure, const std::string& caption);
  /// Registers the table for CSV and returns its HTML with title and caption.
  std::string table(Table table, bool in_markdown = false);
};

// Section writers: each returns the HTML body of its section.
std::string section_answer(ReportContext& ctx);
std::string section_pictures(ReportContext& ctx);
std::string section_paper_table(ReportContext& ctx);
std::string section_distributions(ReportContext& ctx);
std::string section_axes_success(ReportContext& ctx);
std::string section_gap(ReportContext& ctx);
std::string section_robustness(ReportContext& ctx);
std::string section_visual_grid(ReportContext& ctx, const ProgressCallback& progress);
std::string section_runtime(ReportContext& ctx);
/// Box plot of the time per trial (drawn in section_figures.cpp with the other box plots).
std::string runtime_figure(ReportContext& ctx);
std::string section_provenance(ReportContext& ctx);

/// The metric definitions, stated once at the top of the report (HTML and Markdown).
std::string metric_definitions_html();
std::string metric_definitions_markdown();

/// Degree sign and units for metric keys.
std::string metric_label(const std::string& metric);

}  // namespace calibench::reports
