#include "calibench/core/version.hpp"

#include <ctime>
#include <thread>

#include <fmt/format.h>
#include <unistd.h>

#ifndef CALIBENCH_VERSION_STRING
#define CALIBENCH_VERSION_STRING "unknown"
#endif

namespace calibench {

std::string version() {
  return CALIBENCH_VERSION_STRING;
}

std::string machine_description() {
  char host[256] = {0};
  ::gethostname(host, sizeof(host) - 1);
  return fmt::format("host={} cores={} compiler={}", host, std::thread::hardware_concurrency(),
#if defined(__clang__)
                     "clang " __clang_version__
#elif defined(__GNUC__)
                     "gcc " __VERSION__
#else
                     "unknown"
#endif
  );
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace calibench
