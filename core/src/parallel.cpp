#include "calibench/core/parallel.hpp"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>

namespace calibench {

namespace {

// Nested parallel_for calls get teams of their own (generate's frames, each frame's render
// bands and its LiDAR sweep's OpenMP region): OpenMP runs nested regions on one thread
// unless max-active-levels allows more.
constexpr int kNestedLevels = 3;

void allow_nesting() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (omp_get_max_active_levels() < kNestedLevels) omp_set_max_active_levels(kNestedLevels);
  });
}

}  // namespace

int resolve_threads(int requested) {
  return requested > 0 ? requested : std::max(1, omp_get_max_threads());
}

int parallel_workers(std::size_t count, int threads) {
  const std::size_t n =
      std::min<std::size_t>(static_cast<std::size_t>(resolve_threads(threads)), count);
  return std::max(1, static_cast<int>(n));
}

void parallel_for(std::size_t count, int threads,
                  const std::function<void(std::size_t item, int worker)>& body) {
  if (count == 0) return;
  const int workers = parallel_workers(count, threads);
  if (workers == 1) {
    for (std::size_t i = 0; i < count; ++i) body(i, 0);
    return;
  }
  allow_nesting();
  std::atomic<std::size_t> next{0};
  std::atomic<bool> failed{false};
  std::mutex mutex;
  std::exception_ptr error;
#pragma omp parallel num_threads(workers)
  {
    const int worker = omp_get_thread_num();
    // No exception may leave an OpenMP region: the first is kept and rethrown below.
    try {
      for (std::size_t i = next++; i < count && !failed; i = next++) body(i, worker);
    } catch (...) {
      const std::lock_guard<std::mutex> lock(mutex);
      if (!error) error = std::current_exception();
      failed = true;
    }
  }
  if (error) std::rethrow_exception(error);
}

}  // namespace calibench
