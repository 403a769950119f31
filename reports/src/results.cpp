#include "calibench/reports/results.hpp"

#include <fstream>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#if CALIBENCH_HAVE_VALIDATE
#include "calibench/validate/records_file.hpp"
#endif

namespace calibench::reports {

namespace {

using nlohmann::json;

json read_json_file(const fs::path& path, std::vector<std::string>& problems) {
  if (!fs::exists(path)) {
    problems.push_back(fmt::format("{} is missing", path.string()));
    return nullptr;
  }
  try {
    return json::parse(read_file(path));
  } catch (const std::exception& e) {
    problems.push_back(fmt::format("{} could not be read: {}", path.string(), e.what()));
    return nullptr;
  }
}

// records.jsonl through the validator's one reader (validate::read_record_lines): a final line
// cut off by a running or killed sweep is skipped and named; a complete line that is not a
// record makes the file unusable here as in the validator, and is named.
std::vector<json> read_records(const fs::path& path, std::vector<std::string>& problems) {
  if (!fs::exists(path)) {
    problems.push_back(fmt::format("{} is missing: no trial has been recorded", path.string()));
    return {};
  }
#if CALIBENCH_HAVE_VALIDATE
  try {
    validate::RecordLines lines = validate::read_record_lines(path);
    if (lines.cut_off_line > 0)
      problems.push_back(fmt::format("{} line {}: skipped an incomplete record (line cut off)",
                                     path.string(), lines.cut_off_line));
    return std::move(lines.records);
  } catch (const DataError& e) {
    problems.push_back(fmt::format("{} (none of its records is used)", e.what()));
    return {};
  }
#else
  throw Error("reading records.jsonl needs calibench built with the validate module");
#endif
}

// The summary is stale when its groups account for a different number of trials.
std::size_t trials_in_summary(const json& summary) {
  std::size_t n = 0;
  if (!summary.is_object() || !summary.contains("groups")) return 0;
  for (const json& g : summary["groups"]) {
    n += g.value("n", std::size_t{0});  // n counts every trial, failed ones included
  }
  return n;
}

/// A summary written before calibench kept per-stage statistics (sixth session) lacks the
/// "stages" and "init_rot_deg_ok" fields of its groups; one written before metrics version 2
/// lacks the conservative statistics.
bool older_summary_format(const json& summary) {
  if (!summary.is_object() || !summary.contains("groups")) return false;
  for (const json& g : summary["groups"])
    if (!g.contains("stages") || !g.contains("init_rot_deg_ok") ||
        !g.contains("trans_cm_conservative"))
      return true;
  return false;
}

}  // namespace

ResultsFolder read_results_folder(const fs::path& dir) {
  if (!fs::is_directory(dir)) {
    throw DataError(dir.string(),
                    "results folder does not exist (expected the output folder of "
                    "`calibench sweep`, holding manifest.json and records.jsonl)");
  }
  ResultsFolder out;
  out.dir = dir;
  out.label = fs::absolute(dir).lexically_normal().filename().string();
  if (out.label.empty())
    out.label = fs::absolute(dir).lexically_normal().parent_path().filename().string();
  out.manifest = read_json_file(dir / "manifest.json", out.problems);
  out.records = read_records(dir / "records.jsonl", out.problems);
  out.n_records_recomputed = upgrade_records(out.records, out.problems);
  if (out.n_records_recomputed > 0)
    out.notes.push_back(fmt::format(
        "{}: {} of {} records were written by an older calibench (metrics version 1, "
        "translation error |t_est - t_gt|); their errors were recomputed from the stored poses "
        "as |t(E)|, and the old figure is kept as trans_diff_cm. Ladder stages of those records "
        "carry no pose, so their |t(E)| is unknown and left out.",
        (dir / "records.jsonl").string(), out.n_records_recomputed, out.records.size()));

  if (out.manifest.is_object()) {
    if (!out.manifest.value("complete", false)) {
      const std::string expected = out.manifest.contains("n_trials_expected")
                                       ? out.manifest["n_trials_expected"].dump()
                                       : std::string("?");
      out.problems.push_back(fmt::format(
          "{}: the sweep is still running or was interrupted (complete = false); {} of {} "
          "trials recorded",
          (dir / "manifest.json").string(), out.records.size(), expected));
    } else if (out.manifest.contains("n_trials_expected") &&
               out.manifest["n_trials_expected"].is_number()) {
      const auto expected = out.manifest["n_trials_expected"].get<std::size_t>();
      if (out.records.size() < expected) {
        out.problems.push_back(fmt::format("{}: {} of {} expected trials recorded",
                                           (dir / "records.jsonl").string(), out.records.size(),
                                           expected));
      }
    }
  }

  std::vector<std::string> summary_problems;
  out.summary = fs::exists(dir / "summary.json")
                    ? read_json_file(dir / "summary.json", summary_problems)
                    : json(nullptr);
  out.problems.insert(out.problems.end(), summary_problems.begin(), summary_problems.end());
  const bool older = older_summary_format(out.summary) || out.n_records_recomputed > 0;
  const bool stale =
      !out.summary.is_object() || trials_in_summary(out.summary) != out.records.size() || older;
  if (stale && !out.records.empty()) {
    try {
      json recomputed = summarize_records(out.records, out.manifest);
      const bool missing = !out.summary.is_object();
      const bool mismatch = !missing && trials_in_summary(out.summary) != out.records.size();
      // A summary that is merely of an older format is not a problem of the results: it is
      // recomputed, and the reader is told so in a note.
      (missing || mismatch ? out.problems : out.notes)
          .push_back(fmt::format("{}: {}; statistics recomputed from the {} recorded trials",
                                 (dir / "summary.json").string(),
                                 missing    ? "missing"
                                 : mismatch ? "does not match records.jsonl"
                                            : "written by an older calibench (older statistics "
                                              "or metrics)",
                                 out.records.size()));
      if (out.summary.is_object() && out.summary.contains("provenance")) {
        recomputed["provenance"] = out.summary["provenance"];
      }
      out.summary = std::move(recomputed);
      out.summary_recomputed = true;
    } catch (const Error& e) {
      out.problems.push_back(
          fmt::format("{}: missing or stale, and {}", (dir / "summary.json").string(), e.what()));
    }
  } else if (!out.summary.is_object()) {
    out.problems.push_back(fmt::format("{} is missing", (dir / "summary.json").string()));
  }
  if (!out.summary.is_object()) out.summary = json::object();
  if (!out.summary.contains("groups")) out.summary["groups"] = json::array();
  if (!out.summary.contains("gaps")) out.summary["gaps"] = json::array();
  out.partial = !out.problems.empty();
  return out;
}

}  // namespace calibench::reports
