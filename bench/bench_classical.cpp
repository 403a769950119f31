// The classical baselines (edges, mutual_info): seconds per frame of one calibration from a
// 2 deg / 0.2 m start, on one real KITTI object frame (single frame) and on five frames of the
// generator's default street fitted jointly. The budget is 2 s per frame per method
// on 2 cores; the methods run on one thread.
//
// Times are the calling thread's CPU seconds. Counters: s_per_frame (seconds of one
// calibration / frames), budget_ratio (s_per_frame / 2 s), and evals_ratio: the calibration's
// time over the time of one full cost evaluation with gradient at T_init of the same frames
// (BM_*_CostEvaluation, measured in the same run): how many evaluations one calibration costs.
#include <benchmark/benchmark.h>

#include <ctime>
#include <map>
#include <memory>
#include <string>

#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/edges/edges.hpp"
#include "calibench/mutual_info/mutual_info.hpp"
#include "calibench/render/generate.hpp"

namespace {

using namespace calibench;

struct Frames {
  std::vector<Frame> frames;
  std::vector<const Frame*> pointers() const {
    std::vector<const Frame*> out;
    for (const Frame& f : frames) out.push_back(&f);
    return out;
  }
};

const Frames& real_frame() {
  static const Frames f = [] {
    Frames out;
    const auto ds = open_dataset(std::string(CALIBENCH_SHARED_DATA) + "/kitti-object");
    out.frames.push_back(ds->load(0));
    return out;
  }();
  return f;
}

const Frames& sim_frames() {
  static const Frames f = [] {
    Frames out;
    render::GenerateSettings gs = render::generate_preset("default");
    gs.frame_interval_s = 0.3;
    const render::SequenceGenerator generator(gs);
    for (std::size_t k = 0; k < 5; ++k) {
      const render::GeneratedFrame g = generator.frame(k, 2);
      Frame fr;
      fr.id = std::to_string(k);
      fr.image = g.image;
      fr.cloud = g.cloud;
      fr.camera = generator.camera();
      fr.T_cam_lidar = generator.T_cam_lidar();
      out.frames.push_back(std::move(fr));
    }
    return out;
  }();
  return f;
}

SE3 start_pose(const Frame& f) {
  const DecalibrationSampler sampler(DecalibRange::from_deg_m(2, 0.2),
                                     DecalibProtocol::kUniformPerAxis, 2226);
  return sampler.perturb(f.T_cam_lidar, 0);
}

// CPU time of this thread: the methods run on the calling thread (Ceres with one thread), so
// this is their cost whatever else loads the machine (a shared 2-core VM).
double thread_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::map<std::string, double>& eval_seconds() {
  static std::map<std::string, double> s;
  return s;
}

template <typename Objective, typename Settings>
void cost_evaluation(benchmark::State& state, const Frames& data, const std::string& key) {
  const auto frames = data.pointers();
  const SE3 T_init = start_pose(data.frames[0]);
  const Objective objective(frames, T_init, Settings{});
  const double x[6] = {0, 0, 0, 0, 0, 0};
  double g[6];
  double total = 0;
  for (auto _ : state) {
    const double t = thread_seconds();
    benchmark::DoNotOptimize(objective.cost(x, objective.levels() - 1, g));
    const double s = thread_seconds() - t;
    total += s;
    state.SetIterationTime(s);
  }
  eval_seconds()[key] = total / static_cast<double>(state.iterations());
}

template <typename Method, typename Settings>
void calibration(benchmark::State& state, const Frames& data, const std::string& key) {
  Method method{Settings{}};
  const SE3 T_init = start_pose(data.frames[0]);
  methods::Context context;
  for (std::size_t k = 1; k < data.frames.size(); ++k)
    context.extra_frames.push_back(&data.frames[k]);
  double total = 0;
  bool ok = true;
  for (auto _ : state) {
    const double t = thread_seconds();
    const methods::Estimate est = method.estimate(data.frames[0], T_init, context);
    const double s = thread_seconds() - t;
    ok = ok && est.ok;
    total += s;
    state.SetIterationTime(s);
  }
  const double per_call = total / static_cast<double>(state.iterations());
  const double per_frame = per_call / static_cast<double>(data.frames.size());
  state.counters["frames"] = static_cast<double>(data.frames.size());
  state.counters["s_per_frame"] = per_frame;
  state.counters["budget_ratio"] = per_frame / 2.0;
  state.counters["ok"] = ok ? 1 : 0;
  if (eval_seconds().count(key)) state.counters["evals_ratio"] = per_call / eval_seconds()[key];
}

void BM_Edges_CostEvaluation_Real(benchmark::State& s) {
  cost_evaluation<edges::EdgeObjective, edges::EdgeSettings>(s, real_frame(), "edges-real");
}
void BM_Edges_Calibration_Real(benchmark::State& s) {
  calibration<edges::EdgeMethod, edges::EdgeSettings>(s, real_frame(), "edges-real");
}
void BM_Edges_CostEvaluation_Sim5(benchmark::State& s) {
  cost_evaluation<edges::EdgeObjective, edges::EdgeSettings>(s, sim_frames(), "edges-sim");
}
void BM_Edges_Calibration_Sim5(benchmark::State& s) {
  calibration<edges::EdgeMethod, edges::EdgeSettings>(s, sim_frames(), "edges-sim");
}
void BM_MutualInfo_CostEvaluation_Real(benchmark::State& s) {
  cost_evaluation<mutual_info::MutualInfoObjective, mutual_info::MutualInfoSettings>(
      s, real_frame(), "mi-real");
}
void BM_MutualInfo_Calibration_Real(benchmark::State& s) {
  calibration<mutual_info::MutualInfoMethod, mutual_info::MutualInfoSettings>(s, real_frame(),
                                                                               "mi-real");
}
void BM_MutualInfo_CostEvaluation_Sim5(benchmark::State& s) {
  cost_evaluation<mutual_info::MutualInfoObjective, mutual_info::MutualInfoSettings>(
      s, sim_frames(), "mi-sim");
}
void BM_MutualInfo_Calibration_Sim5(benchmark::State& s) {
  calibration<mutual_info::MutualInfoMethod, mutual_info::MutualInfoSettings>(s, sim_frames(),
                                                                               "mi-sim");
}

// Each baseline (cost evaluation) runs right before the calibration it is the ratio for.
BENCHMARK(BM_Edges_CostEvaluation_Real)->UseManualTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Edges_Calibration_Real)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_Edges_CostEvaluation_Sim5)->UseManualTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Edges_Calibration_Sim5)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_MutualInfo_CostEvaluation_Real)->UseManualTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MutualInfo_Calibration_Real)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);
BENCHMARK(BM_MutualInfo_CostEvaluation_Sim5)->UseManualTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MutualInfo_Calibration_Sim5)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(2);

}  // namespace

BENCHMARK_MAIN();
