// The `calibench` command line itself, through the built binary: mistyped subcommands and
// progress output off a terminal.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace fs = std::filesystem;

namespace {

const fs::path kExe = fs::path(CALIBENCH_BINARY_DIR) / "bin" / "calibench";

struct CmdResult {
  int rc = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

CmdResult run(const std::string& args) {
  const fs::path dir = fs::temp_directory_path() / ("calibench-test-cli-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string cmd = kExe.string() + " " + args + " > " + (dir / "out").string() + " 2> " +
                          (dir / "err").string() + " < /dev/null";
  CmdResult r;
  const int status = std::system(cmd.c_str());
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(dir / "out");
  r.err = slurp(dir / "err");
  return r;
}

}  // namespace

TEST(Cli, AMistypedSubcommandIsNamedWithTheNearestSuggested) {
  ASSERT_TRUE(fs::exists(kExe)) << kExe;
  const CmdResult r = run("sweeps x");
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("unknown command 'sweeps'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("did you mean 'sweep'?"), std::string::npos) << r.err;
  // With --help as well: still an error, not the main help and exit 0.
  const CmdResult h = run("sweeps --help");
  EXPECT_EQ(h.rc, 2);
  EXPECT_NE(h.err.find("did you mean 'sweep'?"), std::string::npos) << h.err;
  // A word far from every command gets no guess, only the list.
  const CmdResult far = run("xyzzyplugh");
  EXPECT_EQ(far.rc, 2);
  EXPECT_EQ(far.err.find("did you mean"), std::string::npos) << far.err;
  EXPECT_NE(far.err.find("summarize"), std::string::npos) << far.err;
  // Known commands and options are unaffected.
  EXPECT_EQ(run("summarize --help").rc, 0);
  EXPECT_EQ(run("--version").rc, 0);
}

TEST(Cli, ProgressOffATerminalIsOneLinePerTenPercent) {
  const fs::path kitti = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";
  ASSERT_TRUE(fs::exists(kitti)) << "missing the shared KITTI frames: " << kitti;
  const fs::path dir =
      fs::temp_directory_path() / ("calibench-test-cli-progress-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  {
    std::ofstream spec(dir / "spec.yaml");
    spec << "seed: 1\ntrials_per_frame: 100\nranges: [5deg/0.2m]\n"
            "datasets: [{label: kitti, domain: real, path: "
         << kitti.string() << "}]\nmethods: [identity]\n";
  }
  const CmdResult r = run("sweep " + (dir / "spec.yaml").string() + " --out " + (dir / "out").string());
  ASSERT_EQ(r.rc, 0) << r.err;
  std::size_t lines = 0;
  std::istringstream in(r.err);
  for (std::string line; std::getline(in, line);) lines += line.rfind("sweep [", 0) == 0 ? 1 : 0;
  // 300 trials: the 'resuming' line, then one per 10% (and a heartbeat per 30 s at most).
  EXPECT_GE(lines, 10u) << r.err;
  EXPECT_LE(lines, 13u) << r.err;
  fs::remove_all(dir);
}
