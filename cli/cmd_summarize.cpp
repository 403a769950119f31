// calibench summarize DIR: recompute summary.json from the records and print the paper-style
// table (method x range; mean and median errors and success rates, sim and real side by side).
#include <cmath>
#include <map>
#include <memory>
#include <set>
#include <tuple>

#include <fmt/format.h>

#include "calibench/validate/summary.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

struct SummarizeOptions {
  std::string dir;
  bool no_write = false;
  bool by_dataset = false;
};

std::string num(double v, int precision) {
  return std::isfinite(v) ? fmt::format("{:.{}f}", v, precision) : "-";
}

// One table cell: the successful trials of every dataset of one domain (sim or real) for
// one (varied value, protocol, method, range), pooled from the records.
struct Cell {
  std::vector<double> rot, trans;
  std::vector<double> rot_conservative, trans_conservative;  ///< failures at their initial error
  std::size_t n = 0, n_failed = 0;
};

// One row per (dataset, method, range, protocol, varied value): trials, initial and final
// medians, final means, final / initial median ratios, then each stage's medians.
void print_by_dataset(const validate::Summary& summary) {
  fmt::print(
      "\nper dataset, successful trials: medians (means) in deg and cm; ratio = final median / "
      "initial median; stages: rot/trans medians (means) after each stage\n");
  fmt::print("{:<18} {:<18} {:<12} {:<10} {:>8} {:>13} {:>27} {:>12}  {}\n", "dataset", "method",
             "range", "protocol", "n (fail)", "initial", "final", "ratio", "stages");
  for (const auto& g : summary.groups) {
    std::string stages;
    for (const auto& st : g.stages)
      stages += fmt::format("{}{} {}/{} ({}/{})", stages.empty() ? "" : ", ", st.name,
                            num(st.rot_deg.median, 2), num(st.trans_cm.median, 1),
                            num(st.rot_deg.mean, 2), num(st.trans_cm.mean, 1));
    const std::string varied =
        g.varied_param ? " " + validate::varied_label(g.varied_param, g.varied_value) : "";
    fmt::print("{:<18} {:<18} {:<12} {:<10} {:>8} {:>13} {:>27} {:>12}  {}\n", g.dataset, g.method,
               g.range + varied, g.protocol, fmt::format("{} ({})", g.n, g.n_failed),
               num(g.init_rot_deg_ok.median, 2) + "/" + num(g.init_trans_cm_ok.median, 1),
               fmt::format("{} ({})/{} ({})", num(g.rot_deg.median, 2), num(g.rot_deg.mean, 2),
                           num(g.trans_cm.median, 1), num(g.trans_cm.mean, 1)),
               num(g.rot_deg.median / g.init_rot_deg_ok.median, 3) + "/" +
                   num(g.trans_cm.median / g.init_trans_cm_ok.median, 3),
               stages);
  }
}

