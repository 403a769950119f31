#pragma once
// A table as the report shows it, rendered three ways: HTML, Markdown and CSV. A cell holds a
// number (with an optional confidence interval) or text; CSV keeps full precision and writes
// an interval as two extra columns (NAME_ci_lo, NAME_ci_hi).
#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace calibench::reports {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Cell {
  std::string text;  ///< shown when the value is NaN (or beside it as a note)
  double value = kNaN;
  double lo = kNaN, hi = kNaN;  ///< confidence interval, NaN when none
  std::string css;              ///< optional CSS class of the HTML cell
  static Cell num(double v, double lo = kNaN, double hi = kNaN) { return Cell{"", v, lo, hi, ""}; }
  static Cell str(std::string s) { return Cell{std::move(s), kNaN, kNaN, kNaN, ""}; }
};

struct Column {
  Column(std::string name_, std::string csv_name_, int precision_ = 3, bool with_ci_ = false,
         std::string group_ = {})
      : name(std::move(name_)),
        csv_name(std::move(csv_name_)),
        precision(precision_),
        with_ci(with_ci_),
        group(std::move(group_)) {}
  std::string name;      ///< header in HTML/Markdown
  std::string csv_name;  ///< header in CSV (snake_case)
  int precision = 3;     ///< significant digits shown (CSV writes the shortest exact form)
  bool with_ci = false;  ///< CSV gets _ci_lo and _ci_hi columns
  std::string group;     ///< optional spanning header above (HTML)
};

struct Table {
  std::string id;  ///< HTML id and CSV file stem
  std::string title;
  std::string caption;
  std::vector<Column> columns;
  std::vector<std::vector<Cell>> rows;

  std::string html() const;
  std::string markdown() const;
  std::string csv() const;
};

/// A number for display: `digits` significant digits, no exponent for ordinary magnitudes.
std::string format_number(double v, int digits = 3);
std::string html_escape(const std::string& text);

}  // namespace calibench::reports
