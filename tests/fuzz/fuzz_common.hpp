#pragma once
// Shared by the fuzz harnesses. Each harness hands its input to one of calibench's readers
// and must end in a result or calibench's own error types (calibench::Error and its
// DataError / ConfigError): anything else escaping, a crash, a hang or a sanitizer report is a
// finding. Built with clang's libFuzzer (-DCALIBENCH_FUZZ=ON) they fuzz; otherwise
// replay_main.cpp turns each into a test that replays its corpus (ctest label `fuzz`).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "calibench/core/error.hpp"

namespace calibench::fuzz {

// A per-process scratch file for readers that take a path.
inline std::filesystem::path scratch(const std::string& name) {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path d = std::filesystem::temp_directory_path() /
                                    ("calibench-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    std::atexit([] {  // leave nothing behind in the temporary folder
      std::error_code ec;
      std::filesystem::remove_all(std::filesystem::temp_directory_path() /
                                      ("calibench-fuzz-" + std::to_string(::getpid())),
                                  ec);
    });
    return d;
  }();
  return dir / name;
}

inline std::filesystem::path write_scratch(const std::string& name, const std::uint8_t* data,
                                           std::size_t size) {
  const std::filesystem::path p = scratch(name);
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return p;
}

// Runs `body`; calibench's errors are the expected outcome of bad input, anything else aborts.
template <typename Body>
void expect_result_or_calibench_error(Body&& body) {
  // CALIBENCH_FUZZ_VERBOSE=1 prints each input's outcome (to see which seeds get through).
  static const bool verbose = std::getenv("CALIBENCH_FUZZ_VERBOSE") != nullptr;
  try {
    body();
    if (verbose) std::fprintf(stderr, "fuzz: result\n");
  } catch (const calibench::Error& e) {
    if (verbose) std::fprintf(stderr, "fuzz: calibench error: %s\n", e.what());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz: an exception that is not calibench's own: %s\n", e.what());
    std::abort();
  }
}

}  // namespace calibench::fuzz
