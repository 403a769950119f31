// calibench slurm sweep SPEC --out DIR --tasks N [resources] [--merge-after ok|any] [--submit]
// calibench slurm generate --out DIR --sequences M --tasks N [resources] [--submit]
//   [-- GENERATE OPTIONS...]
// Writes ready-to-submit sbatch job arrays (see validate/include/calibench/validate/slurm.hpp);
// --submit runs the written submit.sh, which calls sbatch and prints the job ids.
#include <cstdlib>
#include <filesystem>
#include <memory>

#include <fmt/format.h>
#include <sys/wait.h>

#include "calibench/core/error.hpp"
#include "calibench/validate/slurm.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

namespace fs = std::filesystem;

struct SlurmOptions {
  std::string spec, out, calibench, merge_after = "ok", job_name;
  int tasks = 0, sequences = 0;
  validate::SlurmResources resources;
  std::vector<std::string> generate_args;
  bool submit = false;
};

fs::path this_executable() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec)
    throw ConfigError("cannot find the calibench executable (/proc/self/exe); pass --calibench");
  return exe;
}

int finish(const validate::SlurmJobFiles& f, bool submit) {
  fmt::print("array   {}\n", f.array_script.string());
  if (!f.merge_script.empty()) fmt::print("merge   {}\n", f.merge_script.string());
  fmt::print("submit  {}\nlogs    {}\n", f.submit_script.string(), f.logs_dir.string());
  if (!submit) {
    fmt::print("submit with: {}\n", f.submit_script.string());
    return 0;
  }
  std::fflush(stdout);
  const int status = std::system(validate::shell_quote(f.submit_script.string()).c_str());
  if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw ConfigError(fmt::format("{} failed (is sbatch on the PATH and the cluster reachable?)",
                                  f.submit_script.string()));
  return 0;
}

void add_resources(CLI::App& app, SlurmOptions& o) {
  app.add_option("--tasks", o.tasks, "Array tasks N (shards)")->required();
  app.add_option("--partition", o.resources.partition, "sbatch --partition");
  app.add_option("--account", o.resources.account, "sbatch --account");
  app.add_option("--time", o.resources.time, "sbatch --time of each task")->capture_default_str();
  app.add_option("--cpus-per-task", o.resources.cpus_per_task,
                 "sbatch --cpus-per-task, also each task's --threads")
      ->capture_default_str();
  app.add_option("--mem", o.resources.memory, "sbatch --mem of each task, e.g. 4G");
  app.add_option("--calibench", o.calibench,
                 "The calibench executable as the compute nodes see it (default: this one)");
  app.add_option("--job-name", o.job_name, "sbatch --job-name");
  app.add_flag("--submit", o.submit, "Run the written submit.sh (sbatch) and print the job ids");
}

int run_slurm_sweep(const SlurmOptions& o) {
  validate::SlurmSweepJob job;
  job.spec = o.spec;
  job.out_dir = o.out;
  job.tasks = o.tasks;
  job.calibench = o.calibench.empty() ? this_executable() : fs::path(o.calibench);
  if (!o.job_name.empty()) job.job_name = o.job_name;
  job.resources = o.resources;
  job.merge_resources.time = o.resources.time;
  job.merge_resources.memory = o.resources.memory;
  job.merge_after = validate::parse_merge_after(o.merge_after);
  return finish(validate::write_sweep_jobs(job), o.submit);
}

int run_slurm_generate(const SlurmOptions& o) {
  validate::SlurmGenerateJob job;
  job.generate_args = o.generate_args;
  job.out_dir = o.out;
  job.sequences = o.sequences;
  job.tasks = o.tasks;
  job.calibench = o.calibench.empty() ? this_executable() : fs::path(o.calibench);
  if (!o.job_name.empty()) job.job_name = o.job_name;
  job.resources = o.resources;
  return finish(validate::write_generate_jobs(job), o.submit);
}

std::function<int()> setup_slurm(CLI::App& sub) {
  auto o = std::make_shared<SlurmOptions>();
  auto which = std::make_shared<int>(0);
  sub.require_subcommand(1);
  CLI::App* sweep = sub.add_subcommand(
      "sweep", "An array of N shards of a sweep spec, and a merge + summarize job after it");
  sweep->add_option("spec", o->spec, "Sweep spec (YAML)")->required()->check(CLI::ExistingFile);
  sweep->add_option("--out", o->out, "Results folder: shards/K, merged/, slurm/")->required();
  add_resources(*sweep, *o);
  sweep
      ->add_option("--merge-after", o->merge_after,
                   "ok: the merge job needs every task to succeed (afterok); any: it runs "
                   "after all tasks ended (afterany) and names the missing shards")
      ->capture_default_str();
  sweep->callback([which] { *which = 1; });
  CLI::App* generate = sub.add_subcommand(
      "generate", "An array of N tasks generating a set of M sequences, by sequence");
  generate->add_option("--out", o->out, "Folder of the set: sequence NN in OUT/NN, slurm/")
      ->required();
  generate->add_option("--sequences", o->sequences, "Sequences M in the set")->required();
  add_resources(*generate, *o);
  generate->add_option("generate_args", o->generate_args,
                       "calibench generate options, after --: e.g. -- --preset fixture");
  generate->callback([which] { *which = 2; });
  return [o, which] { return *which == 1 ? run_slurm_sweep(*o) : run_slurm_generate(*o); };
}

CALIBENCH_COMMAND("slurm",
                  "Write (and optionally submit) Slurm job arrays for a sweep or a generated set",
                  setup_slurm);

}  // namespace
}  // namespace calibench::cli
