// calibench: synthetic ground truth and honest validation for LiDAR-camera calibration.
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <memory>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/version.hpp"
#include "command.hpp"

namespace calibench::cli {

std::vector<Command>& commands() {
  static std::vector<Command> all;
  return all;
}

std::string find_shared_data(const std::string& relative) {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("CALIBENCH_SHARED")) {
    const fs::path p = fs::path(env) / relative;
    if (fs::exists(p)) return p.string();
  }
  // Walk up from the working directory and from the executable's directory.
  std::vector<fs::path> starts{fs::current_path()};
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) starts.push_back(exe.parent_path());
  for (fs::path dir : starts) {
    for (int depth = 0; depth < 6 && !dir.empty(); ++depth) {
      const fs::path p = dir / "shared" / relative;
      if (fs::exists(p)) return p.string();
      const fs::path q = dir / ".." / "shared" / relative;
      if (fs::exists(q)) return fs::weakly_canonical(q).string();
      if (dir == dir.parent_path()) break;
      dir = dir.parent_path();
    }
  }
  return {};
}

}  // namespace calibench::cli

int main(int argc, char** argv) {
  using namespace calibench;
  CLI::App app{
      "calibench: synthetic ground truth and honest validation for LiDAR-camera calibration"};
  app.set_version_flag("--version", version());
  app.require_subcommand(1);
  std::function<int()> run;
  for (const cli::Command& command : cli::commands()) {
    CLI::App* sub = app.add_subcommand(command.name, command.description);
    auto body = command.setup(*sub);
    sub->callback([&run, body] { run = body; });
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    return run ? run() : 0;
  } catch (const calibench::Error& e) {
    std::fprintf(stderr, "calibench: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "calibench: unexpected error: %s\n", e.what());
    return 2;
  }
}
