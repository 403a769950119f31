#include "calibench/core/progress.hpp"

#include <cstdio>

#include <fmt/format.h>
#include <unistd.h>

namespace calibench {

ProgressBar::ProgressBar(std::string label, bool enabled)
    : label_(std::move(label)), enabled_(enabled), start_(std::chrono::steady_clock::now()) {}

void ProgressBar::update(std::size_t done, std::size_t total, const std::string& what) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  const bool last = done >= total;
  const bool tty = ::isatty(::fileno(stderr)) != 0;
  const double frac = total == 0 ? 1.0 : static_cast<double>(done) / static_cast<double>(total);
  if (tty) {
    // Redraw at most five times a second.
    if (!last && now - last_draw_ < std::chrono::milliseconds(200)) return;
  } else {
    // Not a terminal (CI logs, pipes): a line when `done` crosses a 10% step, and a heartbeat
    // line at least every 30 s, so a log stays short but never looks stuck.
    const auto step = [total](std::size_t d) { return total == 0 ? 0 : d * 10 / total; };
    const bool crossed = done == 0 || step(done) != step(done - 1);
    if (!last && !crossed && now - last_draw_ < std::chrono::seconds(30)) return;
  }
  last_draw_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double eta = done == 0 ? 0.0 : elapsed * (1.0 - frac) / frac;
  constexpr int kWidth = 28;
  const int filled = static_cast<int>(frac * kWidth);
  const std::string bar = std::string(filled, '#') + std::string(kWidth - filled, '-');
  const std::string line = fmt::format("{} [{}] {}/{} {:5.1f}% {:.0f}s elapsed, ETA {:.0f}s {}",
                                       label_, bar, done, total, 100.0 * frac, elapsed, eta, what);
  if (tty) {
    std::fprintf(stderr, "\r\033[K%s", line.c_str());
  } else {
    std::fprintf(stderr, "%s\n", line.c_str());
  }
  std::fflush(stderr);
}

void ProgressBar::finish() {
  if (enabled_ && ::isatty(::fileno(stderr)) != 0) std::fprintf(stderr, "\n");
}

ProgressCallback ProgressBar::callback() {
  return [this](std::size_t done, std::size_t total, const std::string& what) {
    update(done, total, what);
  };
}

}  // namespace calibench
