#include "calibench/validate/record.hpp"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/validate/records_file.hpp"

namespace calibench::validate {

using nlohmann::json;

namespace {

// Non-finite numbers are written as null (JSON has no NaN) and read back as NaN.
json number(double v) {
  return std::isfinite(v) ? json(v) : json(nullptr);
}

json axis_json(const AxisErrors& a) {
  return {{"x_cm", number(a.x_cm)},           {"y_cm", number(a.y_cm)},
          {"z_cm", number(a.z_cm)},           {"roll_deg", number(a.roll_deg)},
          {"pitch_deg", number(a.pitch_deg)}, {"yaw_deg", number(a.yaw_deg)}};
}

double get_number(const json& j, const char* field, const std::string& where) {
  if (!j.contains(field)) throw DataError(where, fmt::format("missing field '{}'", field));
  const json& v = j.at(field);
  if (v.is_null()) return std::numeric_limits<double>::quiet_NaN();
  if (!v.is_number()) throw DataError(where, fmt::format("field '{}' must be a number", field));
  return v.get<double>();
}

template <typename T>
T get_field(const json& j, const char* field, const std::string& where) {
  if (!j.contains(field)) throw DataError(where, fmt::format("missing field '{}'", field));
  try {
    return j.at(field).get<T>();
  } catch (const json::exception& e) {
    throw DataError(where, fmt::format("field '{}': {}", field, e.what()));
  }
}

}  // namespace

std::string trial_key(const std::string& dataset, const std::string& frame,
                      const std::string& method, const std::string& range,
                      const std::string& protocol, const std::string& varied, int trial) {
  return fmt::format("{}|{}|{}|{}|{}|{}|{}", dataset, frame, method, range, protocol, varied,
                     trial);
}

std::string varied_label(const std::optional<std::string>& param,
                         const std::optional<double>& value) {
  if (!param || !value) return "-";
  return fmt::format("{}={:g}", *param, *value);
}

json matrix_json(const SE3& T) {
  json m = json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m.push_back(T.matrix()(r, c));
  return m;
}

SE3 matrix_from_json(const json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 16)
    throw DataError(where, "expected a 4x4 matrix as 16 numbers, row-major");
  SE3 T = SE3::Identity();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      const json& v = j[static_cast<std::size_t>(4 * r + c)];
      T.matrix()(r, c) = v.is_number() ? v.get<double>() : std::numeric_limits<double>::quiet_NaN();
    }
  return T;
}

json to_json(const TrialRecord& r) {
  json j;
  j["key"] = r.key;
  j["dataset"] = r.dataset;
  j["domain"] = r.domain;
  j["frame"] = r.frame;
  j["frame_index"] = r.frame_index;
  j["method"] = r.method;
  j["range"] = r.range;
  j["range_rot_deg"] = r.range_rot_deg;
  j["range_trans_m"] = r.range_trans_m;
  j["protocol"] = r.protocol;
  j["trial"] = r.trial;
  j["varied_param"] = r.varied_param ? json(*r.varied_param) : json(nullptr);
  j["varied_value"] = r.varied_value ? number(*r.varied_value) : json(nullptr);
  j["T_init"] = matrix_json(r.T_init);
  j["T_est"] = matrix_json(r.T_est);
  j["T_gt"] = matrix_json(r.T_gt);
  j["ok"] = r.ok;
  j["failure_reason"] = r.failure_reason;
  j["metrics_version"] = r.metrics_version;
  if (r.recomputed) j["recomputed"] = true;
  j["rot_err_deg"] = number(r.rot_err_deg);
  j["trans_err_cm"] = number(r.trans_err_cm);
  j["trans_diff_cm"] = number(r.trans_diff_cm);
  j["init_rot_err_deg"] = number(r.init_rot_err_deg);
  j["init_trans_err_cm"] = number(r.init_trans_err_cm);
  j["init_trans_diff_cm"] = number(r.init_trans_diff_cm);
  j["axis_err"] = axis_json(r.axis_err);
  j["seconds"] = r.seconds;
  j["iterations"] = r.iterations;
  j["converged"] = r.converged;
  json stages = json::array();
  for (const StageRecord& s : r.stages) {
    json st = {{"name", s.name},
               {"seconds", s.seconds},
               {"rot_err_deg", number(s.rot_err_deg)},
               {"trans_err_cm", number(s.trans_err_cm)},
               {"trans_diff_cm", number(s.trans_diff_cm)}};
    if (s.T_est) st["T_est"] = matrix_json(*s.T_est);
    stages.push_back(std::move(st));
  }
  j["stages"] = stages;
  json diag = json::object();
  for (const auto& [k, v] : r.diagnostics) diag[k] = number(v);
  j["diagnostics"] = diag;
  if (!r.provenance.empty()) j["provenance"] = r.provenance;
  return j;
}