int run_summarize(const SummarizeOptions& o) {
  const validate::Summary summary = validate::summarize_folder(o.dir);
  if (!o.no_write) validate::write_summary(o.dir, summary);
  const auto records = validate::read_records(o.dir);
  // Row key: (varied, protocol, method, range); columns: sim, real.
  using RowKey = std::tuple<std::string, std::string, std::string, double, std::string>;
  std::map<RowKey, std::map<std::string, Cell>> rows;
  std::vector<std::string> thresholds;
  for (const auto& [label, rate] :
       summary.groups.empty() ? decltype(summary.groups[0].success){} : summary.groups[0].success)
    thresholds.push_back(label);
  for (const auto& r : records) {
    const RowKey key{validate::varied_label(r.varied_param, r.varied_value), r.protocol, r.method,
                     -r.range_rot_deg, r.range};
    Cell& c = rows[key][r.domain];
    ++c.n;
    c.rot_conservative.push_back(r.ok ? r.rot_err_deg : r.init_rot_err_deg);
    c.trans_conservative.push_back(r.ok ? r.trans_err_cm : r.init_trans_err_cm);
    if (!r.ok) {
      ++c.n_failed;
      continue;
    }
    c.rot.push_back(r.rot_err_deg);
    c.trans.push_back(r.trans_err_cm);
  }
  // Success rates come from the summary's groups (pooled by their trial counts).
  std::map<std::tuple<std::string, std::string, std::string, std::string, std::string>,
           std::pair<double, std::size_t>>
      success;
  for (const auto& g : summary.groups)
    for (const auto& [label, rate] : g.success) {
      auto& s = success[{validate::varied_label(g.varied_param, g.varied_value), g.protocol,
                         g.method, g.range, g.domain + "|" + label}];
      s.first += rate * static_cast<double>(g.n);
      s.second += g.n;
    }

  std::size_t n_recomputed = 0;
  for (const auto& r : records) n_recomputed += r.recomputed ? 1 : 0;
  fmt::print(
      "rotation: angle of R_E, degrees; translation: |t(E)|, cm, with E = T_est T_gt^-1 (the "
      "papers' metric; |t_est - t_gt| is trans_diff_cm in the records); means and medians over "
      "successful trials; fail: share of failed trials; cons: conservative means, a failed "
      "trial counted with its initial error; success among all trials (failures count as "
      "unsuccessful)\n");
  if (n_recomputed > 0)
    fmt::print("note: {} of {} records were written by an older calibench (metrics version 1); "
               "their errors were recomputed from the stored poses\n",
               n_recomputed, records.size());
  fmt::print("\n");
  const std::size_t width = 54 + 11 * thresholds.size();
  fmt::print("{:<10} {:<18} {:<12} | {:^{}} | {:^{}}\n", "protocol", "method", "range", "sim",
             width, "real", width);
  std::string head = fmt::format("{:>6} {:>13} {:>13} {:>5} {:>13}", "n", "rot mean/med",
                                 "tr mean/med", "fail", "cons rot/tr");
  for (const auto& t : thresholds) head += fmt::format(" {:>10}", t);
  fmt::print("{:<10} {:<18} {:<12} | {} | {}\n", "", "", "", head, head);
  std::string last_varied = "\x01";
  for (const auto& [key, cells] : rows) {
    const auto& [varied, protocol, method, neg_deg, range] = key;
    if (varied != last_varied) {
      if (varied != "-") fmt::print("-- {}\n", varied);
      last_varied = varied;
    }
    std::string line = fmt::format("{:<10} {:<18} {:<12}", protocol, method, range);
    for (const char* domain : {"sim", "real"}) {
      const auto it = cells.find(domain);
      if (it == cells.end()) {
        line += fmt::format(" | {:>6} {:>13} {:>13} {:>5} {:>13}", "-", "", "", "", "");
        for (std::size_t i = 0; i < thresholds.size(); ++i) line += fmt::format(" {:>10}", "");
        continue;
      }
      const Cell& c = it->second;
      line += fmt::format(
          " | {:>6} {:>13} {:>13} {:>4}% {:>13}", c.n,
          num(validate::mean(c.rot), 2) + "/" + num(validate::median(c.rot), 2),
          num(validate::mean(c.trans), 1) + "/" + num(validate::median(c.trans), 1),
          num(100.0 * static_cast<double>(c.n_failed) / static_cast<double>(c.n), 0),
          num(validate::mean(c.rot_conservative), 2) + "/" +
              num(validate::mean(c.trans_conservative), 1));
      for (const auto& t : thresholds) {
        const auto s =
            success.find({varied, protocol, method, range, std::string(domain) + "|" + t});
        const double rate = s == success.end() || s->second.second == 0
                                ? NAN
                                : s->second.first / static_cast<double>(s->second.second);
        line += fmt::format(" {:>9}%", num(100.0 * rate, 1));
      }
    }
    fmt::print("{}\n", line);
  }
  if (!summary.gaps.empty()) {
    fmt::print("\nsim-vs-real gap (real - sim), pooled over datasets of each domain\n");
    fmt::print("{:<10} {:<18} {:<12} {:<9} {:>9} {:>9} {:>19} {:>7} {:>9} {:>9}\n", "protocol",
               "method", "range", "metric", "med sim", "med real", "diff [95% CI]", "ratio", "KS p",
               "MWU p");
    for (const auto& g : summary.gaps)
      fmt::print("{:<10} {:<18} {:<12} {:<9} {:>9} {:>9} {:>19} {:>7} {:>9.2g} {:>9.2g}\n",
                 g.protocol, g.method, g.range, g.metric, num(g.median_sim, 3),
                 num(g.median_real, 3),
                 fmt::format("{} [{}, {}]", num(g.median_diff, 2), num(g.median_diff_ci.first, 2),
                             num(g.median_diff_ci.second, 2)),
                 num(g.ratio_of_means, 2), g.ks_p, g.mannwhitney_p);
  }
  if (o.by_dataset) print_by_dataset(summary);
  return 0;
}

CALIBENCH_COMMAND("summarize",
                  "Summarise a sweep results folder: writes summary.json and prints the table "
                  "(method x range, sim and real side by side)",
                  [](CLI::App& sub) -> std::function<int()> {
                    auto o = std::make_shared<SummarizeOptions>();
                    sub.add_option("dir", o->dir, "Sweep results folder")
                        ->required()
                        ->check(CLI::ExistingDirectory);
                    sub.add_flag("--no-write", o->no_write, "Print only; leave summary.json");
                    sub.add_flag("--by-dataset", o->by_dataset,
                                 "Also print one row per dataset: initial and final medians, "
                                 "final / initial ratios, and each stage's medians");
                    return [o] { return run_summarize(*o); };
                  });

}  // namespace
}  // namespace calibench::cli
