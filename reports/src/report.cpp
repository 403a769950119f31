#include "calibench/reports/report.hpp"

#include <algorithm>
#include <cmath>
#include <functional>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/version.hpp"
#include "calibench/reports/results.hpp"
#include "context.hpp"
#include "style.hpp"

namespace calibench::reports {

std::string ReportContext::figure(const FigureScript& f, const std::string& caption) {
  try {
    const DrawnFigure drawn = draw_figure(f, figures_dir, settings.gnuplot);
    result.figures.push_back(drawn.png);
    result.figures.push_back(drawn.svg);
    return fmt::format(
        "<figure{3}><a href=\"figures/{0}.svg\"><img src=\"figures/{0}.png\" alt=\"{1}\"></a>"
        "<figcaption>{2} <span class=\"files\">(<a href=\"figures/{0}.svg\">SVG</a>, "
        "<a href=\"figures/{0}.png\">PNG</a>, <a "
        "href=\"figures/{0}.gp\">gnuplot</a>)</span></figcaption></figure>\n",
        f.name, html_escape(f.title), html_escape(caption), f.wide ? " class=\"wide\"" : "");
  } catch (const Error& e) {
    result.warnings.push_back(fmt::format("figure {} not drawn: {}", f.name, e.what()));
    return fmt::format("<p class=\"note\">Figure {} could not be drawn: {}</p>\n",
                       html_escape(f.name), html_escape(e.what()));
  }
}

std::string ReportContext::table(Table t, bool in_markdown) {
  // Rows that repeat another exactly (every cell the same) are shown once.
  std::size_t merged = 0;
  std::vector<std::vector<Cell>> unique;
  const auto same = [](const std::vector<Cell>& a, const std::vector<Cell>& b) {
    if (a.size() != b.size()) return false;
    const auto eq = [](double x, double y) { return (std::isnan(x) && std::isnan(y)) || x == y; };
    for (std::size_t i = 0; i < a.size(); ++i)
      if (a[i].text != b[i].text || !eq(a[i].value, b[i].value) || !eq(a[i].lo, b[i].lo) ||
          !eq(a[i].hi, b[i].hi))
        return false;
    return true;
  };
  for (auto& row : t.rows) {
    if (std::any_of(unique.begin(), unique.end(), [&](const auto& u) { return same(u, row); })) {
      ++merged;
      continue;
    }
    unique.push_back(std::move(row));
  }
  t.rows = std::move(unique);
  if (merged > 0)
    t.caption += fmt::format(" ({} row{} that repeated another exactly merged.)", merged,
                             merged == 1 ? "" : "s");
  std::string html = "<h3>" + html_escape(t.title) + "</h3>\n";
  if (t.rows.empty()) {
    html += "<p class=\"note\">No rows: the results hold nothing for this table.</p>\n";
  }
  html += "<div class=\"tablewrap\">" + t.html() + "</div>\n";
  if (!t.caption.empty()) html += "<p class=\"caption\">" + html_escape(t.caption) + "</p>\n";
  html += fmt::format("<p class=\"files\">CSV: <a href=\"tables/{0}.csv\">tables/{0}.csv</a></p>\n",
                      t.id);
  if (in_markdown) markdown_tables.push_back(t.id);
  tables.push_back(std::move(t));
  return html;
}

namespace {

struct SectionSpec {
  const char* id;
  const char* title;
};
constexpr SectionSpec kSections[] = {
    {"answer", "1. Which method, how good, sim against real"},
    {"pictures", "2. Comparisons"},
    {"grid", "3. Visual grid"},
    {"details", "4. Details"},
};

// The folded blocks of the details section, in order.
constexpr SectionSpec kDetails[] = {
    {"paper", "Table 2 in full, and errors per method and range"},
    {"distributions", "Distributions"},
    {"axes", "Per-axis errors and success rates"},
    {"gap", "Sim-vs-real gap: statistics"},
    {"robustness", "Robustness: the numbers"},
    {"runtime", "Runtime and ladder stages"},
    {"provenance", "Provenance"},
};

// On load, the page records on <body data-check> how many images loaded and how many rows each
// table has, so a headless browser's DOM dump shows whether the page rendered completely.
constexpr const char* kCheckScript = R"JS(
<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var failed = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); });
  var tables = {};
  var head = document.getElementById('headline');
  document.querySelectorAll('table.data').forEach(function (t) {
    tables[t.id] = t.querySelectorAll('tbody tr').length;
  });
  // Headline cells' lines that their column cuts off (ellipsis): text a reader cannot see.
  var clipped = Array.prototype.slice.call(
      document.querySelectorAll('table.headline td .s, table.headline td .v'))
      .filter(function (e) { return e.scrollWidth > e.clientWidth + 1; });
  document.body.setAttribute('data-check', JSON.stringify({
    images: imgs.length, loaded: imgs.length - failed.length, failed: failed.length,
    failed_src: failed.map(function (i) { return i.getAttribute('src'); }),
    tables: tables, sections: document.querySelectorAll('section.report').length,
    scroll_width: document.documentElement.scrollWidth,
    client_width: document.documentElement.clientWidth,
    headline_bottom: head ? head.getBoundingClientRect().bottom + window.scrollY : -1,
    headline_rows: head ? head.querySelectorAll('tbody tr').length : 0,
    open_details: document.querySelectorAll('details[open]').length,
    clipped: clipped.length,
    clipped_text: clipped.map(function (e) { return e.textContent; })
  }));
});
</script>
)JS";