bool upgrade_record_json(json& j, const std::string& where) {
  if (!j.is_object()) throw DataError(where, "expected a JSON object");
  if (j.contains("metrics_version")) {
    const json& v = j["metrics_version"];
    if (!v.is_number_integer() || v.get<int>() < 1 || v.get<int>() > kMetricsVersion)
      throw DataError(where, fmt::format("field 'metrics_version' must be an integer in [1, {}] "
                                         "(a newer calibench wrote this record?)",
                                         kMetricsVersion));
    if (v.get<int>() == kMetricsVersion) return false;
  }
  // Version 1: trans_err_cm was |t_est - t_gt|. Recompute every error from the poses.
  const std::string w = fmt::format("{} (key {})", where, j.value("key", std::string("?")));
  for (const char* pose : {"T_init", "T_est", "T_gt"})
    if (!j.contains(pose))
      throw DataError(w, fmt::format("an older record (metrics version 1) without '{}': its "
                                     "translation error cannot be recomputed",
                                     pose));
  const SE3 T_init = matrix_from_json(j["T_init"], w + " T_init");
  const SE3 T_est = matrix_from_json(j["T_est"], w + " T_est");
  const SE3 T_gt = matrix_from_json(j["T_gt"], w + " T_gt");
  const PoseErrors e = pose_errors(T_est, T_gt);
  const PoseErrors e0 = pose_errors(T_init, T_gt);
  j["rot_err_deg"] = number(e.rotation_deg);
  j["trans_err_cm"] = number(e.translation_cm);
  j["trans_diff_cm"] = number(e.translation_diff_cm);
  j["init_rot_err_deg"] = number(e0.rotation_deg);
  j["init_trans_err_cm"] = number(e0.translation_cm);
  j["init_trans_diff_cm"] = number(e0.translation_diff_cm);
  j["axis_err"] = axis_json(e.axis);
  if (j.contains("stages") && j["stages"].is_array())
    for (json& st : j["stages"]) {
      if (!st.is_object()) continue;
      if (st.contains("T_est")) {
        const PoseErrors se = pose_errors(matrix_from_json(st["T_est"], w + " stages T_est"), T_gt);
        st["rot_err_deg"] = number(se.rotation_deg);
        st["trans_err_cm"] = number(se.translation_cm);
        st["trans_diff_cm"] = number(se.translation_diff_cm);
      } else {
        // No pose: the old figure was |t_est - t_gt|; |t(E)| is unknown.
        st["trans_diff_cm"] = st.value("trans_err_cm", json(nullptr));
        st["trans_err_cm"] = nullptr;
      }
    }
  j["metrics_version"] = kMetricsVersion;
  j["recomputed"] = true;
  return true;
}

