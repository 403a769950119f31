// The external method's overhead per trial, protocol only: a Python worker
// (calibench.worker.serve) whose method returns T_init, on a real KITTI frame (1242x375
// image, 120k points), against the in-process `identity` method measured in the same run on
// the same frame and threads (the baseline).
//
// Each iteration (the Time column: one batch) runs 200 trials on 2 threads (as `calibench sweep
// --threads 2` does), each thread with its own method instance, sharing one pool of `workers`
// worker processes. The pool is started and the frame's files written before timing (once per
// sweep, not per trial). Counters:
//   per_trial_ms         wall time of one trial as a thread sees it (send, worker, reply, checks)
//   identity_per_trial_ms the same for the in-process identity method
//   overhead_ms          per_trial_ms - identity_per_trial_ms (issue #21's target: <= 5 ms at
//                        2 workers)
//   trials_per_s         trials completed per second over both threads
//   vs_identity          per_trial_ms / identity_per_trial_ms
#include <benchmark/benchmark.h>

#include <chrono>
#include <thread>

#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/external/external.hpp"
#include "calibench/methods/builtin.hpp"
#include "calibench/methods/method.hpp"

namespace {

using namespace calibench;

constexpr int kThreads = 2;
constexpr int kTrials = 200;

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

const Frame& kitti_frame() {
  static const Frame frame =
      open_dataset(std::string(CALIBENCH_SHARED_DATA) + "/kitti-object")->load(0);
  return frame;
}

// Seconds per trial as each thread sees it, `kTrials` trials over kThreads threads.
double per_trial_s(std::vector<std::unique_ptr<methods::Method>>& instances) {
  const Frame& frame = kitti_frame();
  const DecalibrationSampler sampler(DecalibRange::from_deg_m(2, 0.1),
                                     DecalibProtocol::kUniformPerAxis, 1);
  std::vector<std::thread> threads;
  std::atomic<int> failures{0};
  const double t0 = now_s();
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&, t] {
      for (int k = t; k < kTrials; k += kThreads) {
        methods::Context ctx;
        ctx.seed = static_cast<std::uint64_t>(k);
        const SE3 T_init = sampler.perturb(frame.T_cam_lidar, static_cast<std::uint64_t>(k));
        const auto est =
            methods::run_method(*instances[static_cast<std::size_t>(t)], frame, T_init, ctx);
        if (!est.ok || !est.T_est.isApprox(T_init, 1e-12)) ++failures;
      }
    });
  for (auto& th : threads) th.join();
  if (failures > 0) return -1.0;  // a protocol-only trial failed or changed T_init
  return (now_s() - t0) / (static_cast<double>(kTrials) / kThreads);
}

void BM_ExternalProtocolOverhead(benchmark::State& state) {
  methods::register_builtin_methods();
  const int workers = static_cast<int>(state.range(0));
  YAML::Node config;
  config["command"].push_back(CALIBENCH_PYTHON);
  config["command"].push_back(std::string(CALIBENCH_SOURCE_DIR) +
                              "/bench/external_identity_worker.py");
  config["workers"] = workers;
  std::vector<std::unique_ptr<methods::Method>> external, identity;
  for (int t = 0; t < kThreads; ++t) {
    external.push_back(methods::MethodRegistry::instance().create("external", config));
    identity.push_back(methods::MethodRegistry::instance().create("identity"));
  }
  // Start the workers, write the frame's files, warm the caches.
  if (per_trial_s(external) < 0 || per_trial_s(identity) < 0) {
    state.SkipWithError("a protocol-only trial failed (see the worker's stderr above)");
    return;
  }
  double ext = 0, base = 0;
  for (auto _ : state) {
    const double e = per_trial_s(external);
    const double b = per_trial_s(identity);
    if (e < 0 || b < 0) {
      state.SkipWithError("a protocol-only trial failed");
      break;
    }
    state.SetIterationTime(e * (static_cast<double>(kTrials) / kThreads));  // the batch's wall time
    ext += e;
    base += b;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["per_trial_ms"] = ext / n * 1e3;
  state.counters["identity_per_trial_ms"] = base / n * 1e3;
  state.counters["overhead_ms"] = (ext - base) / n * 1e3;
  state.counters["trials_per_s"] = kThreads / (ext / n);
  state.counters["vs_identity"] = ext / base;
  state.counters["workers"] = workers;
}

}  // namespace

BENCHMARK(BM_ExternalProtocolOverhead)
    ->ArgName("workers")
    ->Arg(1)
    ->Arg(2)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);

BENCHMARK_MAIN();