std::string headline(const ReportModel& m, std::size_t n_records) {
  std::string methods, ranges, domains;
  for (const std::string& s : m.methods) methods += (methods.empty() ? "" : ", ") + s;
  for (const std::string& s : m.ranges) ranges += (ranges.empty() ? "" : ", ") + s;
  for (const std::string& s : m.domains)
    domains += (domains.empty() ? "" : " and ") + std::string(s == "sim"    ? "synthetic"
                                                              : s == "real" ? "real KITTI"
                                                                            : s);
  return fmt::format(
      "<p class=\"lede\"><b>{}</b> trials · methods: {} · decalibration ranges: {} · data: "
      "{}</p>\n",
      n_records, html_escape(methods.empty() ? "none" : methods),
      html_escape(ranges.empty() ? "none" : ranges),
      html_escape(domains.empty() ? "none" : domains));
}

// The results folders of the report (the first, then the ones to compare), each checked to be
// a folder, their labels made distinct.
std::vector<ResultsFolder> read_folders(const ReportSettings& settings) {
  std::vector<fs::path> dirs{settings.results_dir};
  dirs.insert(dirs.end(), settings.compare_dirs.begin(), settings.compare_dirs.end());
  for (const fs::path& d : dirs) {
    if (!fs::is_directory(d)) {
      throw ConfigError(
          fmt::format("results folder '{}' does not exist or is not a folder (expected the "
                      "output folder of a sweep, with manifest.json and records.jsonl)",
                      d.string()));
    }
  }
  std::vector<ResultsFolder> folders;
  for (const fs::path& d : dirs) folders.push_back(read_results_folder(d));
  // Runs must be told apart: suffix duplicate folder names.
  for (std::size_t i = 0; i < folders.size(); ++i) {
    for (std::size_t k = 0; k < i; ++k) {
      if (folders[k].label == folders[i].label) folders[i].label += fmt::format("-{}", i + 1);
    }
  }
  return folders;
}

using Tick = std::function<void(const std::string&)>;

// The bodies of the page's sections in kSections order; the last one folds the details.
std::vector<std::string> section_bodies(ReportContext& ctx, const Tick& tick) {
  std::vector<std::string> bodies;
  tick("headline");
  bodies.push_back(section_answer(ctx) + metric_definitions_html());
  tick("comparison figures");
  bodies.push_back(section_pictures(ctx));
  tick("visual grid");
  bodies.push_back(section_visual_grid(ctx, {}));
  std::vector<std::string> details;
  tick("tables");
  details.push_back(section_paper_table(ctx));
  tick("distribution figures");
  details.push_back(section_distributions(ctx));
  tick("per-axis errors");
  details.push_back(section_axes_success(ctx));
  tick("sim-vs-real gap");
  details.push_back(section_gap(ctx));
  tick("robustness");
  details.push_back(section_robustness(ctx));
  tick("runtime");
  details.push_back(section_runtime(ctx));
  tick("provenance");
  details.push_back(section_provenance(ctx));
  std::string folded =
      "<p>Everything behind the answer, folded: click a heading to open it. Every table is "
      "also a CSV file in <code>tables/</code>.</p>\n";
  for (std::size_t i = 0; i < details.size(); ++i)
    folded += fmt::format("<details class=\"more\" id=\"{}\"><summary>{}</summary>\n{}</details>\n",
                          kDetails[i].id, kDetails[i].title, details[i]);
  bodies.push_back(folded);
  return bodies;
}

// index.html: the header (runs, headline, partial and notes boxes, contents), the sections
// (recorded in result.sections), the footer and the check script.
std::string report_html(const ReportContext& ctx, const std::string& title,
                        const std::string& runs_text, const std::vector<std::string>& bodies,
                        ReportResult& result) {
  const ReportSettings& settings = ctx.settings;
  std::string html = "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>" +
                     html_escape(title) + "</title>\n<style>\n" + report_css() +
                     "</style>\n</head>\n<body>\n<header><h1>" + html_escape(settings.title) +
                     (result.partial ? " <span class=\"partial-tag\">PARTIAL</span>" : "") +
                     "</h1>\n";
  html += "<p class=\"runs\">Results: " + html_escape(runs_text) + " · calibench " +
          html_escape(version()) + "</p>\n";
  html += headline(ctx.model, result.n_records);
  if (result.partial) {
    html +=
        "<div class=\"partial\" id=\"partial\"><b>PARTIAL REPORT.</b> The results are incomplete; "
        "this "
        "report covers what was complete when it was written.<ul>";
    for (const std::string& w : result.warnings) html += "<li>" + html_escape(w) + "</li>";
    html += "</ul></div>\n";
  }
  if (!result.notes.empty()) {
    html += "<div class=\"notes\" id=\"notes\"><b>Notes.</b><ul>";
    for (const std::string& n : result.notes) html += "<li>" + html_escape(n) + "</li>";
    html += "</ul></div>\n";
  }
  html += "<nav><ol>";
  for (const SectionSpec& s : kSections)
    html += fmt::format("<li><a href=\"#{}\">{}</a></li>", s.id, s.title + 3);
  html += "</ol></nav></header>\n<main>\n";
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    html += fmt::format("<section class=\"report\" id=\"{}\"><h2>{}</h2>\n{}</section>\n",
                        kSections[i].id, kSections[i].title, bodies[i]);
    result.sections.push_back(kSections[i].id);
  }
  html +=
      "</main>\n<footer>Generated by <code>calibench report</code>. Self-contained: figures and "
      "overlays "
      "are files beside this page; nothing is fetched from the network.</footer>\n";
  html += kCheckScript;
  html += "</body></html>\n";
  return html;
}

