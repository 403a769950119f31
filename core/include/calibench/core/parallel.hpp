#pragma once
/// calibench's one parallel-for. Every loop whose iterations run on several threads goes
/// through parallel_for (render's bands, rows and frames), or, where a team shares more than
/// one loop, through an OpenMP region of its own (raycast's LiDAR sweep: three work-sharing
/// loops and reductions in one team). Both are OpenMP, so the thread counts, OMP_NUM_THREADS
/// and nesting mean the same everywhere.
#include <cstddef>
#include <functional>

namespace calibench {

/// The thread count to use for a `requested` count: itself when > 0, else OpenMP's default
/// (OMP_NUM_THREADS, else all cores). Always >= 1.
int resolve_threads(int requested);

/// The workers parallel_for(count, threads, ...) runs on: min(resolve_threads(threads), count),
/// at least 1. Per-worker state sized with this is indexed by parallel_for's `worker`.
int parallel_workers(std::size_t count, int threads);

/// Calls body(item, worker) once for every item in [0, count), on parallel_workers(count,
/// threads) workers; worker is in [0, that count) and one worker runs one item at a time.
/// Items are handed out in increasing order to whichever worker is free (dynamic schedule),
/// so results must not depend on which worker runs an item. The calling thread is worker 0.
/// If a call of body throws, the items not yet started are skipped and the first exception
/// is rethrown once every worker has stopped. A call inside another parallel_for runs its
/// workers as a nested team (up to three levels deep), so frames x rows both parallelise.
void parallel_for(std::size_t count, int threads,
                  const std::function<void(std::size_t item, int worker)>& body);

}  // namespace calibench
