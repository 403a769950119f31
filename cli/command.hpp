#pragma once
// The calibench CLI is thin: each subcommand lives in its own cmd_*.cpp file, declares its
// options on a CLI11 subcommand, validates option combinations up front, then calls library
// code. Subcommands register themselves with CALIBENCH_COMMAND; main() parses and dispatches.
#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace calibench::cli {

struct Command {
  std::string name;
  std::string description;
  /// Adds options to `sub` and returns the function that runs the command (exit code).
  std::function<std::function<int()>(CLI::App& sub)> setup;
};

std::vector<Command>& commands();

struct CommandRegistrar {
  explicit CommandRegistrar(Command command) { commands().push_back(std::move(command)); }
};

/// Path of the shared KITTI sample data, if found beside the repository (../shared/data).
std::string find_shared_data(const std::string& relative);

}  // namespace calibench::cli

#define CALIBENCH_CAT_(a, b) a##b
#define CALIBENCH_CAT(a, b) CALIBENCH_CAT_(a, b)
#define CALIBENCH_COMMAND(NAME, DESCRIPTION, SETUP)              \
  static const ::calibench::cli::CommandRegistrar CALIBENCH_CAT( \
      calibench_cmd_, __LINE__)({NAME, DESCRIPTION, SETUP})
