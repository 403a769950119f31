// Section 1, the answer: which method, how good, sim against real. One row per method, the
// literature's figures beside calibench's medians at each range on synthetic and real data,
// each cell coloured by how much better (green) or worse (red) than the identity it is. It
// must fit one 1,400 x 900 screen, so ranges go in column groups and, past six columns,
// into further tables of the same layout.
#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "context.hpp"

namespace calibench::reports {

namespace {

constexpr std::size_t kMaxColumns = 6;  ///< (range, domain) cells per table row

std::string domain_name(const std::string& d) {
  return d == "sim" ? "synthetic" : d == "real" ? "real KITTI" : d;
}

// The protocol the headline shows: uniform per axis (the literature's) when the sweep has it.
std::string headline_protocol(const ReportModel& m) {
  std::vector<std::string> protocols;
  for (const GroupRef& g : m.pooled)
    if (!g.varied() &&
        std::find(protocols.begin(), protocols.end(), g.protocol()) == protocols.end())
      protocols.push_back(g.protocol());
  if (std::find(protocols.begin(), protocols.end(), "uniform") != protocols.end()) return "uniform";
  return protocols.empty() ? std::string() : protocols.front();
}

// Green for better than the identity, red for worse, white at the same: by the geometric mean
// of the rotation and translation median ratios, on a log scale (0.1x is full green).
std::string ratio_colour(double ratio) {
  if (!std::isfinite(ratio) || ratio <= 0) return "#ffffff";
  const double x = std::clamp(std::log10(ratio), -1.0, 0.5);
  const auto mix = [](int a, int b, double t) {
    return static_cast<int>(std::lround(a + (b - a) * t));
  };
  if (x < 0) {
    const double t = -x;  // 0..1
    return fmt::format("#{:02x}{:02x}{:02x}", mix(255, 116, t), mix(255, 198, t), mix(255, 157, t));
  }
  const double t = x / 0.5;
  return fmt::format("#{:02x}{:02x}{:02x}", mix(255, 240, t), mix(255, 128, t), mix(255, 128, t));
}

std::string num(double v) {
  return std::isfinite(v) ? format_number(v) : "–";
}
std::string num2(double v) {
  return std::isfinite(v) ? format_number(v, 2) : "–";
}

std::string literature_cell(const PublishedEntry* e) {
  if (!e) return "<td class=\"lit\">–</td>";
  return fmt::format(
      "<td class=\"lit\"><div class=\"v\">{:g}° · {:g} cm</div><div class=\"s\">@ {}</div></td>",
      e->rot_deg, e->trans_cm, html_escape(e->range));
}

struct AnswerColumn {
  std::string range, domain;
};
struct AnswerRow {
  std::string run, method;
};

// The (range, domain) columns that some method of some run has a result at.
std::vector<AnswerColumn> answer_columns(const ReportModel& m, const std::string& protocol) {
  std::vector<AnswerColumn> columns;
  for (const std::string& r : m.ranges)
    for (const std::string& d : m.domains) {
      bool any = false;
      for (const std::string& method : m.methods)
        for (const ResultsFolder* run : m.runs)
          any |= m.pooled_group(run->label, method, r, protocol, d) != nullptr;
      if (any) columns.push_back({r, d});
    }
  return columns;
}

// The (run, method) rows with a result in some column.
std::vector<AnswerRow> answer_rows(const ReportModel& m, const std::vector<AnswerColumn>& columns,
                                   const std::string& protocol) {
  std::vector<AnswerRow> rows;
  for (const ResultsFolder* run : m.runs)
    for (const std::string& method : m.methods) {
      bool any = false;
      for (const AnswerColumn& c : columns)
        any |= m.pooled_group(run->label, method, c.range, protocol, c.domain) != nullptr;
      if (any) rows.push_back({run->label, method});
    }
  return rows;
}

// The data behind the page, for CSV and Markdown (one row per method): its columns.
Table answer_table(const ReportModel& m, const std::vector<AnswerColumn>& columns) {
  Table t;
  t.id = "headline";
  t.title = "The answer: median errors per method, synthetic and real";
  t.columns = {{"Method", "method"}};
  if (m.multi_run()) t.columns.push_back({"Run", "run"});
  t.columns.push_back({"Published", "published"});
  t.columns.push_back({"Re-run (seed study)", "rerun"});
  for (const AnswerColumn& c : columns) {
    const std::string p = c.domain + "_" + c.range;
    const std::string grp = c.range + ", " + domain_name(c.domain);
    t.columns.push_back({"rot median (°)", p + "_rot_median_deg", 3, true, grp});
    t.columns.push_back({"trans median (cm)", p + "_trans_median_cm", 3, true, grp});
    t.columns.push_back({"rot / identity", p + "_rot_ratio", 3, false, grp});
    t.columns.push_back({"trans / identity", p + "_trans_ratio", 3, false, grp});
    t.columns.push_back({"failed (%)", p + "_failed_pct", 3, false, grp});
  }
  return t;
}

// Opens the HTML table of columns [start, end): the range groups over the domain headings.
std::string table_head(const std::vector<AnswerColumn>& columns, std::size_t start,
                       std::size_t end) {
  std::string html =
      "<div class=\"headwrap\"><table class=\"headline\" id=\"" +
      std::string(start == 0 ? "headline" : fmt::format("headline-{}", start / kMaxColumns)) +
      "\"><colgroup><col class=\"c-method\"><col class=\"c-lit\"><col class=\"c-lit\">"
      "</colgroup><thead><tr><th rowspan=\"2\">Method</th><th rowspan=\"2\">Published</th>"
      "<th rowspan=\"2\">Re-run<br><span class=\"s\">seed study</span></th>";
  for (std::size_t k = start; k < end;) {
    std::size_t span = 0;
    while (k + span < end && columns[k + span].range == columns[k].range) ++span;
    html +=
        fmt::format("<th colspan=\"{}\" class=\"rg\">{}</th>", span, html_escape(columns[k].range));
    k += span;
  }
  html += "</tr><tr>";
  for (std::size_t k = start; k < end; ++k)
    html += "<th class=\"dom\">" + html_escape(domain_name(columns[k].domain)) + "</th>";
  html += "</tr></thead><tbody>\n";
  return html;
}

// A literature entry as the CSV gives it.
std::string literature_text(const PublishedEntry* e) {
  return e ? fmt::format("{:g} deg / {:g} cm @ {}", e->rot_deg, e->trans_cm, e->range) : "–";
}

// One method's figures at one column: medians, their ratios to the identity's, failures.
struct ColumnFigures {
  double rot, trans, rot_ratio, trans_ratio, failed;
};

ColumnFigures column_figures(const GroupRef& g, const GroupRef* id) {
  ColumnFigures f;
  f.rot = g.stat("rot_deg", "median");
  f.trans = g.stat("trans_cm", "median");
  f.rot_ratio = id ? f.rot / id->stat("rot_deg", "median") : kNaN;
  f.trans_ratio = id ? f.trans / id->stat("trans_cm", "median") : kNaN;
  const double n = json_number(*g.g, "n");
  f.failed = n > 0 ? 100.0 * json_number(*g.g, "n_failed") / n : kNaN;
  return f;
}

// The page's cell of one method at one column, coloured by its ratio to the identity.
std::string result_cell(const GroupRef& g, const ColumnFigures& f, bool baseline, bool outside) {
  const std::string ratio_text =
      baseline ? std::string("baseline")
               : fmt::format("×{} · ×{}", num2(f.rot_ratio), num2(f.trans_ratio));
  return fmt::format(
      "<td class=\"cell\" style=\"background:{}\"><div class=\"v\">{}° · {} cm{}</div>"
      "<div class=\"s\">[{}, {}] · [{}, {}]</div><div class=\"s\">{}</div>{}"
      "<div class=\"s\">mean {}° · {} cm</div></td>",
      baseline ? std::string("#f4f4f4") : ratio_colour(std::sqrt(f.rot_ratio * f.trans_ratio)),
      num(f.rot), num(f.trans), outside ? " †" : "", num2(g.ci("rot_deg", "median_ci", 0)),
      num2(g.ci("rot_deg", "median_ci", 1)), num2(g.ci("trans_cm", "median_ci", 0)),
      num2(g.ci("trans_cm", "median_ci", 1)), ratio_text,
      // A line of its own: appended to the ratios it was cut off in a narrow column.
      f.failed > 0 ? fmt::format("<div class=\"s\"><b>{}% failed</b></div>", num(f.failed))
                   : std::string(),
      num(g.stat("rot_deg", "mean")), num(g.stat("trans_cm", "mean")));
}

// One row of the HTML table of columns [start, end); `csv_row` gets the row's CSV cells at
// every column. Sets `any_outside` where a start lies outside the trained range.
std::string answer_row(const ReportContext& ctx, const AnswerRow& row,
                       const std::vector<AnswerColumn>& columns, const std::string& protocol,
                       std::size_t start, std::size_t end, std::vector<Cell>& csv_row,
                       bool& any_outside) {
  const ReportModel& m = ctx.model;
  const PublishedEntry* pub = ctx.published.table2(row.method, "published");
  const PublishedEntry* rerun = ctx.published.table2(row.method, "rerun");
  std::string html = "<tr><th class=\"method\">" + html_escape(m.label(row.method, row.run)) +
                     "</th>" + literature_cell(pub) + literature_cell(rerun);
  csv_row = {Cell::str(row.method)};
  if (m.multi_run()) csv_row.push_back(Cell::str(row.run));
  csv_row.push_back(Cell::str(literature_text(pub)));
  csv_row.push_back(Cell::str(literature_text(rerun)));
  for (std::size_t k = 0; k < columns.size(); ++k) {
    const AnswerColumn& c = columns[k];
    const GroupRef* g = m.pooled_group(row.run, row.method, c.range, protocol, c.domain);
    const GroupRef* id = m.pooled_group(row.run, "identity", c.range, protocol, c.domain);
    if (!g) {
      if (k >= start && k < end) html += "<td class=\"cell empty\">–</td>";
      for (int i = 0; i < 5; ++i) csv_row.push_back(Cell::str("–"));
      continue;
    }
    const ColumnFigures f = column_figures(*g, id);
    csv_row.push_back(
        Cell::num(f.rot, g->ci("rot_deg", "median_ci", 0), g->ci("rot_deg", "median_ci", 1)));
    csv_row.push_back(
        Cell::num(f.trans, g->ci("trans_cm", "median_ci", 0), g->ci("trans_cm", "median_ci", 1)));
    csv_row.push_back(Cell::num(f.rot_ratio));
    csv_row.push_back(Cell::num(f.trans_ratio));
    csv_row.push_back(Cell::num(f.failed));
    if (k < start || k >= end) continue;
    const bool outside = m.starts_outside_trained_range(row.run, row.method, c.range);
    any_outside |= outside;
    html += result_cell(*g, f, row.method == "identity", outside);
  }
  return html + "</tr>\n";
}

}  // namespace

std::string section_answer(ReportContext& ctx) {
  const ReportModel& m = ctx.model;
  const std::string protocol = headline_protocol(m);
  const std::vector<AnswerColumn> columns = answer_columns(m, protocol);
  const std::vector<AnswerRow> rows = answer_rows(m, columns, protocol);
  if (rows.empty() || columns.empty())
    return "<p class=\"note\">No results to show yet: the sweep has recorded no trial without a "
           "robustness axis.</p>\n";

  Table t = answer_table(m, columns);
  std::string html;
  bool any_outside = false;
  for (std::size_t start = 0; start < columns.size(); start += kMaxColumns) {
    const std::size_t end = std::min(columns.size(), start + kMaxColumns);
    html += table_head(columns, start, end);
    for (const AnswerRow& row : rows) {
      std::vector<Cell> csv_row;
      html += answer_row(ctx, row, columns, protocol, start, end, csv_row, any_outside);
      if (start == 0) t.rows.push_back(std::move(csv_row));
    }
    html += "</tbody></table></div>\n";
  }
  std::string caption = fmt::format(
      "Rotation · translation, medians over trials (protocol {}), [95% bootstrap CIs]; × is the "
      "median over the identity's median on the same range and data (the identity returns its "
      "start); green: better than the identity, red: worse. Means beside the literature's, "
      "which are means: published as the seed study quotes them, and the study's own re-run.",
      protocol);
  if (any_outside)
    caption += " †: the start lies outside the range the method's first network was trained for.";
  t.caption = caption;
  html += "<p class=\"caption\">" + html_escape(caption) +
          fmt::format(
              " <span class=\"files\">CSV: <a href=\"tables/{0}.csv\">tables/{0}.csv</a>"
              "</span></p>\n",
              t.id);
  ctx.tables.push_back(std::move(t));
  ctx.markdown_tables.push_back("headline");
  return html;
}

}  // namespace calibench::reports
