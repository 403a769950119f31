#pragma once
// Reading a sweep results folder (the validate module's format: manifest.json, records.jsonl,
// summary.json). Reading is forgiving on purpose: a sweep that is still running, was killed,
// or lost a file still yields whatever is complete, with the problems listed and the folder
// marked partial, so a report can be written for it.
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace calibench::reports {

namespace fs = std::filesystem;

struct ResultsFolder {
  fs::path dir;
  std::string label;                    ///< the folder's name, used to tell runs apart
  nlohmann::json manifest;              ///< null when manifest.json is missing or unreadable
  std::vector<nlohmann::json> records;  ///< one per complete, parseable line of records.jsonl
  nlohmann::json summary;               ///< summary.json, or recomputed from the records
  bool summary_recomputed = false;      ///< summary.json was missing or stale
  bool partial = false;                 ///< anything below made the results incomplete
  std::vector<std::string> problems;    ///< human-readable reasons, each naming the file
  /// Records written by an older calibench (metrics version 1) whose errors were recomputed
  /// from their stored poses under today's definitions.
  std::size_t n_records_recomputed = 0;
  std::vector<std::string> notes;  ///< things a reader should know that are not problems
};

/// Reads `dir`. Throws DataError only when `dir` is not a folder; every other problem is
/// recorded in `problems` and sets `partial`.
ResultsFolder read_results_folder(const fs::path& dir);

/// Summary of the records as the validate module computes it (validate::compute_summary, the
/// success thresholds of the manifest's spec), in summary.json's layout. Throws DataError on a
/// malformed record and Error when calibench was built without the validate module.
/// Brings records of an older metrics version to today's definitions (validate's
/// upgrade_record_json: errors recomputed from the stored poses). Returns how many changed.
/// A record that cannot be upgraded is left as it is and named in `problems`.
std::size_t upgrade_records(std::vector<nlohmann::json>& records,
                            std::vector<std::string>& problems);

nlohmann::json summarize_records(const std::vector<nlohmann::json>& records,
                                 const nlohmann::json& manifest);

/// The same, with the records pooled per domain: each group holds every dataset of one domain,
/// and its "dataset" is the domain ("sim", "real"). What the headline and the comparison
/// figures show. Records that do not parse are left out.
nlohmann::json summarize_by_domain(const std::vector<nlohmann::json>& records,
                                   const nlohmann::json& manifest);

}  // namespace calibench::reports
