// Calib-Anything: seconds per calibration with the paper's search schedule at a 10 deg / 0.5 m
// decalibration, on the analytic test scene (ground-truth masks) and on the real KITTI object
// frame 000001 (built-in segmenter), against the direct, unoptimised evaluation of the same
// score over the same candidate poses, in the same run. BM_CalibAnythingKittiFrame: one whole
// calibration per KITTI object frame with the default settings (the 10 s per frame target) and
// the paper's profile in the same run.
//
// The direct evaluation builds each mask's point lists and sums its N x N normal Gram matrix
// as the public code does (O(N^2) per mask), one pose at a time per thread. The baseline
// evaluates it over the SAME candidate poses the fast search scored: every one of them by
// default, in the order the search produced them. CALIBENCH_CA_BASELINE_STRIDE=k (> 1) takes
// every k-th candidate instead, and then both sides are timed on exactly that subset (the fast
// evaluator re-scores the subset); nothing is scaled. Scores of the two evaluators are
// compared on every pose of the baseline set (max_score_diff, validity_mismatch), and the
// best pose of the set must be the same pose with the same score under both (best_same_pose).
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <mutex>

#include <sys/resource.h>

#include "calibench/calib_anything/calib_anything.hpp"
#include "calib_anything/test_scene.hpp"  // tests/: the analytic scene fixture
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
  ca::CalibAnythingSettings s = ca::paper_settings();  // the paper's score and schedule
  s.masks = masks;
  s.search.threads = static_cast<int>(state.range(0));
  const calibench::DecalibrationSampler sampler(calibench::DecalibRange::from_deg_m(10, 0.5),
                                                calibench::DecalibProtocol::kUniformPerAxis, 1);
  const SE3 T_init = sampler.perturb(frame.T_cam_lidar, 0);
  const double rot = 10 * kDeg, trans = 0.5;
  const int stride = env_int("CALIBENCH_CA_BASELINE_STRIDE", 1);
  for (auto _ : state) {
    const double t0 = now_s(), c0 = cpu_s();
    const auto provider = ca::make_mask_provider(s);
    ca::Problem problem = ca::prepare_problem({&frame}, T_init, rot, trans, s, *provider);
    if (!problem.failure.empty()) {
      state.SkipWithError(problem.failure.c_str());
      return;
    }
    const double t_prepare = now_s() - t0, c_prepare = cpu_s() - c0;
    const ca::Scorer scorer(std::move(problem.frames), s.score, s.search.threads);
    std::vector<SE3> candidates;
    std::vector<ca::Score> fast_scores;
    std::mutex mutex;
    const ca::BatchEvaluator fast = [&](const std::vector<SE3>& poses, int st) {
      std::vector<ca::Score> scores = scorer.evaluate_batch(poses, false, st);
      std::lock_guard<std::mutex> lock(mutex);
      candidates.insert(candidates.end(), poses.begin(), poses.end());
      fast_scores.insert(fast_scores.end(), scores.begin(), scores.end());
      return scores;
    };
    const double t1 = now_s(), c1 = cpu_s();
    const ca::SearchResult result =
        ca::search_extrinsic(T_init, rot, trans, s.search, 7, fast, nullptr);
    const double t_search = now_s() - t1, c_search = cpu_s() - c1;

    // The baseline set: all candidates (stride 1) or every stride-th one.
    std::vector<SE3> set;
    std::vector<ca::Score> set_fast;
    for (std::size_t k = 0; k < candidates.size(); k += stride) {
      set.push_back(candidates[k]);
      set_fast.push_back(fast_scores[k]);
    }
    const double t2 = now_s(), c2 = cpu_s();
    const std::vector<ca::Score> direct = scorer.evaluate_batch(set, true);
    const double t_direct = now_s() - t2, c_direct = cpu_s() - c2;
    // The fast side timed on the same set: the search itself when the set is every candidate
    // (its time includes generating the poses), else the fast evaluator re-scoring the subset.
    double t_fast = t_search, c_fast = c_search;
    if (stride > 1) {
      const double t3 = now_s(), c3 = cpu_s();
      set_fast = scorer.evaluate_batch(set, false);
      t_fast = now_s() - t3;
      c_fast = cpu_s() - c3;
    }
    double max_diff = 0.0;
    int validity_mismatch = 0;
    std::size_t best_fast = set.size(), best_direct = set.size();
    for (std::size_t k = 0; k < set.size(); ++k) {
      if (direct[k].valid != set_fast[k].valid) ++validity_mismatch;
      if (direct[k].valid && set_fast[k].valid)
        max_diff = std::max(max_diff, std::abs(direct[k].value - set_fast[k].value));
      if (set_fast[k].valid &&
          (best_fast == set.size() || set_fast[k].objective > set_fast[best_fast].objective))
        best_fast = k;
      if (direct[k].valid &&
          (best_direct == set.size() || direct[k].objective > direct[best_direct].objective))
        best_direct = k;
    }
    const bool have_best = best_fast < set.size() && best_direct < set.size();
    // The search's answer scored directly.
    const ca::Score final_direct = scorer.evaluate_direct(result.T_best);
    const SE3& T_gt = frame.T_cam_lidar;
    state.SetIterationTime(t_prepare + t_search);
    state.counters["seconds"] = t_prepare + t_search;
    state.counters["prepare_s"] = t_prepare;
    state.counters["search_s"] = t_search;
    state.counters["prepare_cpu_s"] = c_prepare;
    state.counters["search_cpu_s"] = c_search;
    state.counters["poses"] = static_cast<double>(candidates.size());
    state.counters["baseline_poses"] = static_cast<double>(set.size());
    state.counters["fast_set_s"] = t_fast;
    state.counters["baseline_set_s"] = t_direct;
    state.counters["speedup"] = t_direct / t_fast;
    state.counters["fast_set_cpu_s"] = c_fast;
    state.counters["baseline_set_cpu_s"] = c_direct;
    state.counters["speedup_cpu"] = c_direct / c_fast;
    state.counters["best_score"] = result.best.value;
    state.counters["best_score_direct"] = final_direct.value;
    state.counters["set_best_fast"] = have_best ? set_fast[best_fast].value : std::nan("");
    state.counters["set_best_direct"] = have_best ? direct[best_direct].value : std::nan("");
    state.counters["best_same_pose"] = have_best && best_fast == best_direct ? 1 : 0;
    state.counters["max_score_diff"] = max_diff;
    state.counters["validity_mismatch"] = validity_mismatch;
    state.counters["rot_err_deg"] =
        calibench::rotation_distance(result.T_best.linear(), T_gt.linear()) / kDeg;
    state.counters["trans_err_cm"] = (result.T_best * T_gt.inverse()).translation().norm() * 100;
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

// One whole calibration (masks, preprocessing, search: CalibAnythingMethod::estimate) per real
// KITTI object frame from a 10 deg / 0.5 m uniform start, the range not told (as a sweep
// without knows_range), with the default settings (profile calibench: the coarse-to-fine
// schedule) and, in the same run, with the paper's score and schedule (profile paper, the
// baseline: paper_seconds, ratio = seconds / paper_seconds). Target: seconds <= 10 on every
// frame on 2 cores.
void BM_CalibAnythingKittiFrame(benchmark::State& state) {
  static std::unique_ptr<calibench::Dataset> dataset;
  const std::size_t index = static_cast<std::size_t>(state.range(0));
  try {
    if (!dataset)
      dataset = calibench::open_dataset(std::string(CALIBENCH_SHARED_DATA) + "/kitti-object");
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  if (index >= dataset->size()) {
    state.SkipWithError("no such kitti-object frame");
    return;
  }
  const Frame frame = dataset->load(index);
  const calibench::DecalibrationSampler sampler(calibench::DecalibRange::from_deg_m(10, 0.5),
                                                calibench::DecalibProtocol::kUniformPerAxis, 1);
  const SE3 T_init = sampler.perturb(frame.T_cam_lidar, index);
  ca::CalibAnythingSettings fresh;
  fresh.search.threads = static_cast<int>(state.range(1));
  ca::CalibAnythingSettings paper = ca::paper_settings();
  paper.search.threads = fresh.search.threads;
  calibench::methods::Context context;
  context.seed = 1;
  for (auto _ : state) {
    ca::CalibAnythingMethod method(fresh), other(paper);
    const double t0 = now_s(), c0 = cpu_s();
    const auto est = method.estimate(frame, T_init, context);
    const double t_default = now_s() - t0, c_default = cpu_s() - c0;
    const double t1 = now_s(), c1 = cpu_s();
    const auto base = other.estimate(frame, T_init, context);
    const double t_paper = now_s() - t1, c_paper = cpu_s() - c1;
    if (!est.ok || !base.ok) {
      state.SkipWithError((est.failure_reason + base.failure_reason).c_str());
      return;
    }
    state.SetIterationTime(t_default);
    state.counters["seconds"] = t_default;
    state.counters["cpu_s"] = c_default;
    state.counters["paper_seconds"] = t_paper;
    state.counters["paper_cpu_s"] = c_paper;
    state.counters["ratio"] = t_default / t_paper;
    state.counters["evaluations"] = static_cast<double>(est.iterations);
    state.counters["paper_evaluations"] = static_cast<double>(base.iterations);
    const SE3& T_gt = frame.T_cam_lidar;
    state.counters["rot_err_deg"] =
        calibench::rotation_distance(est.T_est.linear(), T_gt.linear()) / kDeg;
    state.counters["trans_err_cm"] = (est.T_est * T_gt.inverse()).translation().norm() * 100;
    state.counters["start_rot_deg"] =
        calibench::rotation_distance(T_init.linear(), T_gt.linear()) / kDeg;
    state.counters["start_trans_cm"] = (T_init * T_gt.inverse()).translation().norm() * 100;
  }
}

}  // namespace

BENCHMARK(BM_CalibAnythingKittiFrame)
    ->Args({0, 2})
    ->Args({1, 2})
    ->Args({2, 2})
    ->Iterations(1)
    ->UseManualTime()
    ->Unit(benchmark::kSecond);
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
