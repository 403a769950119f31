#pragma once
// Statistics per group of trials and the sim-vs-real gap: summary.json of a results folder.
// A pure function of the records (sorted by key first, so order never matters) and the
// settings, so reports call compute_summary() instead of re-implementing statistics.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "calibench/validate/record.hpp"
#include "calibench/validate/spec.hpp"
#include "calibench/validate/stats.hpp"

namespace calibench::validate {

struct SummarySettings {
  std::vector<SuccessThreshold> success_thresholds{{1.0, 2.5}, {2.0, 5.0}};
  StatsSettings stats;
  int histogram_bins = 20;
  std::size_t ecdf_points = 200;
  int init_bins = 5;  ///< bins of initial error magnitude for binned_by_init
};

/// One bin of error against initial decalibration magnitude.
struct InitBin {
  double init_lo = 0, init_hi = 0;  ///< initial rotation (deg) or translation (cm) bounds
  std::size_t n = 0;
  double mean = 0, median = 0;  ///< of the final error of the same kind
};

/// The errors after one stage of a multi-stage method (a ladder), over the successful trials
/// that recorded that stage.
struct StageSummary {
  std::string name;
  Stats rot_deg, trans_cm, seconds;  ///< trans_cm over the stages that carry |t(E)|
};

struct GroupSummary {
  std::string dataset, domain, method, range, protocol;
  std::optional<std::string> varied_param;
  std::optional<double> varied_value;
  std::size_t n = 0;         ///< trials
  std::size_t n_failed = 0;  ///< trials with ok == false (left out of the error statistics)
  /// Errors of the successful trials: rot_deg, trans_cm (|t(E)|) and trans_diff_cm
  /// (|t_est - t_gt|); initial errors and times of every trial.
  Stats rot_deg, trans_cm, trans_diff_cm, init_rot_deg, init_trans_cm, seconds;
  /// Conservative errors over every trial: a failed trial counts with its initial error (the
  /// method handed back nothing better than its start), so a method that fails often is not
  /// flattered by leaving its failures out.
  Stats rot_deg_conservative, trans_cm_conservative;
  double failure_rate() const { return n > 0 ? static_cast<double>(n_failed) / n : 0.0; }
  /// Initial errors of the successful trials alone: the same trials as rot_deg and trans_cm,
  /// so the denominator of a final / initial ratio.
  Stats init_rot_deg_ok, init_trans_cm_ok;
  Stats axis_abs[6];  ///< |x_cm|, |y_cm|, |z_cm|, |roll_deg|, |pitch_deg|, |yaw_deg|
  /// Share of all n trials (failures count as unsuccessful), per threshold label.
  std::vector<std::pair<std::string, double>> success;
  Histogram rot_hist, trans_hist;
  std::vector<std::pair<double, double>> rot_cdf, trans_cdf;
  std::vector<InitBin> rot_by_init, trans_by_init;
  /// Per stage, in the order the method ran them (empty for single-stage methods).
  std::vector<StageSummary> stages;
};

/// Sim-vs-real gap of one metric for one (method, range, protocol, varied value): the sim
/// sample pools every sim dataset, the real sample every real dataset.
struct GapSummary {
  std::string method, range, protocol, metric;  ///< metric: "rot_deg" or "trans_cm"
  std::optional<std::string> varied_param;
  std::optional<double> varied_value;
  std::size_t n_sim = 0, n_real = 0;
  double median_sim = 0, median_real = 0, median_diff = 0;  ///< diff = real - sim
  std::pair<double, double> median_diff_ci{0, 0};
  double ratio_of_means = 0;  ///< mean_real / mean_sim
  double ks_p = 1, mannwhitney_p = 1;
};

struct Summary {
  std::vector<GroupSummary> groups;  ///< sorted by (dataset, method, range, protocol, varied)
  std::vector<GapSummary> gaps;
  nlohmann::json provenance;  ///< copied from the manifest when there is one
};

Summary compute_summary(std::vector<TrialRecord> records, const SummarySettings& settings = {});

nlohmann::json to_json(const Stats& stats);
/// The metric definitions, as written into summary.json's provenance and the report.
nlohmann::json metrics_definitions();
nlohmann::json to_json(const Summary& summary);
void write_summary(const fs::path& results_dir, const Summary& summary);
/// summary.json as JSON (for readers that only need numbers).
nlohmann::json read_summary_json(const fs::path& results_dir);
/// Reads records and manifest of a folder and computes its summary with the spec's thresholds.
Summary summarize_folder(const fs::path& results_dir);

}  // namespace calibench::validate