// summary.md: the same order as the page: the answer, the comparison pictures, the grid, the
// details, then the sources.
std::string report_markdown(const ReportContext& ctx, const std::string& title,
                            const std::string& runs_text, const ReportResult& result) {
  std::string md = "# " + title + "\n\n";
  md += fmt::format("Results: {} · {} trials · calibench {}\n\n", runs_text, result.n_records,
                    version());
  md += metric_definitions_markdown() + "\n";
  for (const std::string& n : result.notes) md += "> Note: " + n + "\n\n";
  if (result.partial) {
    md += "> **PARTIAL**: the results are incomplete.\n";
    for (const std::string& w : result.warnings) md += ">\n> - " + w + "\n";
    md += "\n";
  }
  const auto md_table = [&](const std::string& id, const char* level) {
    for (const Table& t : ctx.tables) {
      if (t.id != id) continue;
      md += std::string(level) + " " + t.title + "\n\n" + t.markdown() + "\n";
      if (!t.caption.empty()) md += t.caption + "\n\n";
    }
  };
  md_table("headline", "##");
  md += "## Comparisons\n\n";
  for (const fs::path& f : result.figures) {
    const std::string stem = f.stem().string();
    if (f.extension() == ".png" &&
        (stem == "success_heatmap" || stem == "gap_dots" || stem.rfind("robust_", 0) == 0))
      md += "![" + stem + "](figures/" + f.filename().string() + ")\n\n";
  }
  md +=
      "## Visual grid\n\nT_init, T_est and T_gt per method on the same frames, with zoomed "
      "crops: `index.html`, section 3 (images in `overlays/`).\n\n## Details\n\n";
  for (const std::string& id : ctx.markdown_tables)
    if (id != "headline") md_table(id, "###");
  md += "## Sources\n\n";
  for (const auto& [key, citation] : ctx.published.sources)
    md += "- `[" + key + "]` " + citation + "\n";
  md += "\nFull report with figures and the visual grid: `index.html`.\n";
  return md;
}

}  // namespace

ReportResult write_report(const ReportSettings& settings, const ProgressCallback& progress) {
  if (settings.out_dir.empty()) throw ConfigError("report: no output folder given (--out)");
  const std::vector<ResultsFolder> folders = read_folders(settings);
  ReportResult result;
  fs::create_directories(settings.out_dir);
  result.html = settings.out_dir / "index.html";
  result.markdown = settings.out_dir / "summary.md";
  std::vector<const ResultsFolder*> runs;
  for (const ResultsFolder& f : folders) {
    runs.push_back(&f);
    result.partial |= f.partial;
    for (const std::string& p : f.problems) result.warnings.push_back(p);
    for (const std::string& n : f.notes) result.notes.push_back(n);
    result.n_records += f.records.size();
  }
  ReportContext ctx{settings,
                    build_model(runs),
                    {},
                    settings.out_dir / "figures",
                    settings.out_dir / "tables",
                    settings.out_dir / "overlays",
                    {},
                    result,
                    {}};
  fs::create_directories(ctx.figures_dir);
  fs::create_directories(ctx.tables_dir);
  fs::create_directories(ctx.overlays_dir);
  ctx.published = read_published(settings.published_path.empty() ? default_published_path()
                                                                 : settings.published_path);

  const std::size_t steps = 11;
  std::size_t step = 0;
  const Tick tick = [&](const std::string& what) {
    if (progress) progress(step++, steps, what);
  };
  const std::vector<std::string> bodies = section_bodies(ctx, tick);
  const std::string title = settings.title + (result.partial ? " (PARTIAL)" : "");
  std::string runs_text;
  for (const ResultsFolder& f : folders) runs_text += (runs_text.empty() ? "" : ", ") + f.label;
  const std::string html = report_html(ctx, title, runs_text, bodies, result);

  tick("writing files");
  for (const Table& t : ctx.tables) {
    const fs::path p = ctx.tables_dir / (t.id + ".csv");
    write_file_atomic(p, t.csv());
    result.csv_files.push_back(p);
  }
  write_file_atomic(result.markdown, report_markdown(ctx, title, runs_text, result));
  write_file_atomic(result.html, html);
  if (progress) progress(steps, steps, "done");
  return result;
}

}  // namespace calibench::reports
