// ca_sweep: the validator's sweep runner with Calib-Anything registered, for a build without
// the full `calibench` CLI (whose LibTorch modules take long to compile on a small machine).
// `ca_sweep sweep SPEC OUT [THREADS]` calls validate::run_sweep exactly as `calibench sweep`
// does (same records.jsonl, manifest.json and summary.json); `ca_sweep summarize OUT` prints
// each group of the folder's summary (validate::summarize_folder) and, per trial, whether the
// result is closer to the truth than the start.
#include <array>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

#include <fmt/format.h>

#include "calibench/calib_anything/calib_anything.hpp"
#include "calibench/validate/record.hpp"
#include "calibench/validate/spec.hpp"
#include "calibench/validate/summary.hpp"
#include "calibench/validate/sweep.hpp"

namespace v = calibench::validate;

namespace {

int sweep(const std::string& spec_path, const std::string& out, int threads) {
  calibench::calib_anything::register_calib_anything_method(
      calibench::methods::MethodRegistry::instance());
  v::SweepSettings settings;
  settings.threads = threads;
  v::SweepSpec spec = v::load_sweep_spec(spec_path);
  const v::SweepResult r = v::run_sweep(std::move(spec), out, settings, {});
  fmt::print("{} trials: {} run now, {} from an earlier run, {} failed (recorded)\n", r.n_expected,
             r.n_run, r.n_skipped, r.n_failed);
  return r.complete ? 0 : 1;
}

int summarize(const std::string& dir) {
  const v::Summary summary = v::summarize_folder(dir);
  v::write_summary(dir, summary);
  fmt::print(
      "{:<14} {:<20} {:<11} {:>3} {:>4} | {:>13} {:>13} | {:>13} {:>13} | {:>7} {:>7} | "
      "{:>6}\n",
      "dataset", "method", "range", "n", "fail", "rot mean/med", "tr mean/med", "init rot m/md",
      "init tr m/md", "1d/2.5c", "2d/5c", "s med");
  for (const v::GroupSummary& g : summary.groups) {
    fmt::print(
        "{:<14} {:<20} {:<11} {:>3} {:>4} | {:>6.2f}/{:<6.2f} {:>6.1f}/{:<6.1f} | "
        "{:>6.2f}/{:<6.2f} "
        "{:>6.1f}/{:<6.1f} | {:>6.1f}% {:>6.1f}% | {:>6.1f}\n",
        g.dataset, g.method, g.range, g.n, g.n_failed, g.rot_deg.mean, g.rot_deg.median,
        g.trans_cm.mean, g.trans_cm.median, g.init_rot_deg.mean, g.init_rot_deg.median,
        g.init_trans_cm.mean, g.init_trans_cm.median,
        g.success.size() > 0 ? 100 * g.success[0].second : 0.0,
        g.success.size() > 1 ? 100 * g.success[1].second : 0.0, g.seconds.median);
  }
  const auto records = v::read_records(dir);
  std::map<std::string, std::array<int, 4>> closer;  // both, rot, trans, n
  fmt::print("\nper trial: start -> result (deg / cm)\n");
  for (const v::TrialRecord& r : records) {
    const bool rot = r.ok && r.rot_err_deg < r.init_rot_err_deg;
    const bool tr = r.ok && r.trans_err_cm < r.init_trans_err_cm;
    auto& c = closer[r.dataset + " " + r.method + " " + r.range];
    c[0] += rot && tr;
    c[1] += rot;
    c[2] += tr;
    c[3] += 1;
    fmt::print(
        "{:<14} {:<20} {:<11} frame {} trial {}: {:6.2f} / {:6.1f} -> {:6.2f} / {:6.1f} {}{}\n",
        r.dataset, r.method, r.range, r.frame, r.trial, r.init_rot_err_deg, r.init_trans_err_cm,
        r.rot_err_deg, r.trans_err_cm,
        rot && tr ? "closer" : (rot ? "rot closer" : (tr ? "trans closer" : "worse")),
        r.ok ? "" : " FAILED: " + r.failure_reason);
  }
  fmt::print("\ncloser than the start (rotation and translation / rotation / translation):\n");
  for (const auto& [k, c] : closer)
    fmt::print("{:<50} {} / {} / {} of {}\n", k, c[0], c[1], c[2], c[3]);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::string cmd = argc > 1 ? argv[1] : "";
    if (cmd == "sweep" && argc >= 4)
      return sweep(argv[2], argv[3], argc > 4 ? std::atoi(argv[4]) : 1);
    if (cmd == "summarize" && argc >= 3) return summarize(argv[2]);
    std::fprintf(stderr, "usage: ca_sweep sweep SPEC OUT [THREADS] | ca_sweep summarize OUT\n");
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ca_sweep: %s\n", e.what());
    return 1;
  }
}