TrialRecord record_from_json(const json& j_in, const std::string& where) {
  if (!j_in.is_object()) throw DataError(where, "expected a JSON object");
  json j = j_in;
  const bool recomputed = upgrade_record_json(j, where);
  TrialRecord r;
  r.recomputed = recomputed || j.value("recomputed", false);
  r.key = get_field<std::string>(j, "key", where);
  const std::string w = fmt::format("{} (key {})", where, r.key);
  r.dataset = get_field<std::string>(j, "dataset", w);
  r.domain = get_field<std::string>(j, "domain", w);
  r.frame = get_field<std::string>(j, "frame", w);
  r.frame_index = get_field<std::size_t>(j, "frame_index", w);
  r.method = get_field<std::string>(j, "method", w);
  r.range = get_field<std::string>(j, "range", w);
  r.range_rot_deg = get_number(j, "range_rot_deg", w);
  r.range_trans_m = get_number(j, "range_trans_m", w);
  r.protocol = get_field<std::string>(j, "protocol", w);
  r.trial = get_field<int>(j, "trial", w);
  if (j.contains("varied_param") && !j["varied_param"].is_null())
    r.varied_param = get_field<std::string>(j, "varied_param", w);
  if (j.contains("varied_value") && !j["varied_value"].is_null())
    r.varied_value = get_number(j, "varied_value", w);
  r.T_init = matrix_from_json(j.value("T_init", json()), w + " T_init");
  r.T_est = matrix_from_json(j.value("T_est", json()), w + " T_est");
  r.T_gt = matrix_from_json(j.value("T_gt", json()), w + " T_gt");
  r.ok = get_field<bool>(j, "ok", w);
  r.failure_reason = j.value("failure_reason", std::string());
  r.rot_err_deg = get_number(j, "rot_err_deg", w);
  r.trans_err_cm = get_number(j, "trans_err_cm", w);
  r.trans_diff_cm = get_number(j, "trans_diff_cm", w);
  r.init_rot_err_deg = get_number(j, "init_rot_err_deg", w);
  r.init_trans_err_cm = get_number(j, "init_trans_err_cm", w);
  r.init_trans_diff_cm = get_number(j, "init_trans_diff_cm", w);
  if (!j.contains("axis_err") || !j["axis_err"].is_object())
    throw DataError(w, "missing object 'axis_err'");
  const json& a = j["axis_err"];
  r.axis_err.x_cm = get_number(a, "x_cm", w);
  r.axis_err.y_cm = get_number(a, "y_cm", w);
  r.axis_err.z_cm = get_number(a, "z_cm", w);
  r.axis_err.roll_deg = get_number(a, "roll_deg", w);
  r.axis_err.pitch_deg = get_number(a, "pitch_deg", w);
  r.axis_err.yaw_deg = get_number(a, "yaw_deg", w);
  r.seconds = get_number(j, "seconds", w);
  r.iterations = j.value("iterations", 0);
  r.converged = j.value("converged", true);
  if (j.contains("stages"))
    for (const json& s : j["stages"]) {
      StageRecord st;
      st.name = get_field<std::string>(s, "name", w + " stages");
      st.seconds = get_number(s, "seconds", w + " stages");
      st.rot_err_deg = get_number(s, "rot_err_deg", w + " stages");
      st.trans_err_cm = get_number(s, "trans_err_cm", w + " stages");
      st.trans_diff_cm = s.contains("trans_diff_cm")
                             ? get_number(s, "trans_diff_cm", w + " stages")
                             : std::numeric_limits<double>::quiet_NaN();
      if (s.contains("T_est")) st.T_est = matrix_from_json(s["T_est"], w + " stages T_est");
      r.stages.push_back(st);
    }
  if (j.contains("diagnostics"))
    for (const auto& [k, v] : j["diagnostics"].items())
      r.diagnostics[k] = v.is_number() ? v.get<double>() : std::numeric_limits<double>::quiet_NaN();
  if (j.contains("provenance")) {
    const json& p = j["provenance"];
    if (!p.is_object())
      throw DataError(w, "field 'provenance' must be an object of strings");
    for (const auto& [k, v] : p.items()) {
      if (!v.is_string())
        throw DataError(w, fmt::format("field 'provenance.{}' must be a string", k));
      r.provenance[k] = v.get<std::string>();
    }
  }
  return r;
}

