#pragma once
// One trial of a sweep, and the files of a sweep results folder:
//   manifest.json  provenance and completion state
//   records.jsonl  one TrialRecord per line, append-only (flushed after every trial)
//   summary.json   statistics per group and sim-vs-real gaps (summary.hpp)
// The field names are the cross-module contract in the team brief; reports read these
// through read_records() / read_manifest() / read_summary_json() rather than parsing them.
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "calibench/core/transform.hpp"
#include "calibench/validate/metrics.hpp"

namespace calibench::validate {

namespace fs = std::filesystem;

struct StageRecord {
  std::string name;
  double seconds = 0;
  double rot_err_deg = 0;
  double trans_err_cm = 0;   ///< |t(E)| of the stage's estimate (NaN: an older record, see below)
  double trans_diff_cm = 0;  ///< |t_est - t_gt| of the stage's estimate
  std::optional<SE3> T_est;  ///< the stage's estimate (absent in records before metrics v2)
};

struct TrialRecord {
  std::string key;  ///< dataset|frame|method|range|protocol|varied|trial, unique in a sweep
  std::string dataset;
  std::string domain;  ///< "sim" or "real"
  std::string frame;   ///< frame id as on disk
  std::size_t frame_index = 0;
  std::string method;  ///< method label in the spec (the method's name unless relabelled)
  std::string range;   ///< "10deg/0.5m"
  double range_rot_deg = 0;
  double range_trans_m = 0;
  std::string protocol;  ///< "uniform", "magnitude" or "fixed"
  int trial = 0;
  std::optional<std::string> varied_param;
  std::optional<double> varied_value;
  SE3 T_init = SE3::Identity();
  SE3 T_est = SE3::Identity();
  SE3 T_gt = SE3::Identity();
  bool ok = true;
  std::string failure_reason;
  /// Errors as defined in metrics.hpp: trans_err_cm is |t(E)| (the papers' metric),
  /// trans_diff_cm is |t_est - t_gt|; init_* are the same for T_init.
  double rot_err_deg = 0;
  double trans_err_cm = 0;
  double trans_diff_cm = 0;
  double init_rot_err_deg = 0;
  double init_trans_err_cm = 0;
  double init_trans_diff_cm = 0;
  AxisErrors axis_err;
  double seconds = 0;
  int iterations = 0;
  bool converged = true;
  std::vector<StageRecord> stages;
  std::map<std::string, double> diagnostics;
  /// What ran, as the method reported it at run time (methods::Estimate::provenance: an
  /// external worker's worker_method and worker_version); empty for built-in methods.
  std::map<std::string, std::string> provenance;
  /// The metrics definitions the errors follow (kMetricsVersion when written by this build).
  int metrics_version = kMetricsVersion;
  /// Read from a record of an older metrics version: its errors were recomputed from the
  /// stored poses (T_init, T_est, T_gt). Stages of such records carry no pose, so their
  /// translation error is NaN and their old figure is kept as trans_diff_cm.
  bool recomputed = false;
};

/// The key of a trial. `varied` is "-" without a robustness axis, else "param=value".
std::string trial_key(const std::string& dataset, const std::string& frame,
                      const std::string& method, const std::string& range,
                      const std::string& protocol, const std::string& varied, int trial);
/// "param=value" with the value printed by {:g}, or "-".
std::string varied_label(const std::optional<std::string>& param,
                         const std::optional<double>& value);

nlohmann::json to_json(const TrialRecord& record);
/// Brings a record of an older metrics version (JSON without `metrics_version`) to the current
/// definitions, recomputing its errors from its stored poses; sets `recomputed: true`. Returns
/// whether it changed anything. Throws DataError naming `where` when a needed pose is missing.
bool upgrade_record_json(nlohmann::json& record, const std::string& where = "record");
/// Throws DataError naming `where` and the field on a malformed record.
TrialRecord record_from_json(const nlohmann::json& j, const std::string& where = "record");

/// 16 numbers, row-major, and back.
nlohmann::json matrix_json(const SE3& T);
SE3 matrix_from_json(const nlohmann::json& j, const std::string& where);

/// Reads records.jsonl (a file, or a results folder that holds one). A final line without
/// its newline (a run killed mid-write) is ignored. Duplicate keys are a DataError unless
/// `allow_duplicates`, in which case the first is kept. Records come back sorted by key.
std::vector<TrialRecord> read_records(const fs::path& path, bool allow_duplicates = false);

/// manifest.json of a results folder.
struct Manifest {
  std::string calibench_version;
  nlohmann::json spec;  ///< the spec as JSON (paths resolved)
  std::uint64_t seed = 0;
  std::string machine;
  std::string started_utc;
  std::optional<std::string> finished_utc;
  bool complete = false;
  std::optional<std::string> shard;   ///< "K/N"
  std::size_t n_trials_expected = 0;  ///< in this shard (all trials when unsharded)
  /// Per method label, what its records say ran (TrialRecord::provenance): key -> value, or
  /// the values joined with "; " when trials disagree (a worker replaced mid-sweep).
  std::map<std::string, std::map<std::string, std::string>> method_provenance;
};
/// Manifest::method_provenance gathered from a sweep's records.
std::map<std::string, std::map<std::string, std::string>> gather_method_provenance(
    const std::vector<TrialRecord>& records);
nlohmann::json to_json(const Manifest& manifest);
Manifest manifest_from_json(const nlohmann::json& j, const std::string& where = "manifest");
Manifest read_manifest(const fs::path& results_dir);
void write_manifest(const fs::path& results_dir, const Manifest& manifest);


}  // namespace calibench::validate
