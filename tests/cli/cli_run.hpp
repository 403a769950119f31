#pragma once
// Running the built `calibench` from a test: its whole output comes back as text.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <sys/wait.h>

namespace calibench::test {

inline const std::filesystem::path kExe =
    std::filesystem::path(CALIBENCH_BINARY_DIR) / "bin" / "calibench";

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Runs `calibench ARGS` (a shell command line), returns the exit code; `out` receives stdout
/// and stderr, kept in DIR/cli.log.
inline int calibench_cli(const std::string& args, const std::filesystem::path& dir,
                         std::string& out) {
  const std::filesystem::path log = dir / "cli.log";
  const std::string cmd = kExe.string() + " " + args + " > " + log.string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  out = slurp(log);
  return WEXITSTATUS(rc);
}

}  // namespace calibench::test
