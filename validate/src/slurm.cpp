#include "calibench/validate/slurm.hpp"

#include <algorithm>
#include <regex>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/version.hpp"
#include "calibench/validate/generation.hpp"
#include "calibench/validate/spec.hpp"

namespace calibench::validate {

namespace {

// Characters sbatch's #SBATCH lines and its %-patterns cannot carry in a path.
void check_path(const fs::path& p, const std::string& what) {
  const std::string s = p.string();
  if (s.find_first_of(" \t\n'\"%\\$`") != std::string::npos)
    throw ConfigError(fmt::format(
        "{} '{}': a path for Slurm job scripts may not hold spaces, quotes, '%', '$', '`' or "
        "backslashes (#SBATCH lines and log patterns cannot carry them)",
        what, s));
}

// Absolute, without resolving links: the nodes see the paths the user gave.
fs::path absolute_clean(const fs::path& p) {
  fs::path a = fs::absolute(p).lexically_normal();
  if (a.has_parent_path() && a.filename().empty()) a = a.parent_path();  // no trailing '/'
  return a;
}

void check_tasks(int tasks) {
  // Slurm's default MaxArraySize is 1001 (task ids up to 1000).
  if (tasks < 1 || tasks > 1000)
    throw ConfigError(fmt::format(
        "--tasks {}: expected 1 to 1000 array tasks (Slurm's default MaxArraySize is 1001)",
        tasks));
}

void check_name(const std::string& name) {
  if (!std::regex_match(name, std::regex("[A-Za-z0-9_.-]+")))
    throw ConfigError(
        fmt::format("job name '{}': expected letters, digits, '_', '.' or '-'", name));
}

void check_executable(const fs::path& calibench) {
  if (calibench.empty() || !fs::is_regular_file(calibench))
    throw ConfigError(fmt::format("calibench executable '{}' not found", calibench.string()));
}

// The #SBATCH lines of one job.
std::string sbatch_header(const std::string& job_name, const SlurmResources& r,
                          const std::string& output_pattern, const std::string& array) {
  std::string h = fmt::format("#SBATCH --job-name={}\n", job_name);
  if (!array.empty()) h += fmt::format("#SBATCH --array={}\n", array);
  if (!r.partition.empty()) h += fmt::format("#SBATCH --partition={}\n", r.partition);
  if (!r.account.empty()) h += fmt::format("#SBATCH --account={}\n", r.account);
  if (!r.time.empty()) h += fmt::format("#SBATCH --time={}\n", r.time);
  h += "#SBATCH --nodes=1\n#SBATCH --ntasks=1\n";
  h += fmt::format("#SBATCH --cpus-per-task={}\n", r.cpus_per_task);
  if (!r.memory.empty()) h += fmt::format("#SBATCH --mem={}\n", r.memory);
  h += fmt::format("#SBATCH --output={}\n", output_pattern);
  return h;
}

void write_script(const fs::path& path, const std::string& text) {
  write_file_atomic(path, text);
  fs::permissions(path,
                  fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                      fs::perms::others_read | fs::perms::others_exec,
                  fs::perm_options::replace);
}

// submit.sh: the array (all tasks, or --tasks LIST), then the merge job after it when there is
// one; --merge submits the merge job alone. Prints "array job ID" and "merge job ID".
std::string submit_script(const SlurmJobFiles& f, int tasks, const std::string& dependency) {
  const bool merge = !f.merge_script.empty();
  std::string s = "#!/bin/bash\n";
  s += fmt::format("# Written by calibench slurm (calibench {}).\n", version());
  s += "# Submits the job array";
  s += merge ? " and the merge job that waits for it; prints the job ids.\n" : "; prints its id.\n";
  s += fmt::format(
      "#   submit.sh                 every task, 1-{0} (finished shards end at once)\n"
      "#   submit.sh --tasks LIST    only those tasks, e.g. 3 or 2,5-7 (after a failure)\n",
      tasks);
  if (merge)
    s += "#   submit.sh --merge         the merge job alone, now: it merges a complete set and\n"
         "#                             names each missing or unfinished shard otherwise\n";
  s += "set -euo pipefail\n";
  s += fmt::format("tasks=1-{}\nmerge_only=0\n", tasks);
  s += fmt::format("usage() {{ echo 'usage: submit.sh [--tasks LIST]{}' >&2; }}\n",
                   merge ? " [--merge]" : "");
  s += "while [ $# -gt 0 ]; do\n  case \"$1\" in\n";
  s += "    --tasks) [ $# -ge 2 ] || { usage; exit 2; }; tasks=\"$2\"; shift 2 ;;\n";
  if (merge) s += "    --merge) merge_only=1; shift ;;\n";
  s += "    -h|--help) usage; exit 0 ;;\n";
  s += "    *) echo \"submit.sh: unknown argument '$1'\" >&2; usage; exit 2 ;;\n  esac\ndone\n";
  s += fmt::format("mkdir -p {}\n", shell_quote(f.logs_dir.string()));
  if (merge) {
    s += "if [ \"$merge_only\" = 1 ]; then\n";
    s += fmt::format("  merge=$(sbatch --parsable {})\n", shell_quote(f.merge_script.string()));
    s += "  echo \"merge job ${merge%%;*}\"\n  exit 0\nfi\n";
  }
  s += fmt::format("array=$(sbatch --parsable --array=\"$tasks\" {})\n",
                   shell_quote(f.array_script.string()));
  s += "array=\"${array%%;*}\"  # --parsable prints ID or ID;CLUSTER\n";
  s += fmt::format("echo \"array job $array (tasks $tasks of {})\"\n", tasks);
  if (merge) {
    s += fmt::format(
        "merge=$(sbatch --parsable --dependency={}:\"$array\" --kill-on-invalid-dep=yes {})\n",
        dependency, shell_quote(f.merge_script.string()));
    s += fmt::format("echo \"merge job ${{merge%%;*}} ({}:$array)\"\n", dependency);
  }
  return s;
}

// A sequence that is not complete yet would be generated by every array task at once, into
// the same folder. It has to exist before the array runs.
bool sequence_complete(const fs::path& dir) {
  const fs::path file = dir / "manifest.json";
  if (!fs::exists(file)) return false;
  try {
    return nlohmann::json::parse(read_file(file)).value("complete", false);
  } catch (const nlohmann::json::exception&) {
    return false;
  }
}

void check_no_generation_on_nodes(const fs::path& spec_path, int tasks, const fs::path& out) {
  const SweepSpec spec = load_sweep_spec(spec_path);
  for (const DatasetSpec& d : spec.datasets) {
    if (d.generate.is_null()) continue;
    std::vector<fs::path> dirs{d.path};
    const auto& rb = spec.robustness;
    if (rb && rb->regenerate &&
        (rb->datasets.empty() ||
         std::find(rb->datasets.begin(), rb->datasets.end(), d.label) != rb->datasets.end()))
      for (double v : rb->values) dirs.push_back(robustness_cache_dir(d.path, rb->parameter, v));
    for (const fs::path& dir : dirs)
      if (!sequence_complete(dir))
        throw ConfigError(fmt::format(
            "{}: dataset '{}' is generated on first use and {} holds no complete sequence yet; "
            "the {} array tasks would all generate it at once. Generate it first: run one shard "
            "here, `calibench sweep {} --shard 1/{} --out {}` (it writes the sequence, then "
            "shard 1, which the array finds done), then write the jobs again",
            spec_path.string(), d.label, dir.string(), tasks, spec_path.string(), tasks,
            (out / "shards" / "1").string()));
  }
}

SlurmJobFiles layout(const fs::path& out_dir) {
  SlurmJobFiles f;
  const fs::path slurm = out_dir / "slurm";
  f.array_script = slurm / "array.sbatch";
  f.submit_script = slurm / "submit.sh";
  f.logs_dir = slurm / "logs";
  return f;
}

}  // namespace

void SlurmResources::validate() const {
  const std::regex name("[A-Za-z0-9_.,-]*");
  if (!std::regex_match(partition, name))
    throw ConfigError(fmt::format(
        "--partition '{}': expected a partition name (letters, digits, '_', '.', '-'; several "
        "separated by commas)",
        partition));
  if (!std::regex_match(account, std::regex("[A-Za-z0-9_.-]*")))
    throw ConfigError(fmt::format(
        "--account '{}': expected an account name (letters, digits, '_', '.', '-')", account));
  // Slurm's --time forms: M, M:S, H:M:S, D-H, D-H:M, D-H:M:S.
  if (!time.empty() &&
      !std::regex_match(time, std::regex("\\d+(:\\d{1,2}){0,2}|\\d+-\\d{1,2}(:\\d{1,2}){0,2}")))
    throw ConfigError(fmt::format(
        "--time '{}': expected Slurm's MINUTES, MINUTES:SECONDS, HOURS:MINUTES:SECONDS, "
        "DAYS-HOURS, DAYS-HOURS:MINUTES or DAYS-HOURS:MINUTES:SECONDS",
        time));
  if (cpus_per_task < 1)
    throw ConfigError(fmt::format("--cpus-per-task {}: expected at least 1", cpus_per_task));
  if (!memory.empty() && !std::regex_match(memory, std::regex("[1-9]\\d*[KMGT]?")))
    throw ConfigError(fmt::format(
        "--mem '{}': expected a positive number of megabytes, or one with a K, M, G or T "
        "suffix (e.g. 4G)",
        memory));
}

std::string to_string(MergeAfter m) {
  return m == MergeAfter::kOk ? "afterok" : "afterany";
}

MergeAfter parse_merge_after(const std::string& text) {
  if (text == "ok" || text == "afterok") return MergeAfter::kOk;
  if (text == "any" || text == "afterany") return MergeAfter::kAny;
  throw ConfigError(fmt::format("--merge-after '{}': expected ok or any", text));
}

std::string shell_quote(const std::string& text) {
  std::string out = "'";
  for (char c : text) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

SlurmJobFiles write_sweep_jobs(const SlurmSweepJob& job) {
  check_tasks(job.tasks);
  check_name(job.job_name);
  job.resources.validate();
  job.merge_resources.validate();
  check_executable(job.calibench);
  if (!fs::is_regular_file(job.spec))
    throw ConfigError(fmt::format("sweep spec '{}' not found", job.spec.string()));
  const fs::path out = absolute_clean(job.out_dir);
  const fs::path spec = absolute_clean(job.spec);
  const fs::path exe = absolute_clean(job.calibench);
  check_path(out, "--out");
  check_path(spec, "spec");
  check_path(exe, "calibench executable");
  check_no_generation_on_nodes(spec, job.tasks, out);

  SlurmJobFiles f = layout(out);
  f.merge_script = out / "slurm" / "merge.sbatch";
  const std::string q_exe = shell_quote(exe.string());
  const std::string q_shards = shell_quote((out / "shards").string());
  const std::string q_merged = shell_quote((out / "merged").string());

  std::string array = "#!/bin/bash\n";
  array += fmt::format(
      "# Written by calibench slurm (calibench {}): array task K runs shard K/{} of the sweep\n"
      "# {} into shards/K. A shard resumes what an earlier run recorded, so resubmitting\n"
      "# (submit.sh --tasks K) reruns only the missing work.\n",
      version(), job.tasks, spec.string());
  array += sbatch_header(job.job_name, job.resources, (f.logs_dir / "array_%A_%a.out").string(),
                         fmt::format("1-{}", job.tasks));
  array += "set -euo pipefail\n";
  array += "K=\"${SLURM_ARRAY_TASK_ID:?this is a Slurm array task: submit it with submit.sh}\"\n";
  array += fmt::format(
      "exec {} sweep {} --shard \"$K/{}\" --out {}/\"$K\" --threads "
      "\"${{SLURM_CPUS_PER_TASK:-{}}}\" "
      "--quiet\n",
      q_exe, shell_quote(spec.string()), job.tasks, q_shards, job.resources.cpus_per_task);

  std::string merge = "#!/bin/bash\n";
  merge += fmt::format(
      "# Written by calibench slurm (calibench {}): merges shards/1..{} of the sweep into\n"
      "# merged/ and writes merged/summary.txt. An incomplete set is refused, naming each\n"
      "# missing or unfinished shard.\n",
      version(), job.tasks);
  SlurmResources mr = job.merge_resources;
  if (mr.partition.empty()) mr.partition = job.resources.partition;
  if (mr.account.empty()) mr.account = job.resources.account;
  merge += sbatch_header(job.job_name + "-merge", mr, (f.logs_dir / "merge_%j.out").string(), "");
  merge += "set -euo pipefail\n";
  merge += "shards=()\n";
  merge += fmt::format("for k in $(seq 1 {}); do shards+=({}/\"$k\"); done\n", job.tasks, q_shards);
  merge += fmt::format("{} merge --expect-shards {} \"${{shards[@]}}\" --out {}\n", q_exe,
                       job.tasks, q_merged);
  merge +=
      fmt::format("{} summarize --no-write {} > {}/summary.txt.part\n", q_exe, q_merged, q_merged);
  merge += fmt::format("mv {0}/summary.txt.part {0}/summary.txt\n", q_merged);

  fs::create_directories(f.logs_dir);
  fs::create_directories(out / "shards");
  write_script(f.array_script, array);
  write_script(f.merge_script, merge);
  write_script(f.submit_script, submit_script(f, job.tasks, to_string(job.merge_after)));
  return f;
}

SlurmJobFiles write_generate_jobs(const SlurmGenerateJob& job) {
  check_tasks(job.tasks);
  check_name(job.job_name);
  job.resources.validate();
  check_executable(job.calibench);
  if (job.sequences < 1)
    throw ConfigError(fmt::format("--sequences {}: expected at least 1", job.sequences));
  if (job.tasks > job.sequences)
    throw ConfigError(fmt::format(
        "--tasks {} for {} sequences: a task generates whole sequences, so at most {} tasks",
        job.tasks, job.sequences, job.sequences));
  // The writer sets these itself; given twice, generate would refuse them late, on the nodes.
  for (const std::string& a : job.generate_args)
    for (const char* own : {"--out", "--shard", "--sequences", "--resume", "--force", "--threads"})
      if (a == own || a.rfind(std::string(own) + "=", 0) == 0)
        throw ConfigError(fmt::format(
            "generate option '{}': calibench slurm sets --out, --sequences, --shard, --resume "
            "and --threads of each task itself",
            a));
  const fs::path out = absolute_clean(job.out_dir);
  const fs::path exe = absolute_clean(job.calibench);
  check_path(out, "--out");
  check_path(exe, "calibench executable");

  SlurmJobFiles f = layout(out);
  std::string args;
  for (const std::string& a : job.generate_args) args += " " + shell_quote(a);
  std::string array = "#!/bin/bash\n";
  array += fmt::format(
      "# Written by calibench slurm (calibench {}): array task K generates the sequences i of\n"
      "# the set of {} with i mod {} = K - 1, into NN/. A sequence resumes from its finished\n"
      "# frames, so resubmitting (submit.sh --tasks K) reruns only the missing work.\n",
      version(), job.sequences, job.tasks);
  array += sbatch_header(job.job_name, job.resources, (f.logs_dir / "array_%A_%a.out").string(),
                         fmt::format("1-{}", job.tasks));
  array += "set -euo pipefail\n";
  array += "K=\"${SLURM_ARRAY_TASK_ID:?this is a Slurm array task: submit it with submit.sh}\"\n";
  array += fmt::format(
      "exec {} generate{} --sequences {} --shard \"$K/{}\" --out {} --resume --threads "
      "\"${{SLURM_CPUS_PER_TASK:-{}}}\" --quiet\n",
      shell_quote(exe.string()), args, job.sequences, job.tasks, shell_quote(out.string()),
      job.resources.cpus_per_task);

  fs::create_directories(f.logs_dir);
  write_script(f.array_script, array);
  write_script(f.submit_script, submit_script(f, job.tasks, ""));
  return f;
}

}  // namespace calibench::validate
