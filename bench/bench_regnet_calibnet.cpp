// Inference time per stage of RegNet and CalibNet at the `paper` and `small` presets, on one
// synthetic KITTI-sized frame (1242 x 375, ~20k points). A stage is what the ladder runs once:
// preprocessing (crop/resize, projection of the scan with the current estimate) and one
// forward pass. The baseline, measured in the same run, is the preprocessing alone, so the
// `x_preprocess` counter says how many preprocessing passes one stage costs and
// `preprocess_over_network` is preprocessing / (stage - preprocessing) (target < 0.10).
// 2 LibTorch threads, as the inference figures.
// Weights are untrained: timing does not depend on their values.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <string>

#include <torch/torch.h>

#include "../tests/regnet/synthetic_frames.hpp"
#include "calibench/calibnet/calibnet.hpp"
#include "calibench/learning/ladder.hpp"
#include "calibench/regnet/regnet.hpp"

using namespace calibench;

namespace {

const Frame& frame() {
  static const Frame f = synthetic::make_frame(42, 1.0);
  return f;
}

SE3 T_init() {
  return DecalibrationSampler(DecalibRange::from_deg_m(10, 0.5), DecalibProtocol::kUniformPerAxis,
                              1)
      .perturb(frame().T_cam_lidar, 0);
}

learning::Estimator estimator(std::shared_ptr<learning::CalibrationNet> net) {
  learning::LoadedNetwork loaded;
  loaded.net = std::move(net);
  return learning::Estimator({loaded}, {"stage"}, torch::Device(torch::kCPU));
}

template <typename Net, typename Config>
void stage_benchmark(benchmark::State& state, const std::string& preset) {
  torch::set_num_threads(2);
  torch::manual_seed(1);
  // The estimator looks its architectures up in the registry.
  regnet::register_regnet_method(methods::MethodRegistry::instance());
  calibnet::register_calibnet_method(methods::MethodRegistry::instance());
  const auto est = estimator(std::make_shared<Net>(Config::preset_config(preset)));
  const auto pre = Config::preset_config(preset).preprocess();
  const SE3 T = T_init();
  // Baseline in the same run: preprocessing alone.
  const auto t0 = std::chrono::steady_clock::now();
  int n_pre = 0;
  while (std::chrono::steady_clock::now() - t0 < std::chrono::milliseconds(300) || n_pre < 3) {
    benchmark::DoNotOptimize(learning::prepare_input(frame(), T, pre));
    ++n_pre;
  }
  const double pre_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / n_pre;
  double total = 0.0;
  for (auto _ : state) {
    const auto out = est.run_stage(0, frame(), T);
    benchmark::DoNotOptimize(out.T_est);
    total += out.seconds;
  }
  const double per_stage = total / static_cast<double>(state.iterations());
  state.counters["ms_per_stage"] = 1e3 * per_stage;
  state.counters["ms_preprocess"] = 1e3 * pre_s;
  state.counters["x_preprocess"] = per_stage / pre_s;
  state.counters["preprocess_over_network"] = pre_s / std::max(per_stage - pre_s, 1e-9);
  state.SetLabel(preset + " " + std::to_string(pre.input_width) + "x" +
                 std::to_string(pre.input_height) + ", 2 threads");
}

void BM_RegNetStage(benchmark::State& state, const char* preset) {
  stage_benchmark<regnet::RegNetImpl, regnet::RegNetConfig>(state, preset);
}
void BM_CalibNetStage(benchmark::State& state, const char* preset) {
  stage_benchmark<calibnet::CalibNetImpl, calibnet::CalibNetConfig>(state, preset);
}

}  // namespace

BENCHMARK_CAPTURE(BM_RegNetStage, small, "small")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK_CAPTURE(BM_RegNetStage, paper, "paper")->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK_CAPTURE(BM_CalibNetStage, small, "small")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK_CAPTURE(BM_CalibNetStage, paper, "paper")->Unit(benchmark::kMillisecond)->MinTime(2.0);

BENCHMARK_MAIN();
