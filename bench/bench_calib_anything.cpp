// Calib-Anything: seconds per calibration with the paper's search schedule at a 10 deg / 0.5 m
// decalibration, on the analytic test scene (ground-truth masks) and on the real KITTI object
// frame 000001 (built-in segmenter), against the direct, unoptimised evaluation of the same
// score over the same candidate poses, in the same run.
//
// The direct evaluation builds each mask's point lists and sums its N x N normal Gram matrix
// as the public code does (O(N^2) per mask), one pose at a time per thread. It is slow enough
// that by default it runs on every CALIBENCH_CA_BASELINE_STRIDE-th candidate pose (default 25)
// plus every stage's best pose, and its time is scaled to all candidates; set the stride to 1
// for the complete baseline. Scores of the fast and direct evaluation are compared on every
// pose the baseline evaluates (counter max_score_diff) and the best-pose scores must agree.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <mutex>

#include <sys/resource.h>

#include "calibench/calib_anything/calib_anything.hpp"
#include "calibench/calib_anything/test_scene.hpp"
#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"

namespace ca = calibench::calib_anything;
using calibench::Frame;
using calibench::SE3;

namespace {

constexpr double kDeg = M_PI / 180.0;

// Process CPU time over all threads: on a shared machine wall time depends on the load,
// CPU time much less.
double cpu_s() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

int env_int(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v != nullptr ? std::max(1, std::atoi(v)) : fallback;
}

void run(benchmark::State& state, const Frame& frame, ca::MaskSource masks) {
  ca::CalibAnythingSettings s;
  s.masks = masks;
  s.search.threads = static_cast<int>(state.range(0));
  const calibench::DecalibrationSampler sampler(calibench::DecalibRange::from_deg_m(10, 0.5),
                                                calibench::DecalibProtocol::kUniformPerAxis, 1);
  const SE3 T_init = sampler.perturb(frame.T_cam_lidar, 0);
  const double rot = 10 * kDeg, trans = 0.5;
  const int stride = env_int("CALIBENCH_CA_BASELINE_STRIDE", 25);
  for (auto _ : state) {
    const double t0 = now_s();
    const auto provider = ca::make_mask_provider(s);
    ca::Problem problem = ca::prepare_problem({&frame}, T_init, rot, trans, s, *provider);
    if (!problem.failure.empty()) {
      state.SkipWithError(problem.failure.c_str());
      return;
    }
    const double t_prepare = now_s() - t0;
    const ca::Scorer scorer(std::move(problem.frames), s.score, s.search.threads);
    std::vector<SE3> candidates;
    std::mutex mutex;
    const ca::BatchEvaluator fast = [&](const std::vector<SE3>& poses, int st) {
      {
        std::lock_guard<std::mutex> lock(mutex);
        candidates.insert(candidates.end(), poses.begin(), poses.end());
      }
      return scorer.evaluate_batch(poses, false, st);
    };
    const double t1 = now_s(), c1 = cpu_s();
    const ca::SearchResult result =
        ca::search_extrinsic(T_init, rot, trans, s.search, 7, fast, nullptr);
    const double t_search = now_s() - t1, c_search = cpu_s() - c1;

    // Baseline: the direct evaluation over (a stride of) the same candidate poses.
    std::vector<SE3> sample;
    for (std::size_t k = 0; k < candidates.size(); k += stride) sample.push_back(candidates[k]);
    for (const auto& st : result.stages) sample.push_back(st.T_best);
    const double t2 = now_s(), c2 = cpu_s();
    const std::vector<ca::Score> direct = scorer.evaluate_batch(sample, true);
    const double t_direct_sample = now_s() - t2, c_direct_sample = cpu_s() - c2;
    const std::vector<ca::Score> again = scorer.evaluate_batch(sample, false);
    double max_diff = 0.0;
    int validity_mismatch = 0;
    for (std::size_t k = 0; k < sample.size(); ++k) {
      if (direct[k].valid != again[k].valid) ++validity_mismatch;
      if (direct[k].valid && again[k].valid)
        max_diff = std::max(max_diff, std::abs(direct[k].value - again[k].value));
    }
    const double best_direct = direct.back().value;
    const double t_direct = t_direct_sample * static_cast<double>(candidates.size()) /
                            static_cast<double>(sample.size());
    const SE3& T_gt = frame.T_cam_lidar;
    state.SetIterationTime(t_prepare + t_search);
    state.counters["seconds"] = t_prepare + t_search;
    state.counters["prepare_s"] = t_prepare;
    state.counters["search_s"] = t_search;
    state.counters["poses"] = static_cast<double>(candidates.size());
    state.counters["baseline_poses"] = static_cast<double>(sample.size());
    state.counters["baseline_search_s"] = t_direct;
    state.counters["speedup"] = t_direct / t_search;
    const double scale =
        static_cast<double>(candidates.size()) / static_cast<double>(sample.size());
    state.counters["search_cpu_s"] = c_search;
    state.counters["baseline_search_cpu_s"] = c_direct_sample * scale;
    state.counters["speedup_cpu"] = c_direct_sample * scale / c_search;
    state.counters["best_score"] = result.best.value;
    state.counters["best_score_direct"] = best_direct;
    state.counters["max_score_diff"] = max_diff;
    state.counters["validity_mismatch"] = validity_mismatch;
    state.counters["rot_err_deg"] =
        calibench::rotation_distance(result.T_best.linear(), T_gt.linear()) / kDeg;
    state.counters["trans_err_cm"] =
        (result.T_best.translation() - T_gt.translation()).norm() * 100;
    state.counters["points"] = static_cast<double>(problem.points);
    state.counters["masks"] = static_cast<double>(problem.masks);
  }
}

void BM_CalibAnythingSynthetic(benchmark::State& state) {
  static const Frame frame = ca::make_test_frame();
  run(state, frame, ca::MaskSource::kGroundTruth);
}

void BM_CalibAnythingKitti000001(benchmark::State& state) {
  static std::unique_ptr<Frame> frame;
  if (!frame) {
    try {
      const auto dataset =
          calibench::open_dataset(std::string(CALIBENCH_SHARED_DATA) + "/kitti-object");
      for (std::size_t k = 0; k < dataset->size(); ++k)
        if (dataset->frame_id(k) == "000001") frame = std::make_unique<Frame>(dataset->load(k));
    } catch (const std::exception& e) {
      state.SkipWithError(e.what());
      return;
    }
  }
  if (!frame) {
    state.SkipWithError("kitti-object/000001 not found");
    return;
  }
  run(state, *frame, ca::MaskSource::kBuiltin);
}

}  // namespace

BENCHMARK(BM_CalibAnythingSynthetic)
    ->Arg(2)
    ->Iterations(1)
    ->UseManualTime()
    ->Unit(benchmark::kSecond);
BENCHMARK(BM_CalibAnythingKitti000001)
    ->Arg(2)
    ->Iterations(1)
    ->UseManualTime()
    ->Unit(benchmark::kSecond);
BENCHMARK_MAIN();
