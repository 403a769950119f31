#pragma once
// Slurm job scripts for sweeps and dataset generation: an sbatch job array of N tasks, each one
// shard (`calibench sweep SPEC --shard K/N`, `calibench generate ... --shard K/N`), and for a
// sweep a merge-and-summarize job that waits for the array (--dependency=afterok by default).
//
// Layout written under the job's out_dir (every path in the scripts absolute, so the jobs run
// from any working directory of a shared filesystem):
//   slurm/array.sbatch   the array; task K runs shard K/N and resumes what an earlier run of
//                        shard K recorded, so a resubmission reruns only the missing work
//   slurm/merge.sbatch   (sweeps) calibench merge --expect-shards N of shards/1..N into merged/,
//                        then calibench summarize merged > merged/summary.txt; it refuses an
//                        incomplete set and names the missing or unfinished shards
//   slurm/submit.sh      submits them and prints the job ids:
//                          submit.sh                 the whole array (+ merge job)
//                          submit.sh --tasks 2,5-7   only those tasks (+ a new merge job)
//                          submit.sh --merge         the merge job alone, without dependency
//   slurm/logs/          one log per task (array_%A_%a.out) and per merge job
//   shards/K/            (sweeps) shard K's results folder; merged/ the merged one
//   NN/                  (generation) sequence NN of the set
#include <filesystem>
#include <string>
#include <vector>

namespace calibench::validate {

namespace fs = std::filesystem;

/// sbatch options of each task. Empty strings leave the cluster's defaults.
struct SlurmResources {
  std::string partition;          ///< --partition (a name, or several comma-separated)
  std::string account;            ///< --account
  std::string time = "01:00:00";  ///< --time per task: MINUTES, [HH:]MM:SS or D-HH[:MM[:SS]]
  int cpus_per_task = 1;          ///< --cpus-per-task; also the shard's --threads
  std::string memory;             ///< --mem per task: a number with an optional K, M, G or T
  /// Throws ConfigError naming the option and the accepted form.
  void validate() const;
};

/// When the merge job may start: afterok (every array task succeeded; after a failure Slurm
/// cancels the merge job, DependencyNeverSatisfied) or afterany (after every task ended, in
/// any state: the merge job then runs and, for a failed task, names the missing shard).
enum class MergeAfter { kOk, kAny };
std::string to_string(MergeAfter m);                    ///< "afterok", "afterany"
MergeAfter parse_merge_after(const std::string& text);  ///< "ok"/"afterok", "any"/"afterany"

/// The paths a written job consists of.
struct SlurmJobFiles {
  fs::path array_script, merge_script, submit_script;  ///< merge_script empty for generation
  fs::path logs_dir;
};

/// A sweep spec run as N shards.
struct SlurmSweepJob {
  fs::path spec;       ///< sweep spec; on the shared filesystem
  fs::path out_dir;    ///< the layout above
  int tasks = 4;       ///< N, array tasks = shards
  fs::path calibench;  ///< the calibench executable as the compute nodes see it
  std::string job_name = "calibench-sweep";
  SlurmResources resources;        ///< of each array task
  SlurmResources merge_resources;  ///< of the merge job (partition and account as above)
  MergeAfter merge_after = MergeAfter::kOk;
};

/// A set of `sequences` generated sequences (calibench generate --sequences M) in N tasks,
/// each generating the sequences of its shard (sequence i in shard i mod N + 1).
struct SlurmGenerateJob {
  std::vector<std::string> generate_args;  ///< calibench generate options, e.g. --preset fixture
  fs::path out_dir;                        ///< the set: sequence NN in out_dir/NN
  int sequences = 1;
  int tasks = 1;
  fs::path calibench;
  std::string job_name = "calibench-generate";
  SlurmResources resources;
};

/// Writes the scripts (atomically, executable). Checks every setting first (ConfigError).
SlurmJobFiles write_sweep_jobs(const SlurmSweepJob& job);
SlurmJobFiles write_generate_jobs(const SlurmGenerateJob& job);

/// `text` quoted for a POSIX shell (single quotes).
std::string shell_quote(const std::string& text);

}  // namespace calibench::validate
