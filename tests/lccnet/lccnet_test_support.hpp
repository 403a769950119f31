#pragma once
// Helpers shared by the LCCNet tests (test_lccnet.cpp) and the reference-weights tests
// (test_reference.cpp): a fresh temporary folder per call and the method registered once.
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <string>

#include "calibench/lccnet/lccnet.hpp"
#include "calibench/methods/method.hpp"

namespace calibench::test_support {

/// An empty folder under the system temp directory, unique per process and call:
/// calibench_<prefix>_<name>_<pid>_<n>.
inline std::filesystem::path temp_dir(const std::string& prefix, const std::string& name) {
  static std::atomic<int> counter{0};
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("calibench_" + prefix + "_" + name + "_" +
                                     std::to_string(::getpid()) + "_" + std::to_string(counter++));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

/// Registers the LCCNet method (and architecture) with the global registries, once.
inline void register_lccnet_once() {
  static const bool done = [] {
    lccnet::register_lccnet_method(methods::MethodRegistry::instance());
    return true;
  }();
  (void)done;
}

}  // namespace calibench::test_support
