// `calibench slurm` on a real Slurm: a single-node cluster on localhost (munged, slurmctld and
// slurmd of Debian's munge and slurm-wlm, 2 CPUs, a config written into a temporary folder),
// a 4-task sweep array and its merge job, and the fault case: one array task cancelled mid-run,
// the merge job refusing and naming the missing shard, the resubmitted task completing the
// sweep. The cluster (scripts/local-slurm.sh) needs root: munged and slurmd run as root here.
// The cluster tests skip, saying why, where the daemons cannot start;
// CALIBENCH_REQUIRE_SLURM=1 makes that a failure.
//
// The scripts are also run by hand, without Slurm (SLURM_ARRAY_TASK_ID set as Slurm sets it),
// and a generated set of sequences written in shards is compared with one unsharded run.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "calibench/core/io_util.hpp"
#include "calibench/validate/record.hpp"
#include "calibench/validate/sweep.hpp"

namespace calibench::validate {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

const fs::path kCalibench = fs::path(CALIBENCH_BINARY_DIR) / "bin" / "calibench";

fs::path temp_dir(const std::string& name) {
  const fs::path p =
      fs::temp_directory_path() / fmt::format("calibench_cluster_{}_{}", ::getpid(), name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

// Runs a shell command line; returns its exit status, stdout and stderr in `out`.
int sh(const std::string& command, std::string* out = nullptr) {
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return -1;
  std::string text;
  char buffer[4096];
  std::size_t n;
  while ((n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0) text.append(buffer, n);
  const int status = ::pclose(pipe);
  if (out) *out = text;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string q(const fs::path& p) {
  return "'" + p.string() + "'";
}

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Records without their timing fields, which differ from run to run.
std::vector<nlohmann::json> untimed(const std::vector<TrialRecord>& records) {
  std::vector<nlohmann::json> out;
  for (const auto& r : records) {
    nlohmann::json j = to_json(r);
    j.erase("seconds");
    for (auto& s : j["stages"]) s.erase("seconds");
    out.push_back(j);
  }
  return out;
}

// A tiny sweep on the three real KITTI frames: identity (instant) and mutual_info (about a
// second per trial), so that a shard runs long enough to be cancelled mid-run.
fs::path write_spec(const fs::path& dir, const std::string& methods, int trials_per_frame = 4) {
  const fs::path spec = dir / "spec.yaml";
  std::ofstream(spec) << fmt::format(
      "seed: 7\ntrials_per_frame: {}\nprotocols: [uniform]\nranges: [\"2deg/0.2m\"]\n"
      "datasets:\n  - {{label: kitti, domain: real, path: {}/kitti-object}}\n"
      "methods: [{}]\n",
      trials_per_frame, CALIBENCH_SHARED_DATA, methods);
  return spec;
}

// The unsharded run every sharded one is compared with.
fs::path unsharded_run(const fs::path& dir, const fs::path& spec) {
  const fs::path whole = dir / "whole";
  std::string out;
  EXPECT_EQ(
      sh(fmt::format("{} sweep {} --out {} --threads 2 --quiet", q(kCalibench), q(spec), q(whole)),
         &out),
      0)
      << out;
  return whole;
}

// A single-node Slurm on 127.0.0.1 through scripts/local-slurm.sh (munged, slurmctld, slurmd,
// every file of theirs in one folder). stop() and the destructor end exactly the daemons it
// started, by their pid files.
class LocalSlurm {
 public:
  ~LocalSlurm() { stop(); }

  /// Starts the daemons; an empty string when the node is up, otherwise why it is not.
  std::string start(const fs::path& dir, int cpus) {
    dir_ = dir;
    std::string out;
    const int rc = sh(fmt::format("bash {} start {} {}", q(script()), q(dir), cpus), &out);
    if (rc != 0) return (rc == 3 ? "" : "the daemons did not start: ") + out;
    ::setenv("SLURM_CONF", (dir / "slurm.conf").c_str(), 1);
    return {};
  }

  void stop() {
    if (dir_.empty()) return;
    sh(fmt::format("bash {} stop {}", q(script()), q(dir_)));
    dir_.clear();
  }

  std::string logs() const {
    std::string text;
    for (const char* name : {"slurmctld.log", "slurmd.log", "munged.log"}) {
      std::string tail;
      sh(fmt::format("tail -n 5 {}", q(dir_ / "log" / name)), &tail);
      text += fmt::format("\n--- {}:\n{}", name, tail);
    }
    return text;
  }

 private:
  static fs::path script() { return fs::path(CALIBENCH_SOURCE_DIR) / "scripts" / "local-slurm.sh"; }
  fs::path dir_;
};

// Starts the cluster, or skips the test saying why (fails under CALIBENCH_REQUIRE_SLURM=1).
#define START_SLURM_OR_SKIP(cluster, dir)                                        \
  do {                                                                           \
    const std::string why = (cluster).start((dir) / "slurm", 2);                 \
    if (!why.empty()) {                                                          \
      const char* require = std::getenv("CALIBENCH_REQUIRE_SLURM");              \
      if (require && std::string(require) == "1") FAIL() << "no Slurm: " << why; \
      GTEST_SKIP() << "cannot start a local Slurm, skipping: " << why;           \
    }                                                                            \
  } while (0)

// "array job 12 (...)" / "merge job 13 (...)" from submit.sh's output.
std::string job_id(const std::string& printed, const std::string& which) {
  std::smatch m;
  if (std::regex_search(printed, m, std::regex(which + " job ([0-9]+)"))) return m[1];
  return {};
}

// Waits until none of the jobs is pending or running; false after `timeout_s`.
// Sanitizer builds scale the waits as they scale ctest's timeouts (tests/cluster/CMakeLists.txt):
// under ASan one task of a mutual_info sweep took about 4 min.
bool wait_for_jobs(const std::vector<std::string>& ids, double timeout_s) {
  timeout_s *= CALIBENCH_TIMEOUT_SCALE;
  std::string list;
  for (const auto& id : ids) list += (list.empty() ? "" : ",") + id;
  const auto t0 = Clock::now();
  std::string out;
  while (seconds_since(t0) < timeout_s) {
    if (sh("squeue -h -o %i -j " + list, &out) == 0 && out.find_first_not_of(" \n") == out.npos)
      return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
  }
  return false;
}

// JobState of a job or array task ("COMPLETED", "FAILED", "CANCELLED", ...).
std::string job_state(const std::string& id) {
  std::string out;
  sh("scontrol -o show job " + id, &out);
  std::smatch m;
  return std::regex_search(out, m, std::regex("JobState=([A-Z_]+)")) ? std::string(m[1]) : out;
}

// JobState of array task K. A task cancelled while pending never becomes a job of its own:
// scontrol shows it only in the array's record (ArrayTaskId=K).
std::string task_state(const std::string& array, int k) {
  std::string out;
  sh("scontrol -o show job " + array, &out);
  std::istringstream lines(out);
  std::smatch m;
  for (std::string line; std::getline(lines, line);)
    if (line.find(fmt::format(" ArrayTaskId={} ", k)) != std::string::npos &&
        std::regex_search(line, m, std::regex("JobState=([A-Z_]+)")))
      return m[1];
  return "no task " + std::to_string(k) + " in: " + out;
}

std::string submit(const fs::path& cluster_dir, const std::string& args, std::string& printed) {
  EXPECT_EQ(sh(q(cluster_dir / "slurm" / "submit.sh") + " " + args, &printed), 0) << printed;
  return job_id(printed, "array");
}

TEST(SlurmCluster, SweepArrayAndMergeEqualTheUnshardedRun) {
  const fs::path dir = temp_dir("array");
  LocalSlurm slurm;
  START_SLURM_OR_SKIP(slurm, dir);
  const fs::path spec = write_spec(dir, "identity, mutual_info");
  auto t0 = Clock::now();
  const fs::path whole = unsharded_run(dir, spec);
  const double whole_s = seconds_since(t0);

  const fs::path out = dir / "cluster";
  std::string printed;
  t0 = Clock::now();
  ASSERT_EQ(sh(fmt::format("{} slurm sweep {} --out {} --tasks 4 --cpus-per-task 1 --time 10 "
                           "--mem 256M --submit",
                           q(kCalibench), q(spec), q(out)),
               &printed),
            0)
      << printed;
  const std::string array = job_id(printed, "array"), merge = job_id(printed, "merge");
  ASSERT_FALSE(array.empty() || merge.empty()) << printed;
  ASSERT_TRUE(wait_for_jobs({array, merge}, 240))
      << "jobs still queued after 240 s" << slurm.logs();
  const double cluster_s = seconds_since(t0);
  for (int k = 1; k <= 4; ++k) EXPECT_EQ(task_state(array, k), "COMPLETED");
  EXPECT_EQ(job_state(merge), "COMPLETED")
      << read_file(out / "slurm" / "logs" / fmt::format("merge_{}.out", merge));
  EXPECT_TRUE(read_manifest(out / "merged").complete);
  EXPECT_EQ(untimed(read_records(out / "merged")), untimed(read_records(whole)));
  EXPECT_NE(read_file(out / "merged" / "summary.txt").find("mutual_info"), std::string::npos);
  std::printf(
      "unsharded run (2 threads) %.1f s; 4-task array + merge on the local Slurm "
      "(2 CPUs) %.1f s from submission to the merged summary\n",
      whole_s, cluster_s);
}

TEST(SlurmCluster, CancelledTaskIsNamedAndResubmittingItCompletesTheSweep) {
  const fs::path dir = temp_dir("fault");
  LocalSlurm slurm;
  START_SLURM_OR_SKIP(slurm, dir);
  const fs::path spec = write_spec(dir, "identity, mutual_info");
  const fs::path whole = unsharded_run(dir, spec);
  const std::vector<TrialRecord> expected = read_records(whole);

  // The shard to cancel: the one with the most mutual_info trials (the slow ones).
  int victim = 1;
  std::size_t most = 0, victim_trials = 0;
  for (int k = 1; k <= 4; ++k) {
    std::size_t slow = 0, all = 0;
    for (const auto& r : expected)
      if (Shard{k, 4}.contains(r.key)) {
        ++all;
        if (r.method == "mutual_info") ++slow;
      }
    if (slow > most) most = slow, victim = k, victim_trials = all;
  }
  ASSERT_GE(most, 2u) << "the spec gives no shard two slow trials";

  // afterany: the merge job runs once every task has ended, the cancelled one included.
  const fs::path out = dir / "cluster";
  std::string printed;
  ASSERT_EQ(sh(fmt::format("{} slurm sweep {} --out {} --tasks 4 --time 10 --merge-after any",
                           q(kCalibench), q(spec), q(out)),
               &printed),
            0)
      << printed;
  const std::string array = submit(out, "", printed), merge = job_id(printed, "merge");
  ASSERT_FALSE(array.empty() || merge.empty()) << printed;

  // Cancel the task once it has recorded a trial and has at least two to go.
  const fs::path victim_records = out / "shards" / std::to_string(victim) / "records.jsonl";
  const std::string victim_task = fmt::format("{}_{}", array, victim);
  bool cancelled = false;
  const auto t0 = Clock::now();
  while (!cancelled && seconds_since(t0) < 180) {
    std::size_t lines = 0;
    if (fs::exists(victim_records)) {
      const std::string text = read_file(victim_records);
      lines = static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
    }
    if (lines >= 1) {
      ASSERT_LE(lines + 2, victim_trials) << "shard " << victim << " ran too fast to cancel";
      ASSERT_EQ(sh("scancel " + victim_task), 0);
      cancelled = true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_TRUE(cancelled) << "task " << victim_task << " recorded nothing in 180 s" << slurm.logs();
  ASSERT_TRUE(wait_for_jobs({array, merge}, 240)) << slurm.logs();
  EXPECT_EQ(task_state(array, victim), "CANCELLED");
  const Manifest cut = read_manifest(out / "shards" / std::to_string(victim));
  EXPECT_FALSE(cut.complete);
  const std::size_t kept = read_records(out / "shards" / std::to_string(victim)).size();
  EXPECT_GE(kept, 1u);
  EXPECT_LT(kept, victim_trials);

  // The merge job refused, naming the shard, and merged nothing.
  EXPECT_EQ(job_state(merge), "FAILED");
  const std::string merge_log =
      read_file(out / "slurm" / "logs" / fmt::format("merge_{}.out", merge));
  EXPECT_NE(merge_log.find("refusing an incomplete set of 4 shards"), std::string::npos)
      << merge_log;
  EXPECT_NE(merge_log.find(fmt::format("shard {}/4 ({}) is unfinished: {} of {} trials recorded",
                                       victim, (out / "shards" / std::to_string(victim)).string(),
                                       kept, victim_trials)),
            std::string::npos)
      << merge_log;
  EXPECT_FALSE(fs::exists(out / "merged" / "records.jsonl"));

  // Resubmitting that task alone completes the sweep; it runs only the missing trials.
  const std::string again = submit(out, "--tasks " + std::to_string(victim), printed);
  const std::string merge2 = job_id(printed, "merge");
  ASSERT_FALSE(again.empty() || merge2.empty()) << printed;
  ASSERT_TRUE(wait_for_jobs({again, merge2}, 240)) << slurm.logs();
  const std::string task_log =
      read_file(out / "slurm" / "logs" / fmt::format("array_{}_{}.out", again, victim));
  EXPECT_NE(
      task_log.find(fmt::format("{} run now, {} from an earlier run", victim_trials - kept, kept)),
      std::string::npos)
      << task_log;
  EXPECT_EQ(job_state(merge2), "COMPLETED")
      << read_file(out / "slurm" / "logs" / fmt::format("merge_{}.out", merge2));
  EXPECT_TRUE(read_manifest(out / "merged").complete);
  EXPECT_EQ(untimed(read_records(out / "merged")), untimed(expected));
}

// The default dependency (afterok): a task cancelled before it started makes Slurm cancel the
// merge job; `submit.sh --merge` then names the shard that never started, and resubmitting
// the task completes the sweep.
TEST(SlurmCluster, AfterOkMergeIsCancelledWithATaskAndSubmitMergeNamesIt) {
  const fs::path dir = temp_dir("afterok");
  LocalSlurm slurm;
  START_SLURM_OR_SKIP(slurm, dir);
  const fs::path spec = write_spec(dir, "identity, perturbed-oracle");
  const fs::path whole = unsharded_run(dir, spec);
  const fs::path out = dir / "cluster";
  std::string printed;
  ASSERT_EQ(sh(fmt::format("{} slurm sweep {} --out {} --tasks 4 --time 10", q(kCalibench), q(spec),
                           q(out)),
               &printed),
            0)
      << printed;
  // A job holding both CPUs keeps the array pending, so task 4 is cancelled before it starts.
  ASSERT_EQ(
      sh("sbatch --parsable --cpus-per-task=2 --output=/dev/null --wrap='sleep 60'", &printed), 0)
      << printed;
  const std::string blocker = printed.substr(0, printed.find_first_of(";\n"));
  const std::string array = submit(out, "", printed), merge = job_id(printed, "merge");
  ASSERT_FALSE(array.empty() || merge.empty()) << printed;
  EXPECT_NE(printed.find(fmt::format("merge job {} (afterok:{})", merge, array)), std::string::npos)
      << printed;
  ASSERT_EQ(sh(fmt::format("scancel {}_4", array)), 0);
  ASSERT_EQ(sh("scancel " + blocker), 0);
  ASSERT_TRUE(wait_for_jobs({array, merge, blocker}, 180)) << slurm.logs();
  // (A task cancelled while pending leaves no record scontrol shows; without accounting its
  // state is not kept. It never ran: shards/4 does not exist.)
  for (int k = 1; k <= 3; ++k) EXPECT_EQ(task_state(array, k), "COMPLETED");
  EXPECT_EQ(job_state(merge), "CANCELLED");  // DependencyNeverSatisfied, killed
  EXPECT_FALSE(fs::exists(out / "shards" / "4"));

  // submit.sh --merge: the merge job alone, now; it refuses, naming the shard.
  const std::string check = [&] {
    EXPECT_EQ(sh(q(out / "slurm" / "submit.sh") + " --merge", &printed), 0) << printed;
    return job_id(printed, "merge");
  }();
  ASSERT_FALSE(check.empty()) << printed;
  ASSERT_TRUE(wait_for_jobs({check}, 120)) << slurm.logs();
  EXPECT_EQ(job_state(check), "FAILED");
  const std::string log = read_file(out / "slurm" / "logs" / fmt::format("merge_{}.out", check));
  EXPECT_NE(log.find("shards/4 holds no shard (no manifest.json: never started)"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("shard 4/4 is missing"), std::string::npos) << log;

  const std::string again = submit(out, "--tasks 4", printed), merge2 = job_id(printed, "merge");
  ASSERT_FALSE(again.empty() || merge2.empty()) << printed;
  ASSERT_TRUE(wait_for_jobs({again, merge2}, 180)) << slurm.logs();
  EXPECT_EQ(job_state(merge2), "COMPLETED");
  EXPECT_EQ(untimed(read_records(out / "merged")), untimed(read_records(whole)));
}

// Without Slurm: the array script run by hand as each task, then the merge script, give the
// unsharded run's records; the merge script run early names the shards not yet run.
TEST(SlurmScripts, TasksRunByHandThenMergeEqualTheUnshardedRun) {
  const fs::path dir = temp_dir("by-hand");
  const fs::path spec = write_spec(dir, "identity, perturbed-oracle");
  const fs::path whole = unsharded_run(dir, spec);
  const fs::path out = dir / "jobs";
  std::string printed;
  ASSERT_EQ(sh(fmt::format("{} slurm sweep {} --out {} --tasks 3", q(kCalibench), q(spec), q(out)),
               &printed),
            0)
      << printed;
  const fs::path array = out / "slurm" / "array.sbatch", merge = out / "slurm" / "merge.sbatch";
  ASSERT_EQ(sh("SLURM_ARRAY_TASK_ID=2 bash " + q(array), &printed), 0) << printed;
  EXPECT_NE(sh("bash " + q(merge), &printed), 0);
  EXPECT_NE(printed.find("shard 1/3 is missing"), std::string::npos) << printed;
  EXPECT_NE(printed.find("shard 3/3 is missing"), std::string::npos) << printed;
  EXPECT_NE(printed.find("shards/1 holds no shard"), std::string::npos) << printed;
  for (int k : {1, 3})
    ASSERT_EQ(sh(fmt::format("SLURM_ARRAY_TASK_ID={} bash {}", k, q(array)), &printed), 0)
        << printed;
  ASSERT_EQ(sh("bash " + q(merge), &printed), 0) << printed;
  EXPECT_EQ(untimed(read_records(out / "merged")), untimed(read_records(whole)));
  EXPECT_TRUE(fs::exists(out / "merged" / "summary.txt"));
  // Outside Slurm the array script says how it is meant to run.
  EXPECT_NE(sh("bash " + q(array), &printed), 0);
  EXPECT_NE(printed.find("submit it with submit.sh"), std::string::npos) << printed;
}

// SIGTERM (what scancel sends) in the middle of a mutual_info trial: the sweep stops, keeps
// what it recorded, does not record the interrupted trial, and a rerun completes it with the
// unsharded run's records. Needs no Slurm.
TEST(SweepSignal, SigtermKeepsRecordedTrialsAndDropsTheInterruptedOne) {
  const fs::path dir = temp_dir("sigterm");
  const fs::path spec = write_spec(dir, "mutual_info", 2);
  const fs::path whole = unsharded_run(dir, spec);
  const fs::path out = dir / "cut";
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::execl(kCalibench.c_str(), "calibench", "sweep", spec.c_str(), "--out", out.c_str(),
            "--threads", "1", "--quiet", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const fs::path records = out / "records.jsonl";
  const auto t0 = Clock::now();
  std::size_t lines = 0;
  int status = 0;
  bool exited = false;
  while (lines < 1 && !exited && seconds_since(t0) < 300) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    exited = ::waitpid(pid, &status, WNOHANG) == pid;
    if (fs::exists(records)) {
      const std::string text = read_file(records);
      lines = static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
    }
  }
  ASSERT_FALSE(exited) << "the sweep ended before its first record, status " << status;
  ::kill(pid, SIGTERM);
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_GE(lines, 1u) << "the sweep recorded nothing in 300 s";
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << "status " << status;
  const std::vector<TrialRecord> kept = read_records(out);
  EXPECT_LT(kept.size(), read_records(whole).size());
  for (const auto& r : kept) EXPECT_EQ(r.failure_reason.find("cancel"), std::string::npos) << r.key;
  EXPECT_FALSE(read_manifest(out).complete);
  std::string printed;
  ASSERT_EQ(
      sh(fmt::format("{} sweep {} --out {} --threads 2 --quiet", q(kCalibench), q(spec), q(out)),
         &printed),
      0)
      << printed;
  EXPECT_EQ(untimed(read_records(out)), untimed(read_records(whole)));
}

// Every file of a directory tree, relative path -> bytes; manifest.json without the fields that
// say when and where it was written.
std::map<std::string, std::string> tree(const fs::path& root) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), root).string();
    if (rel.rfind("slurm/", 0) == 0) continue;
    std::string bytes = read_file(e.path());
    if (e.path().filename() == "manifest.json") {
      nlohmann::json j = nlohmann::json::parse(bytes);
      for (const char* k : {"started_utc", "finished_utc", "machine"}) j.erase(k);
      bytes = j.dump();
    }
    files[rel] = std::move(bytes);
  }
  return files;
}

// calibench generate --sequences 3 in one run, and in two shards through the written array
// script: the same files (sequence i in NN/ with seed S + i).
TEST(GenerateSet, ShardsWriteWhatOneRunWrites) {
  const fs::path dir = temp_dir("generate");
  std::string printed;
  const std::string opts = "--preset fixture --frames 1 --seed 40 --quiet --threads 2";
  ASSERT_EQ(sh(fmt::format("{} generate {} --sequences 3 --out {}", q(kCalibench), opts,
                           q(dir / "whole")),
               &printed),
            0)
      << printed;
  ASSERT_EQ(sh(fmt::format("{} slurm generate --out {} --sequences 3 --tasks 2 -- --preset "
                           "fixture --frames 1 --seed 40",
                           q(kCalibench), q(dir / "sharded")),
               &printed),
            0)
      << printed;
  for (int k : {2, 1})
    ASSERT_EQ(sh(fmt::format("SLURM_ARRAY_TASK_ID={} bash {}", k,
                             q(dir / "sharded" / "slurm" / "array.sbatch")),
                 &printed),
              0)
        << printed;
  const auto whole = tree(dir / "whole"), sharded = tree(dir / "sharded");
  ASSERT_TRUE(whole.count("00/manifest.json") && whole.count("02/manifest.json"));
  EXPECT_EQ(nlohmann::json::parse(whole.at("01/manifest.json"))["seed"], 41);
  EXPECT_EQ(whole.size(), sharded.size());
  for (const auto& [name, bytes] : whole) {
    ASSERT_TRUE(sharded.count(name)) << name;
    EXPECT_TRUE(sharded.at(name) == bytes) << name << " differs";
  }
  // A rerun of a task finds its sequences done and writes nothing.
  ASSERT_EQ(sh(fmt::format("SLURM_ARRAY_TASK_ID=1 bash {}",
                           q(dir / "sharded" / "slurm" / "array.sbatch")),
               &printed),
            0);
  EXPECT_EQ(tree(dir / "sharded"), sharded);
  EXPECT_NE(sh(fmt::format("{} generate --preset fixture --shard 1/2 --out {}", q(kCalibench),
                           q(dir / "x")),
               &printed),
            0);
  EXPECT_NE(printed.find("needs --sequences"), std::string::npos) << printed;
}

}  // namespace
}  // namespace calibench::validate
