// Learned-method benchmarks. Ratios come from the same run:
//  * Inference/<preset>: one ladder stage on a real KITTI frame (120k points), 2 LibTorch
//    threads; counters preprocess_ms (projection + crop/pad/resize + normalise), network_ms
//    (forward pass) and preprocess_over_network (target < 0.10).
//  * TrainSmall: training steps at the small preset, data loaded from disk by 2 worker threads
//    in parallel with the step; counters samples_per_s and data_wait_share (target < 0.10).
#include <benchmark/benchmark.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <vector>

#include "../tests/learning/synthetic_scene.hpp"
#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/lccnet/lccnet.hpp"
#include "calibench/learning/learning.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::learning;

namespace {

void register_once() {
  static bool done = false;
  if (!done) lccnet::register_lccnet_method(methods::MethodRegistry::instance());
  done = true;
}

std::shared_ptr<const Dataset> kitti_or_synthetic() {
  const fs::path kitti = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";
  try {
    if (fs::exists(kitti)) return open_dataset(kitti);
  } catch (const std::exception&) {
  }
  return std::make_shared<FrameListDataset>(synthetic::make_frames(1, 3), "synthetic");
}

void Inference(benchmark::State& state, const std::string& preset) {
  register_once();
  torch::set_num_threads(2);
  const auto data = kitti_or_synthetic();
  const Frame frame = data->load(0);
  const Architecture& arch = ArchitectureRegistry::instance().get("lccnet");
  auto net = arch.create(preset);
  net->eval();
  const PreprocessSettings pre = arch.preprocess(preset);
  const DecalibrationSampler sampler(DecalibRange::from_deg_m(10, 1.0),
                                     DecalibProtocol::kUniformPerAxis, 1);
  double prep_s = 0.0, net_s = 0.0;
  std::uint64_t k = 0;
  torch::NoGradGuard no_grad;
  for (auto _ : state) {
    const SE3 T_init = sampler.perturb(frame.T_cam_lidar, k++);
    const auto t0 = std::chrono::steady_clock::now();
    const NetworkInput in = prepare_input(frame, T_init, pre);
    const auto t1 = std::chrono::steady_clock::now();
    const Prediction p = net->forward(in.rgb.unsqueeze(0), in.lidar.unsqueeze(0));
    benchmark::DoNotOptimize(correction_to_se3(p.translation[0], p.rotation[0]));
    const auto t2 = std::chrono::steady_clock::now();
    prep_s += std::chrono::duration<double>(t1 - t0).count();
    net_s += std::chrono::duration<double>(t2 - t1).count();
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["preprocess_ms"] = 1e3 * prep_s / n;
  state.counters["network_ms"] = 1e3 * net_s / n;
  state.counters["preprocess_over_network"] = prep_s / net_s;
  state.counters["points"] = static_cast<double>(frame.cloud.size());
}

void TrainSmall(benchmark::State& state) {
  register_once();
  torch::set_num_threads(2);
  const Architecture& arch = ArchitectureRegistry::instance().get("lccnet");
  TrainingDataSettings ds;
  ds.range = DecalibRange::from_deg_m(10, 1.0);
  ds.preprocess = arch.preprocess("small");
  // The 3 sample frames listed 16 times: 48 samples per epoch (each with its own
  // decalibration draw), so the loader reaches its steady state instead of restarting after
  // every batch; a real training epoch is far longer still.
  const std::vector<std::shared_ptr<const Dataset>> sources(16, kitti_or_synthetic());
  const CalibrationDataset data(sources, ds);
  torch::manual_seed(1);
  auto net = arch.create("small");
  net->train();
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(3e-4).weight_decay(5e-6));
  LoaderSettings ls;
  ls.batch_size = 4;
  ls.workers = 2;
  ls.queue_batches = 4;
  std::uint64_t epoch = 0;
  auto loader = std::make_unique<BatchLoader>(data, ls, epoch);
  double wait = 0.0, total = 0.0;
  std::size_t samples = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    auto batch = loader->next();
    if (!batch) {
      wait += loader->wait_seconds();
      loader = std::make_unique<BatchLoader>(data, ls, ++epoch);
      batch = loader->next();
    }
    const Prediction p = net->forward(batch->rgb, batch->lidar);
    const LossTerms l = net->loss(p, batch->target);
    opt.zero_grad();
    l.total.backward();
    torch::nn::utils::clip_grad_norm_(net->parameters(), 2.0);
    opt.step();
    samples += batch->size();
    total += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  wait += loader->wait_seconds();
  state.counters["samples_per_s"] = static_cast<double>(samples) / total;
  state.counters["data_wait_share"] = wait / total;
}

}  // namespace

BENCHMARK_CAPTURE(Inference, paper, std::string("paper"))
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);
BENCHMARK_CAPTURE(Inference, small, std::string("small"))
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);
BENCHMARK(TrainSmall)->Unit(benchmark::kMillisecond)->MinTime(5.0);
BENCHMARK_MAIN();
