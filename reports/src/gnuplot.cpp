#include "calibench/reports/gnuplot.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#include <fmt/format.h>

#include "calibench/core/error.hpp"

extern char** environ;

namespace calibench::reports {

namespace {

struct Outcome {
  int exit_code = -1;  ///< -1: killed by a signal or the timeout
  bool timed_out = false;
  std::string stderr_text;
};

// Runs `argv` in `cwd` with stdin from /dev/null and stdout+stderr into `log`.
Outcome spawn_and_wait(const std::vector<std::string>& argv, const fs::path& cwd,
                       const fs::path& log, double timeout_s) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  // gnuplot resolves relative data and output paths against its working directory.
  const fs::path previous = fs::current_path();
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  fs::current_path(cwd);
  const int rc = posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), environ);
  fs::current_path(previous);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    throw Error(fmt::format("could not start '{}': {} (install Debian's gnuplot-nox)", argv[0],
                            std::strerror(rc)));
  }
  Outcome out;
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::milliseconds(static_cast<long>(timeout_s * 1000));
  int status = 0;
  for (;;) {
    const pid_t done = waitpid(pid, &status, WNOHANG);
    if (done == pid) break;
    if (std::chrono::steady_clock::now() > deadline) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      out.timed_out = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (!out.timed_out && WIFEXITED(status)) out.exit_code = WEXITSTATUS(status);
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  out.stderr_text = ss.str();
  return out;
}

}  // namespace

std::string gnuplot_quote(const std::string& text) {
  std::string out = "'";
  for (char c : text) {
    if (c == '\'')
      out += "''";
    else if (c == '\n')
      out += ' ';
    else
      out += c;
  }
  return out + "'";
}

void run_gnuplot(const fs::path& script, const GnuplotSettings& settings) {
  const fs::path dir = fs::absolute(script).parent_path();
  const fs::path log = fs::absolute(script).replace_extension(".log");
  const Outcome out = spawn_and_wait({settings.executable, fs::absolute(script).string()}, dir, log,
                                     settings.timeout_s);
  if (out.timed_out) {
    throw Error(
        fmt::format("gnuplot timed out after {} s on {}", settings.timeout_s, script.string()));
  }
  if (out.exit_code != 0) {
    throw Error(fmt::format("gnuplot failed (exit {}) on {}: {}", out.exit_code, script.string(),
                            out.stderr_text.substr(0, 2000)));
  }
}

bool gnuplot_available(const GnuplotSettings& settings) {
  char tmpl[] = "/tmp/calibench-gnuplot-XXXXXX";
  if (mkdtemp(tmpl) == nullptr) return false;
  const fs::path dir = tmpl;
  bool ok = false;
  try {
    const Outcome out =
        spawn_and_wait({settings.executable, "-e", "set terminal"}, dir, dir / "probe.log", 30.0);
    ok = out.exit_code == 0 && out.stderr_text.find("pngcairo") != std::string::npos &&
         out.stderr_text.find("svg") != std::string::npos;
  } catch (const Error&) {
    ok = false;
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
  return ok;
}

}  // namespace calibench::reports
