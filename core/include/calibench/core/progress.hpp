#pragma once
// Long work reports progress through a callback; the CLI turns it into a progress bar.
#include <chrono>
#include <cstddef>
#include <functional>
#include <string>

namespace calibench {

/// done of total units finished; `what` is a short status such as "frame 12".
using ProgressCallback =
    std::function<void(std::size_t done, std::size_t total, const std::string& what)>;

/// A terminal progress bar with rate and ETA, written to stderr (for the CLI only).
class ProgressBar {
 public:
  explicit ProgressBar(std::string label, bool enabled = true);
  void update(std::size_t done, std::size_t total, const std::string& what = {});
  void finish();
  ProgressCallback callback();

 private:
  std::string label_;
  bool enabled_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_{};
};

}  // namespace calibench
