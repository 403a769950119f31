// calibench sweep SPEC.yaml --out DIR [--shard K/N] [--threads T]
// Runs (or resumes) a decalibration sweep; see validate/include/calibench/validate/spec.hpp.
#include <atomic>
#include <csignal>
#include <memory>

#include <fmt/format.h>
#include <unistd.h>

#include "calibench/core/progress.hpp"
#include "calibench/methods/builtin.hpp"
#include "calibench/validate/spec.hpp"
#include "calibench/validate/sweep.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

// Ctrl-C (or SIGTERM, as Slurm's scancel sends) asks the sweep to stop: what is recorded stays
// recorded, and the trials it interrupted are not recorded (they run again on resume).
std::atomic<bool> g_interrupted{false};
extern "C" void on_interrupt(int) {
  g_interrupted = true;
}

struct SweepOptions {
  std::string spec, out, shard;
  int threads = validate::SweepSettings{}.threads;
  bool quiet = false;
};

int run_sweep_command(const SweepOptions& o) {
  methods::register_builtin_methods();
  validate::SweepSettings settings;
  settings.threads = o.threads;
  if (!o.shard.empty()) settings.shard = validate::Shard::parse(o.shard);
  validate::SweepSpec spec = validate::load_sweep_spec(o.spec);  // every check before work
  settings.cancel = &g_interrupted;
  std::signal(SIGINT, on_interrupt);
  std::signal(SIGTERM, on_interrupt);
  ProgressBar bar("sweep", !o.quiet);
  const validate::SweepResult r =
      validate::run_sweep(std::move(spec), o.out, settings, bar.callback());
  bar.finish();
  fmt::print("{} trials{}: {} run now, {} from an earlier run, {} failed (recorded)\n",
             r.n_expected, settings.shard.whole() ? "" : " in shard " + settings.shard.label(),
             r.n_run, r.n_skipped, r.n_failed);
  fmt::print("records  {}\nsummary  {}\n", r.records_path.string(), r.summary_path.string());
  if (!r.complete) {
    fmt::print("{}: run the same command again to resume\n",
               g_interrupted ? "interrupted" : "incomplete");
    return 1;
  }
  return 0;
}

CALIBENCH_COMMAND(
    "sweep", "Run a decalibration sweep from a spec (resumable; --shard K/N for a subset)",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<SweepOptions>();
      sub.add_option("spec", o->spec, "Sweep spec (YAML)")->required()->check(CLI::ExistingFile);
      sub.add_option("--out", o->out,
                     "Results folder (created; resumed if it "
                     "holds the same spec)")
          ->required();
      sub.add_option("--shard", o->shard, "Run only shard K of N, e.g. 2/4");
      sub.add_option("--threads", o->threads, "Worker threads (0: all cores)")
          ->capture_default_str();
      sub.add_flag("--quiet", o->quiet, "No progress bar");
      return [o] { return run_sweep_command(*o); };
    });

}  // namespace
}  // namespace calibench::cli
