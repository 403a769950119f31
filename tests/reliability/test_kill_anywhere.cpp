// Kill anywhere (issue #23): the built `calibench` (sweep, generate, train) is killed with SIGKILL at random moments
// (fixed seed), 20 times per command, each time resumed. After every kill no file under its
// final name is torn or differs from an uninterrupted run's; after the last resume the outputs
// equal an uninterrupted run's (records apart from timing, generated files byte for byte).
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#if CALIBENCH_HAVE_LEARNING
#include "calibench/lccnet/lccnet.hpp"
#include "calibench/learning/learning.hpp"
#include "calibench/methods/method.hpp"
#endif

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

bool parses(const std::string& text) {
  return !json::parse(text, nullptr, false).is_discarded();
}

const fs::path kExe = fs::path(CALIBENCH_BINARY_DIR) / "bin" / "calibench";
constexpr int kKills = 20;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("calibench-kill-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Runs calibench with `args`; with `kill_after_s` >= 0, SIGKILLs it then (if still running).
// Returns the exit code, or -9 when it was killed.
int run_calibench(const std::vector<std::string>& args, double kill_after_s = -1) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int null = ::open("/dev/null", O_RDWR);
    ::dup2(null, 0);
    ::dup2(null, 1);
    ::dup2(null, 2);
    std::vector<char*> argv{const_cast<char*>(kExe.c_str())};
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(kExe.c_str(), argv.data());
    ::_exit(127);
  }
  int status = 0;
  if (kill_after_s >= 0) {
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(kill_after_s);
    while (std::chrono::steady_clock::now() < deadline) {
      if (::waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    ::kill(pid, SIGKILL);
  }
  ::waitpid(pid, &status, 0);
  if (WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) return -9;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

double timed_run(const std::vector<std::string>& args) {
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(run_calibench(args), 0);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Records by key without their timing fields.
std::map<std::string, json> untimed_records(const fs::path& file, std::string* problem) {
  std::map<std::string, json> out;
  const std::string text = slurp(file);
  if (!text.empty() && text.back() != '\n') *problem = file.string() + ": a torn last line";
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    json j;
    try {
      j = json::parse(line);
    } catch (const json::exception& e) {
      *problem = file.string() + ": a line that is not JSON: " + e.what();
      continue;
    }
    j.erase("seconds");
    for (auto& s : j["stages"]) s.erase("seconds");
    const std::string key = j.value("key", std::string());
    if (!out.emplace(key, j).second) *problem = file.string() + ": key recorded twice: " + key;
  }
  return out;
}

// Every regular file of `dir` under its final name (not an atomic writer's hidden temporary).
std::vector<fs::path> final_files(const fs::path& dir) {
  std::vector<fs::path> out;
  if (!fs::exists(dir)) return out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string name = e.path().filename().string();
    if (!name.empty() && name[0] == '.') continue;
    out.push_back(fs::relative(e.path(), dir));
  }
  return out;
}

json without_times(json manifest) {
  for (const char* k : {"started_utc", "finished_utc", "machine"}) manifest.erase(k);
  return manifest;
}

}  // namespace

