// The Slurm job writer: the scripts it writes, what submit.sh passes to sbatch (through a
// stand-in sbatch that records its arguments), and the settings it refuses. The scripts are
// run on a real Slurm in tests/cluster.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <fmt/format.h>
#include <unistd.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/validate/slurm.hpp"

namespace calibench::validate {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  const fs::path p =
      fs::temp_directory_path() / fmt::format("calibench_slurm_{}_{}", ::getpid(), name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// A results-only spec (a real dataset path, no generation), enough for the writer.
fs::path write_spec(const fs::path& dir) {
  const fs::path spec = dir / "spec.yaml";
  std::ofstream(spec) << "seed: 1\ntrials_per_frame: 2\nprotocols: [uniform]\n"
                         "ranges: [\"5deg/0.5m\"]\n"
                         "datasets:\n  - {label: real, domain: real, path: kitti}\n"
                         "methods: [identity]\n";
  fs::create_directories(dir / "kitti");
  return spec;
}

// Runs a shell command line; returns its exit status and, in `out`, its stdout.
int run(const std::string& command, std::string& out) {
  out.clear();
  FILE* pipe = ::popen(command.c_str(), "r");
  if (!pipe) return -1;
  char buffer[4096];
  std::size_t n;
  while ((n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0) out.append(buffer, n);
  const int status = ::pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// A stand-in sbatch on PATH: appends its arguments to calls.txt, prints job ids 101, 102, ...
fs::path fake_sbatch(const fs::path& dir) {
  const fs::path bin = dir / "bin";
  fs::create_directories(bin);
  const fs::path sbatch = bin / "sbatch";
  std::ofstream(sbatch) << "#!/bin/bash\n"
                           "n=$(($(cat \""
                        << (dir / "count").string() << "\" 2>/dev/null || echo 100) + 1))\n"
                        << "echo $n > \"" << (dir / "count").string() << "\"\n"
                        << "echo \"$*\" >> \"" << (dir / "calls.txt").string() << "\"\n"
                        << "echo \"$n;cluster\"\n";
  fs::permissions(sbatch, fs::perms::owner_all);
  return bin;
}

TEST(SlurmJobs, SweepArrayMergeAndSubmitScripts) {
  const fs::path dir = temp_dir("sweep");
  SlurmSweepJob job;
  job.spec = write_spec(dir);
  job.out_dir = dir / "results";
  job.tasks = 4;
  job.calibench = "/bin/true";  // as the nodes see it; only its existence is checked
  job.resources.partition = "cpu,short";
  job.resources.account = "lab-7";
  job.resources.time = "1-02:30:00";
  job.resources.cpus_per_task = 3;
  job.resources.memory = "8G";
  job.merge_resources.time = "10";
  const SlurmJobFiles f = write_sweep_jobs(job);
  const fs::path out = fs::absolute(job.out_dir);
  EXPECT_EQ(f.array_script, out / "slurm" / "array.sbatch");
  EXPECT_TRUE(fs::is_directory(f.logs_dir));  // Slurm does not create the log folder

  const std::string array = read_file(f.array_script);
  for (const char* line :
       {"#SBATCH --array=1-4\n", "#SBATCH --partition=cpu,short\n", "#SBATCH --account=lab-7\n",
        "#SBATCH --time=1-02:30:00\n", "#SBATCH --cpus-per-task=3\n", "#SBATCH --mem=8G\n",
        "#SBATCH --job-name=calibench-sweep\n"})
    EXPECT_TRUE(contains(array, line)) << line << " missing in\n" << array;
  EXPECT_TRUE(contains(
      array, fmt::format("#SBATCH --output={}/slurm/logs/array_%A_%a.out\n", out.string())));
  EXPECT_TRUE(contains(array, fmt::format("exec '/bin/true' sweep '{}' --shard \"$K/4\" --out "
                                          "'{}/shards'/\"$K\" --threads "
                                          "\"${{SLURM_CPUS_PER_TASK:-3}}\" --quiet\n",
                                          fs::absolute(job.spec).string(), out.string())))
      << array;

  const std::string merge = read_file(f.merge_script);
  EXPECT_TRUE(contains(merge, "#SBATCH --time=10\n")) << merge;
  EXPECT_TRUE(contains(merge, "#SBATCH --partition=cpu,short\n"));  // the array's
  EXPECT_TRUE(contains(merge, "#SBATCH --cpus-per-task=1\n"));
  EXPECT_FALSE(contains(merge, "--array"));
  EXPECT_TRUE(contains(merge, fmt::format("'/bin/true' merge --expect-shards 4 \"${{shards[@]}}\" "
                                          "--out '{}/merged'\n",
                                          out.string())))
      << merge;
  EXPECT_TRUE(contains(merge, "summarize --no-write"));

  // The merge script's shard list, evaluated by bash: shards/1 .. shards/4.
  std::string listed;
  ASSERT_EQ(run(fmt::format("bash -c 'set -e; eval \"$(grep -E \"^(shards=|for k)\" {})\"; "
                            "printf \"%s\\n\" \"${{shards[@]}}\"'",
                            f.merge_script.string()),
                listed),
            0);
  EXPECT_EQ(listed,
            fmt::format("{0}/shards/1\n{0}/shards/2\n{0}/shards/3\n{0}/shards/4\n", out.string()));

  // submit.sh: the array, then the merge job after it; --tasks resubmits some; --merge alone.
  const fs::path bin = fake_sbatch(dir);
  const std::string env = fmt::format("PATH={}:$PATH ", bin.string());
  std::string printed;
  ASSERT_EQ(run(env + f.submit_script.string(), printed), 0);
  EXPECT_EQ(printed, "array job 101 (tasks 1-4 of 4)\nmerge job 102 (afterok:101)\n");
  ASSERT_EQ(run(env + f.submit_script.string() + " --tasks 2,4", printed), 0);
  EXPECT_EQ(printed, "array job 103 (tasks 2,4 of 4)\nmerge job 104 (afterok:103)\n");
  ASSERT_EQ(run(env + f.submit_script.string() + " --merge", printed), 0);
  EXPECT_EQ(printed, "merge job 105\n");
  EXPECT_NE(run(env + f.submit_script.string() + " --bogus 2>/dev/null", printed), 0);
  EXPECT_EQ(read_file(dir / "calls.txt"),
            fmt::format("--parsable --array=1-4 {0}\n"
                        "--parsable --dependency=afterok:101 --kill-on-invalid-dep=yes {1}\n"
                        "--parsable --array=2,4 {0}\n"
                        "--parsable --dependency=afterok:103 --kill-on-invalid-dep=yes {1}\n"
                        "--parsable {1}\n",
                        f.array_script.string(), f.merge_script.string()));

  // afterany: the merge job runs after a failed task too (and names what is missing).
  job.merge_after = MergeAfter::kAny;
  write_sweep_jobs(job);
  ASSERT_EQ(run(env + f.submit_script.string(), printed), 0);
  EXPECT_EQ(printed, "array job 106 (tasks 1-4 of 4)\nmerge job 107 (afterany:106)\n");
}

TEST(SlurmJobs, GenerateArrayScript) {
  const fs::path dir = temp_dir("generate");
  SlurmGenerateJob job;
  job.generate_args = {"--preset", "fixture", "--scene", "my street.yaml"};
  job.out_dir = dir / "set";
  job.sequences = 10;
  job.tasks = 3;
  job.calibench = "/bin/true";
  job.resources.cpus_per_task = 2;
  const SlurmJobFiles f = write_generate_jobs(job);
  EXPECT_TRUE(f.merge_script.empty());
  const std::string array = read_file(f.array_script);
  EXPECT_TRUE(contains(array, "#SBATCH --array=1-3\n"));
  EXPECT_TRUE(contains(array, "#SBATCH --job-name=calibench-generate\n"));
  EXPECT_TRUE(contains(
      array,
      fmt::format("exec '/bin/true' generate '--preset' 'fixture' '--scene' 'my street.yaml' "
                  "--sequences 10 --shard \"$K/3\" --out '{}' --resume --threads "
                  "\"${{SLURM_CPUS_PER_TASK:-2}}\" --quiet\n",
                  fs::absolute(job.out_dir).string())))
      << array;
  const fs::path bin = fake_sbatch(dir);
  std::string printed;
  ASSERT_EQ(run(fmt::format("PATH={}:$PATH {}", bin.string(), f.submit_script.string()), printed),
            0);
  EXPECT_EQ(printed, "array job 101 (tasks 1-3 of 3)\n");
  // No merge for a generated set: --merge is not an option of its submit.sh.
  EXPECT_NE(run(fmt::format("PATH={}:$PATH {} --merge 2>/dev/null", bin.string(),
                            f.submit_script.string()),
                printed),
            0);

  SlurmGenerateJob own = job;
  own.generate_args = {"--out", "x"};
  EXPECT_THROW(write_generate_jobs(own), ConfigError);
  own.generate_args = {"--threads=4"};
  EXPECT_THROW(write_generate_jobs(own), ConfigError);
  own = job;
  own.tasks = 11;  // more tasks than sequences
  EXPECT_THROW(write_generate_jobs(own), ConfigError);
}

// Each bad setting is refused before anything is written, naming the option.
TEST(SlurmJobs, BadSettingsAreRefusedNamingTheOption) {
  const fs::path dir = temp_dir("bad");
  SlurmSweepJob good;
  good.spec = write_spec(dir);
  good.out_dir = dir / "results";
  good.calibench = "/bin/true";
  const auto refused = [&](const SlurmSweepJob& job, const std::string& named) {
    try {
      write_sweep_jobs(job);
    } catch (const ConfigError& e) {
      EXPECT_TRUE(contains(e.what(), named)) << e.what();
      return true;
    }
    return false;
  };
  for (const char* t : {"1:2:3:4", "abc", "1-", "-5", "10h"}) {
    SlurmSweepJob j = good;
    j.resources.time = t;
    EXPECT_TRUE(refused(j, "--time")) << t;
  }
  for (const char* t : {"30", "30:00", "2:30:00", "1-12", "1-12:30", "7-00:00:00"}) {
    SlurmSweepJob j = good;
    j.out_dir = dir / "accepted";
    j.resources.time = t;
    EXPECT_FALSE(refused(j, "--time")) << t;
  }
  for (const char* m : {"0", "4GB", "-1G", "4 G", "1.5G"}) {
    SlurmSweepJob j = good;
    j.resources.memory = m;
    EXPECT_TRUE(refused(j, "--mem")) << m;
  }
  SlurmSweepJob j = good;
  j.resources.partition = "cpu;rm -rf";
  EXPECT_TRUE(refused(j, "--partition"));
  j = good;
  j.resources.account = "a b";
  EXPECT_TRUE(refused(j, "--account"));
  j = good;
  j.resources.cpus_per_task = 0;
  EXPECT_TRUE(refused(j, "--cpus-per-task"));
  j = good;
  j.tasks = 0;
  EXPECT_TRUE(refused(j, "--tasks"));
  j = good;
  j.out_dir = dir / "with space";
  EXPECT_TRUE(refused(j, "--out"));
  j = good;
  j.calibench = dir / "no-such-calibench";
  EXPECT_TRUE(refused(j, "calibench executable"));
  EXPECT_FALSE(fs::exists(dir / "results"));
  EXPECT_THROW(parse_merge_after("sometimes"), ConfigError);
  EXPECT_EQ(parse_merge_after("any"), MergeAfter::kAny);

  // A dataset generated on first use would be generated by every task at once: refused, with
  // the command that generates it first.
  const fs::path gen_spec = dir / "gen.yaml";
  std::ofstream(gen_spec) << "seed: 1\ntrials_per_frame: 1\nprotocols: [uniform]\n"
                             "ranges: [\"5deg/0.5m\"]\n"
                             "datasets:\n  - {label: sim, domain: sim, path: sim-seq, "
                             "generate: {preset: fixture}}\n"
                             "methods: [identity]\n";
  j = good;
  j.spec = gen_spec;
  try {
    write_sweep_jobs(j);
    ADD_FAILURE() << "a spec generating its data on the nodes was accepted";
  } catch (const ConfigError& e) {
    EXPECT_TRUE(contains(e.what(), "dataset 'sim' is generated on first use")) << e.what();
    EXPECT_TRUE(contains(e.what(), "--shard 1/4 --out")) << e.what();
  } catch (const std::exception& e) {
    // A build without the render module refuses the generate block itself.
    EXPECT_TRUE(contains(e.what(), "generate")) << e.what();
  }
}

TEST(SlurmJobs, ShellQuote) {
  EXPECT_EQ(shell_quote("a b"), "'a b'");
  EXPECT_EQ(shell_quote("it's"), "'it'\\''s'");
  std::string out;
  ASSERT_EQ(run("printf %s " + shell_quote("it's $HOME `x` \"q\""), out), 0);
  EXPECT_EQ(out, "it's $HOME `x` \"q\"");
}

}  // namespace
}  // namespace calibench::validate
