#include "table.hpp"

#include <fmt/format.h>

namespace calibench::reports {

std::string format_number(double v, int digits) {
  if (std::isnan(v)) return "–";
  if (std::isinf(v)) return v > 0 ? "∞" : "-∞";
  const double a = std::fabs(v);
  if (a == 0.0) return "0";
  if (a < 1e9 && v == std::floor(v) && digits >= 6) return fmt::format("{:.0f}", v);  // counts
  if (a >= 1e6 || a < 1e-4) return fmt::format("{:.{}e}", v, std::max(0, digits - 1));
  // Significant digits, but never fewer decimals than needed to keep `digits` of them.
  const int magnitude = static_cast<int>(std::floor(std::log10(a)));
  const int decimals = std::max(0, digits - 1 - magnitude);
  return fmt::format("{:.{}f}", v, decimals);
}

std::string html_escape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

namespace {

std::string display(const Cell& c, const Column& col, bool html) {
  if (std::isnan(c.value)) return html ? html_escape(c.text) : c.text;
  std::string s = format_number(c.value, col.precision);
  if (!std::isnan(c.lo) && !std::isnan(c.hi)) {
    const std::string ci = fmt::format("[{}, {}]", format_number(c.lo, col.precision),
                                       format_number(c.hi, col.precision));
    s += html ? " <span class=\"ci\">" + ci + "</span>" : " " + ci;
  }
  if (!c.text.empty()) s += " " + (html ? html_escape(c.text) : c.text);
  return s;
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::string csv_number(double v) {
  return std::isnan(v) ? std::string() : fmt::format("{}", v);
}

}  // namespace

std::string Table::html() const {
  std::string out = fmt::format("<table class=\"data\" id=\"tbl-{}\">\n<thead>", id);
  bool grouped = false;
  for (const Column& c : columns) grouped |= !c.group.empty();
  if (grouped) {
    out += "<tr>";
    for (std::size_t i = 0; i < columns.size();) {
      std::size_t j = i + 1;
      while (j < columns.size() && columns[j].group == columns[i].group) ++j;
      out += fmt::format("<th colspan=\"{}\" class=\"{}\">{}</th>", j - i,
                         columns[i].group.empty() ? "" : "grp", html_escape(columns[i].group));
      i = j;
    }
    out += "</tr>";
  }
  out += "<tr>";
  for (const Column& c : columns) out += "<th>" + html_escape(c.name) + "</th>";
  out += "</tr></thead>\n<tbody>\n";
  for (const auto& row : rows) {
    out += "<tr>";
    for (std::size_t i = 0; i < columns.size() && i < row.size(); ++i) {
      const Cell& cell = row[i];
      const bool numeric = !std::isnan(cell.value);
      std::string cls = cell.css;
      if (numeric) cls += cls.empty() ? "num" : " num";
      out += cls.empty() ? "<td>" : "<td class=\"" + cls + "\">";
      out += display(cell, columns[i], true) + "</td>";
    }
    out += "</tr>\n";
  }
  return out + "</tbody></table>\n";
}

std::string Table::markdown() const {
  std::string out;
  out += "|";
  for (const Column& c : columns) {
    out += " " + (c.group.empty() ? c.name : c.group + " " + c.name) + " |";
  }
  out += "\n|";
  for (std::size_t i = 0; i < columns.size(); ++i) out += "---|";
  out += "\n";
  for (const auto& row : rows) {
    out += "|";
    for (std::size_t i = 0; i < columns.size() && i < row.size(); ++i) {
      std::string s = display(row[i], columns[i], false);
      std::string escaped;
      for (char ch : s) escaped += ch == '|' ? std::string("\\|") : std::string(1, ch);
      out += " " + escaped + " |";
    }
    out += "\n";
  }
  return out;
}

std::string Table::csv() const {
  std::string out;
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (i) out += ",";
    out += csv_field(columns[i].csv_name);
    if (columns[i].with_ci) {
      out += "," + csv_field(columns[i].csv_name + "_ci_lo") + "," +
             csv_field(columns[i].csv_name + "_ci_hi");
    }
  }
  out += "\n";
  for (const auto& row : rows) {
    for (std::size_t i = 0; i < columns.size(); ++i) {
      if (i) out += ",";
      const Cell empty;
      const Cell& c = i < row.size() ? row[i] : empty;
      out += std::isnan(c.value) ? csv_field(c.text) : csv_number(c.value);
      if (columns[i].with_ci) out += "," + csv_number(c.lo) + "," + csv_number(c.hi);
    }
    out += "\n";
  }
  return out;
}

}  // namespace calibench::reports