TEST(KillAnywhere, SweepResumesToTheUninterruptedRecords) {
  ASSERT_TRUE(fs::exists(kExe)) << kExe;
  const fs::path kitti = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";
  ASSERT_TRUE(fs::exists(kitti)) << "missing the shared KITTI samples " << kitti;
  const fs::path dir = fresh_dir("sweep");
  {
    std::ofstream spec(dir / "spec.yaml");
    spec << "seed: 5\ntrials_per_frame: 15\nranges: [5deg/0.2m, 10deg/0.5m]\n"
            "datasets: [{label: kitti, domain: real, path: "
         << kitti.string()
         << "}]\nmethods:\n  - identity\n  - {name: perturbed-oracle, settings: {rotation_deg: "
            "{distribution: halfnormal, sigma: 0.5}, failure_rate: 0.1}}\n";
  }
  const std::vector<std::string> ref_args{"sweep", (dir / "spec.yaml").string(), "--out",
                                          (dir / "ref").string(), "--quiet"};
  const double t_ref = timed_run(ref_args);
  std::string problem;
  const auto reference = untimed_records(dir / "ref" / "records.jsonl", &problem);
  ASSERT_TRUE(problem.empty()) << problem;
  ASSERT_EQ(reference.size(), 3u * 15u * 2u * 2u);

  std::mt19937 rng(20261220);
  std::uniform_real_distribution<double> when(0.0, 0.9 * t_ref);
  const std::vector<std::string> args{"sweep", (dir / "spec.yaml").string(), "--out",
                                      (dir / "run").string(), "--quiet"};
  int killed = 0;
  for (int k = 0; k < kKills; ++k) {
    const int rc = run_calibench(args, when(rng));
    killed += rc == -9 ? 1 : 0;
    // Nothing torn, nothing recorded twice, nothing that differs from the uninterrupted run.
    const auto partial = untimed_records(dir / "run" / "records.jsonl", &problem);
    ASSERT_TRUE(problem.empty()) << "after kill " << k << ": " << problem;
    for (const auto& [key, record] : partial) {
      ASSERT_TRUE(reference.count(key)) << key;
      EXPECT_EQ(record, reference.at(key)) << "after kill " << k << ": " << key;
    }
    for (const char* f : {"manifest.json", "summary.json"}) {
      if (fs::exists(dir / "run" / f)) {
        EXPECT_TRUE(parses(slurp(dir / "run" / f))) << "after kill " << k << ": " << f;
      }
    }
    // A run the kill came too late for finished the sweep: it must be the reference; then
    // start again from nothing, so that the next kill lands in a run again.
    if (rc == 0) {
      EXPECT_EQ(partial, reference) << "after run " << k;
      fs::remove_all(dir / "run");
    }
  }
  EXPECT_GE(killed, kKills / 4) << "runs must really be killed mid-way (see the train test)";
  ASSERT_EQ(run_calibench(args), 0);
  const auto final_records = untimed_records(dir / "run" / "records.jsonl", &problem);
  ASSERT_TRUE(problem.empty()) << problem;
  EXPECT_EQ(final_records, reference);
  EXPECT_TRUE(json::parse(slurp(dir / "run" / "manifest.json"))["complete"].get<bool>());
  fs::remove_all(dir);
}

TEST(KillAnywhere, GenerateResumesToTheSameBytes) {
  ASSERT_TRUE(fs::exists(kExe)) << kExe;
  const fs::path dir = fresh_dir("generate");
  const auto args_for = [&](const fs::path& out, bool resume) {
    std::vector<std::string> a{"generate", "--preset", "fixture", "--frames", "150",
                               "--seed",   "3",        "--out",   out.string(), "--quiet"};
    if (resume) a.push_back("--resume");
    return a;
  };
  const double t_ref = timed_run(args_for(dir / "ref", false));
  const std::vector<fs::path> ref_files = final_files(dir / "ref");
  ASSERT_GT(ref_files.size(), 150u * 5u);
  std::map<fs::path, std::string> ref_bytes;
  for (const fs::path& f : ref_files) ref_bytes[f] = slurp(dir / "ref" / f);

  std::mt19937 rng(7);
  std::uniform_real_distribution<double> when(0.0, 0.9 * t_ref);
  int killed = 0;
  for (int k = 0; k < kKills; ++k) {
    const int rc = run_calibench(args_for(dir / "run", true), when(rng));
    killed += rc == -9 ? 1 : 0;
    const std::vector<fs::path> now = final_files(dir / "run");
    if (rc == 0) {
      // Finished before the kill: complete, then start again from nothing.
      EXPECT_EQ(now.size(), ref_files.size()) << "after run " << k;
    }
    for (const fs::path& f : now) {
      ASSERT_TRUE(ref_bytes.count(f)) << "after kill " << k << ": unexpected file " << f;
      if (f == "manifest.json") {
        EXPECT_TRUE(parses(slurp(dir / "run" / f))) << "after kill " << k << ": " << f;
        continue;
      }
      // A file under its final name is complete: byte for byte the uninterrupted run's.
      ASSERT_EQ(slurp(dir / "run" / f), ref_bytes[f]) << "after kill " << k << ": " << f;
    }
    if (rc == 0) fs::remove_all(dir / "run");
  }
  EXPECT_GE(killed, kKills / 4) << "runs must really be killed mid-way (see the train test)";
  ASSERT_EQ(run_calibench(args_for(dir / "run", true)), 0);
  const std::vector<fs::path> run_files = final_files(dir / "run");
  EXPECT_EQ(std::set<fs::path>(run_files.begin(), run_files.end()),
            std::set<fs::path>(ref_files.begin(), ref_files.end()));
  for (const fs::path& f : ref_files) {
    if (f == "manifest.json") {
      EXPECT_EQ(without_times(json::parse(slurp(dir / "run" / f))),
                without_times(json::parse(ref_bytes[f])));
      continue;
    }
    EXPECT_EQ(slurp(dir / "run" / f), ref_bytes[f]) << f;
  }
  fs::remove_all(dir);
}

