#include "calibench/core/parallel.hpp"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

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

namespace {

// What the workers of one parallel_for share: the next item, whether one failed, and the
// first exception.
struct Team {
  std::atomic<std::size_t> next{0};
  std::atomic<bool> failed{false};
  std::mutex mutex;
  std::exception_ptr error;
};

// One worker's loop. No exception may leave it (an OpenMP region must not throw): the first is
// kept and rethrown by parallel_for.
void work(Team& team, std::size_t count, int worker,
          const std::function<void(std::size_t, int)>& body) {
  try {
    for (std::size_t i = team.next++; i < count && !team.failed; i = team.next++) body(i, worker);
  } catch (...) {
    const std::lock_guard<std::mutex> lock(team.mutex);
    if (!team.error) team.error = std::current_exception();
    team.failed = true;
  }
}

}  // namespace

void parallel_for(std::size_t count, int threads,
                  const std::function<void(std::size_t item, int worker)>& body) {
  if (count == 0) return;
  const int workers = parallel_workers(count, threads);
  if (workers == 1) {
    for (std::size_t i = 0; i < count; ++i) body(i, 0);
    return;
  }
  Team team;
#if defined(__SANITIZE_THREAD__)
  // ThreadSanitizer builds: GCC's libgomp is not instrumented, so TSan does not see an OpenMP
  // team's barriers and reports its joins as races. Plain threads, whose joins it sees, run the
  // same workers (tests/fuzz/README.md, "Sanitizers").
  std::vector<std::thread> pool;
  for (int w = 1; w < workers; ++w) pool.emplace_back([&, w] { work(team, count, w, body); });
  work(team, count, 0, body);
  for (std::thread& t : pool) t.join();
#else
  allow_nesting();
#pragma omp parallel num_threads(workers)
  work(team, count, omp_get_thread_num(), body);
#endif
  if (team.error) std::rethrow_exception(team.error);
}

}  // namespace calibench
