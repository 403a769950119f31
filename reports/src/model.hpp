#pragma once
// The report's view of one or more results folders: summary groups tagged with their run,
// in a stable order (methods in a fixed preferred order, ranges by size).
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "calibench/reports/results.hpp"
#include "table.hpp"

namespace calibench::reports {

using nlohmann::json;

/// One summary group (one dataset x method x range x protocol x varied value) of one run.
struct GroupRef {
  std::string run;
  const json* g = nullptr;
  std::string dataset() const;
  std::string domain() const;
  std::string method() const;
  std::string range() const;
  std::string protocol() const;
  bool varied() const;  ///< part of a robustness sweep (varied_param set)
  std::string varied_param() const;
  double varied_value() const;
  /// STATS field of a metric ("rot_deg", "trans_cm", "seconds", ...); NaN when absent.
  double stat(const std::string& metric, const std::string& field) const;
  double ci(const std::string& metric, const std::string& field, int end) const;
};

/// One record of one run.
struct RecordRef {
  std::string run;
  const json* r = nullptr;
};

double json_number(const json& j, const std::string& key);
std::string json_string(const json& j, const std::string& key);

struct ReportModel {
  std::vector<const ResultsFolder*> runs;
  std::vector<GroupRef> groups;    ///< every group, sorted
  std::vector<RecordRef> records;  ///< every record
  std::vector<std::string> methods;
  std::vector<std::string> ranges;
  std::vector<std::string> domains;  ///< "sim" before "real"
  /// Groups pooled per domain (every sim dataset together, every real one together; the
  /// group's "dataset" is its domain), sorted like `groups`: what the headline and the
  /// comparison figures show. Owned by `pooled_summaries`.
  std::vector<GroupRef> pooled;
  std::vector<std::shared_ptr<const json>> pooled_summaries;
  /// The pooled group, or nullptr. `varied_value` NaN: the group without a robustness axis.
  const GroupRef* pooled_group(const std::string& run, const std::string& method,
                               const std::string& range, const std::string& protocol,
                               const std::string& domain) const;
  bool multi_run() const { return runs.size() > 1; }
  /// The range a learned method's first stage was trained for, as its records' diagnostics
  /// give it (rotation degrees, translation metres); NaN where no record says.
  std::pair<double, double> trained_range(const std::string& run, const std::string& method) const;
  /// Whether `range` (a label such as "25deg/1.5m") lies outside that trained range.
  bool starts_outside_trained_range(const std::string& run, const std::string& method,
                                    const std::string& range) const;
  std::size_t method_index(const std::string& method) const;
  /// "lccnet" or, with several runs, "lccnet (runB)".
  std::string label(const std::string& method, const std::string& run) const;
};

ReportModel build_model(const std::vector<const ResultsFolder*>& runs);

/// Value at quantile q (0..1) of sorted data, linear interpolation (Hyndman-Fan type 7).
double sorted_quantile(const std::vector<double>& sorted, double q);

}  // namespace calibench::reports