#if CALIBENCH_HAVE_LEARNING
TEST(KillAnywhere, TrainResumesToTheSameWeights) {
  ASSERT_TRUE(fs::exists(kExe)) << kExe;
  calibench::lccnet::register_lccnet_method(calibench::methods::MethodRegistry::instance());
  const fs::path dir = fresh_dir("train");
  ASSERT_EQ(run_calibench({"generate", "--preset", "fixture", "--seed", "3", "--quiet", "--out",
                           (dir / "data").string()}),
            0);
  const auto args_for = [&](const fs::path& out) {
    return std::vector<std::string>{
        "train",   "--method", "lccnet",  "--preset",    "tiny",   "--data",
        (dir / "data").string(), "--val", (dir / "data").string(), "--range", "10,0.5",
        "--epochs", "12",       "--batch", "2",          "--threads", "1", "--workers", "1",
        "--seed",  "4",         "--quiet", "--resume",   "--out",  out.string()};
  };
  const double t_ref = timed_run(args_for(dir / "ref.pt"));
  const auto weights = [](const fs::path& file) {
    const auto net = calibench::learning::load_network(file, torch::Device(torch::kCPU), "lccnet");
    std::vector<std::pair<std::string, torch::Tensor>> out;
    for (const auto& p : net.net->named_parameters()) out.emplace_back(p.key(), p.value().clone());
    for (const auto& b : net.net->named_buffers()) out.emplace_back(b.key(), b.value().clone());
    return std::make_pair(net.meta.epochs_done, out);
  };
  const auto reference = weights(dir / "ref.pt");
  ASSERT_EQ(reference.first, 12);

  std::mt19937 rng(11);
  // A resumed run has fewer epochs left than the reference, so kill times are drawn within 0.9
  // of its time, and a quarter of the runs must really be killed (on a busy CI machine more of
  // the resumed runs finish first: 9 of 20 were killed there with 1.1 and a half required).
  std::uniform_real_distribution<double> when(0.0, 0.9 * t_ref);
  int killed = 0;
  for (int k = 0; k < kKills; ++k) {
    const int rc = run_calibench(args_for(dir / "run.pt"), when(rng));
    killed += rc == -9 ? 1 : 0;
    // A checkpoint under its final name always loads (it was written whole).
    if (fs::exists(dir / "run.pt")) {
      EXPECT_NO_THROW(weights(dir / "run.pt")) << "after kill " << k;
    }
    if (rc == 0) {
      EXPECT_EQ(weights(dir / "run.pt").first, 12) << "after run " << k;
      for (const char* ext : {".pt", ".pt.json", ".pt.optim", ".pt.csv"})
        fs::remove(dir / (std::string("run") + ext));
    }
  }
  EXPECT_GE(killed, kKills / 4) << "runs must really be killed mid-way";
  ASSERT_EQ(run_calibench(args_for(dir / "run.pt")), 0);
  const auto resumed = weights(dir / "run.pt");
  EXPECT_EQ(resumed.first, reference.first);
  ASSERT_EQ(resumed.second.size(), reference.second.size());
  for (std::size_t i = 0; i < reference.second.size(); ++i) {
    EXPECT_EQ(resumed.second[i].first, reference.second[i].first);
    const double diff = (resumed.second[i].second.to(torch::kDouble) -
                         reference.second[i].second.to(torch::kDouble))
                            .abs()
                            .max()
                            .item<double>();
    EXPECT_LE(diff, 1e-7) << reference.second[i].first;
  }
  fs::remove_all(dir);
}
#endif
