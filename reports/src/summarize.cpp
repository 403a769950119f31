// The report recomputes a missing or stale summary with the validator's own statistics, so the
// numbers are the same as those the sweep itself would have written.
#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/reports/results.hpp"

#if CALIBENCH_HAVE_VALIDATE
#include "calibench/validate/record.hpp"
#include "calibench/validate/summary.hpp"
#endif

namespace calibench::reports {

std::size_t upgrade_records(std::vector<nlohmann::json>& records,
                            std::vector<std::string>& problems) {
  std::size_t n = 0;
#if CALIBENCH_HAVE_VALIDATE
  for (std::size_t i = 0; i < records.size(); ++i) {
    try {
      n += validate::upgrade_record_json(records[i], fmt::format("records.jsonl record {}", i + 1))
               ? 1
               : 0;
    } catch (const Error& e) {
      problems.push_back(e.what());
    }
  }
#else
  (void)records;
  (void)problems;
#endif
  return n;
}

nlohmann::json summarize_records(const std::vector<nlohmann::json>& records,
                                 const nlohmann::json& manifest) {
#if CALIBENCH_HAVE_VALIDATE
  std::vector<validate::TrialRecord> parsed;
  parsed.reserve(records.size());
  for (std::size_t i = 0; i < records.size(); ++i) {
    parsed.push_back(
        validate::record_from_json(records[i], fmt::format("records.jsonl record {}", i + 1)));
  }
  validate::SummarySettings settings;
  if (manifest.is_object() && manifest.contains("spec") && manifest["spec"].is_object() &&
      manifest["spec"].contains("success_thresholds") &&
      manifest["spec"]["success_thresholds"].is_array()) {
    settings.success_thresholds.clear();
    for (const auto& t : manifest["spec"]["success_thresholds"]) {
      if (t.is_string())
        settings.success_thresholds.push_back(
            validate::SuccessThreshold::parse(t.get<std::string>()));
    }
    if (settings.success_thresholds.empty())
      settings.success_thresholds = validate::SummarySettings{}.success_thresholds;
  }
  validate::Summary summary = validate::compute_summary(std::move(parsed), settings);
  return validate::to_json(summary);
#else
  (void)records;
  (void)manifest;
  throw Error(
      "this calibench was built without the validate module, so the statistics cannot be "
      "recomputed");
#endif
}

nlohmann::json summarize_by_domain(const std::vector<nlohmann::json>& records,
                                   const nlohmann::json& manifest) {
  std::vector<nlohmann::json> pooled;
  pooled.reserve(records.size());
  for (const nlohmann::json& r : records) {
    if (!r.is_object() || !r.contains("domain") || !r["domain"].is_string()) continue;
    nlohmann::json copy = r;
    copy["dataset"] = r["domain"];
    pooled.push_back(std::move(copy));
  }
  if (pooled.empty()) return {{"groups", nlohmann::json::array()}};
  try {
    return summarize_records(pooled, manifest);
  } catch (const Error&) {
    return {{"groups", nlohmann::json::array()}};
  }
}

}  // namespace calibench::reports
