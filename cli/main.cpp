// calibench: synthetic ground truth and honest validation for LiDAR-camera calibration.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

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

namespace {

// Levenshtein distance, for suggesting the subcommand a user meant.
std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

}  // namespace

// A first argument that is neither an option nor a subcommand: name it, suggest the nearest
// subcommand, and fail (also when --help follows, which CLI11 would otherwise answer with the
// main help and exit 0).
int unknown_subcommand(const std::string& word) {
  std::string nearest;
  std::size_t best = std::string::npos;
  std::string all;
  for (const Command& c : commands()) {
    const std::size_t d = edit_distance(word, c.name);
    if (d < best) {
      best = d;
      nearest = c.name;
    }
    all += (all.empty() ? "" : ", ") + c.name;
  }
  std::fprintf(stderr, "calibench: error: unknown command '%s'", word.c_str());
  if (!nearest.empty() && best <= std::max<std::size_t>(2, word.size() / 3))
    std::fprintf(stderr, "; did you mean '%s'?", nearest.c_str());
  std::fprintf(stderr, "\ncommands: %s (calibench --help lists them with what they do)\n",
               all.c_str());
  return 2;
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
  if (argc > 1 && argv[1][0] != '-') {
    const std::string word = argv[1];
    bool known = false;
    for (const cli::Command& command : cli::commands()) known |= command.name == word;
    if (!known) return cli::unknown_subcommand(word);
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
  } catch (const std::filesystem::filesystem_error& e) {
    // A folder that cannot be created or written (read-only, full, removed): name the path.
    std::fprintf(stderr, "calibench: error: %s: %s\n",
                 e.path1().empty() ? "file system" : e.path1().c_str(), e.code().message().c_str());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "calibench: unexpected error: %s\n", e.what());
    return 2;
  }
}