std::vector<TrialRecord> read_records(const fs::path& path, bool allow_duplicates) {
  const fs::path file = fs::is_directory(path) ? path / "records.jsonl" : path;
  std::vector<TrialRecord> out;
  const RecordLines lines = read_record_lines(file);
  std::set<std::string> seen;
  for (std::size_t i = 0; i < lines.records.size(); ++i) {
    const int line_no = lines.line_numbers[i];
    TrialRecord r =
        record_from_json(lines.records[i], fmt::format("{}:{}", file.string(), line_no));
    if (!seen.insert(r.key).second) {
      if (allow_duplicates) continue;
      throw DataError(file.string(), line_no, "key", fmt::format("duplicate key '{}'", r.key));
    }
    out.push_back(std::move(r));
  }
  std::sort(out.begin(), out.end(),
            [](const TrialRecord& a, const TrialRecord& b) { return a.key < b.key; });
  return out;
}

json to_json(const Manifest& m) {
  json j;
  j["calibench_version"] = m.calibench_version;
  j["spec"] = m.spec;
  j["seed"] = m.seed;
  j["machine"] = m.machine;
  j["started_utc"] = m.started_utc;
  j["finished_utc"] = m.finished_utc ? json(*m.finished_utc) : json(nullptr);
  j["complete"] = m.complete;
  j["shard"] = m.shard ? json(*m.shard) : json(nullptr);
  j["n_trials_expected"] = m.n_trials_expected;
  if (!m.method_provenance.empty()) j["method_provenance"] = m.method_provenance;
  return j;
}

Manifest manifest_from_json(const json& j, const std::string& where) {
  if (!j.is_object()) throw DataError(where, "expected a JSON object");
  Manifest m;
  m.calibench_version = get_field<std::string>(j, "calibench_version", where);
  m.spec = j.value("spec", json());
  m.seed = get_field<std::uint64_t>(j, "seed", where);
  m.machine = j.value("machine", std::string());
  m.started_utc = j.value("started_utc", std::string());
  if (j.contains("finished_utc") && !j["finished_utc"].is_null())
    m.finished_utc = j["finished_utc"].get<std::string>();
  m.complete = get_field<bool>(j, "complete", where);
  if (j.contains("shard") && !j["shard"].is_null()) m.shard = j["shard"].get<std::string>();
  m.n_trials_expected = get_field<std::size_t>(j, "n_trials_expected", where);
  if (j.contains("method_provenance")) {
    const json& p = j["method_provenance"];
    const std::string bad =
        "field 'method_provenance' must map method labels to objects of strings";
    if (!p.is_object()) throw DataError(where, bad);
    for (const auto& [label, kv] : p.items()) {
      if (!kv.is_object()) throw DataError(where, bad);
      for (const auto& [k, v] : kv.items()) {
        if (!v.is_string()) throw DataError(where, bad);
        m.method_provenance[label][k] = v.get<std::string>();
      }
    }
  }
  return m;
}

std::map<std::string, std::map<std::string, std::string>> gather_method_provenance(
    const std::vector<TrialRecord>& records) {
  std::map<std::string, std::map<std::string, std::set<std::string>>> seen;
  for (const TrialRecord& r : records)
    for (const auto& [k, v] : r.provenance) seen[r.method][k].insert(v);
  std::map<std::string, std::map<std::string, std::string>> out;
  for (const auto& [label, keys] : seen)
    for (const auto& [k, values] : keys) {
      std::string joined;
      for (const std::string& v : values) joined += (joined.empty() ? "" : "; ") + v;
      out[label][k] = joined;
    }
  return out;
}

Manifest read_manifest(const fs::path& results_dir) {
  const fs::path file = results_dir / "manifest.json";
  if (!fs::exists(file))
    throw DataError(file.string(), "no manifest.json: not a sweep results folder");
  json j;
  try {
    j = json::parse(read_file(file));
  } catch (const json::exception& e) {
    throw DataError(file.string(), fmt::format("not valid JSON: {}", e.what()));
  }
  return manifest_from_json(j, file.string());
}

void write_manifest(const fs::path& results_dir, const Manifest& manifest) {
  write_file_atomic(results_dir / "manifest.json", to_json(manifest).dump(2) + "\n");
}


}  // namespace calibench::validate
