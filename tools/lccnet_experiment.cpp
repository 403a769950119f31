// lccnet_experiment: the accuracy experiment of methods/lccnet/README.md without the full CLI
// (which links every module). Three subcommands:
//   write-scenes --out DIR --sequences N --frames F --seed S
//       analytic street-like scenes (ground, wall, boxes; tests/learning/synthetic_scene.hpp)
//       written as KITTI odometry sequences, each with its own T_cam_lidar (+-5 deg, +-10 cm
//       around a KITTI-like rig), so training reads them through open_dataset like any data.
//   train-ladder  (as `calibench train-ladder`, a subset of its options)
//   evaluate --weights W --data DIR... --range DEG,M --trials K --seed S
//       runs every stage from T_init = T_delta T_gt (uniform per axis) and prints per-stage
//       median and mean errors with the validator's definitions.
#include <cstdio>
#include <filesystem>
#include <iostream>

#include <fmt/format.h>
#include <CLI/CLI.hpp>

#include "learning/synthetic_scene.hpp"
#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/lccnet/lccnet.hpp"
#include "calibench/learning/learning.hpp"

namespace fs = std::filesystem;
using namespace calibench;
using namespace calibench::learning;

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / static_cast<double>(v.size());
}

int write_scenes(const std::string& out, int sequences, int frames, std::uint64_t seed) {
  for (int s = 0; s < sequences; ++s) {
    const DecalibrationSampler rig(DecalibRange::from_deg_m(5, 0.1),
                                   DecalibProtocol::kUniformPerAxis, mix_seed(seed, 78));
    const SE3 T = rig.sample(static_cast<std::uint64_t>(s)) * synthetic::kitti_like_extrinsic();
    const fs::path dir = fs::path(out) / fmt::format("{:02d}", s);
    kitti::Calibration calib;
    const CameraModel cam = camera_preset("kitti-p2");
    for (auto& P : calib.P) P = cam.P();
    calib.T_cam_lidar = T;
    calib.width = cam.width;
    calib.height = cam.height;
    OdometryWriter writer(dir, calib);
    std::vector<double> times;
    for (int f = 0; f < frames; ++f) {
      const Frame frame = synthetic::make_frame_with_extrinsic(
          mix_seed(seed, static_cast<std::uint64_t>(s)), static_cast<std::size_t>(f), T);
      writer.write_frame(static_cast<std::size_t>(f), frame.image, frame.cloud);
      times.push_back(0.1 * f);
    }
    writer.write_metadata(times, {});
    std::printf("wrote %s (%d frames)\n", dir.c_str(), frames);
  }
  return 0;
}

int evaluate(const std::string& weights, const std::vector<std::string>& data,
             const std::string& range_text, int trials, std::uint64_t seed, int threads,
             const std::string& device) {
  if (threads > 0) torch::set_num_threads(threads);
  const Estimator est = Estimator::load(weights, select_device(device), "lccnet");
  const DecalibRange range = DecalibRange::parse(range_text);
  const DecalibrationSampler sampler(range, DecalibProtocol::kUniformPerAxis, seed);
  const std::size_t S = est.n_stages();
  std::vector<std::vector<double>> rot(S + 1), trans(S + 1), secs(S + 1);
  std::uint64_t trial = 0;
  for (const auto& d : data) {
    const auto ds = open_dataset(d);
    for (std::size_t i = 0; i < ds->size(); ++i) {
      const Frame frame = ds->load(i);
      for (int k = 0; k < trials; ++k) {
        const SE3 T_init = sampler.perturb(frame.T_cam_lidar, trial++);
        rot[0].push_back(rotation_error_deg(T_init, frame.T_cam_lidar));
        trans[0].push_back(translation_error_cm(T_init, frame.T_cam_lidar));
        const auto stages = est.run(frame, T_init);
        for (std::size_t s = 0; s < S; ++s) {
          rot[s + 1].push_back(rotation_error_deg(stages[s].T_est, frame.T_cam_lidar));
          trans[s + 1].push_back(translation_error_cm(stages[s].T_est, frame.T_cam_lidar));
          secs[s + 1].push_back(stages[s].seconds);
        }
      }
    }
  }
  std::printf("%zu trials from %s (uniform per axis, seed %llu)\n", rot[0].size(),
              range.label().c_str(), static_cast<unsigned long long>(seed));
  std::printf("%-22s %10s %10s %10s %10s %8s\n", "stage", "rot_med", "rot_mean", "trans_med",
              "trans_mean", "ms");
  for (std::size_t s = 0; s <= S; ++s) {
    const std::string name = s == 0 ? "initial" : fmt::format("{}", est.meta(s - 1).range.label());
    std::printf("%-22s %9.3fd %9.3fd %8.2fcm %8.2fcm %8.1f\n", name.c_str(), median(rot[s]),
                mean(rot[s]), median(trans[s]), mean(trans[s]), 1e3 * mean(secs[s]));
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  lccnet::register_lccnet_method(methods::MethodRegistry::instance());
  CLI::App app{"LCCNet accuracy experiment"};
  app.require_subcommand(1);
  std::string out, weights, range = "20,1.5", ranges, preset = "small";
  std::vector<std::string> data, val;
  int sequences = 8, frames = 40, trials = 4, epochs = 10, threads = 1, workers = 1;
  std::size_t batch = 8, max_train = 0, max_val = 0;
  double lr = 3e-4;
  std::uint64_t seed = 1;
  bool resume = false;
  std::string schedule = "step", device = "auto";
  std::vector<std::string> sets;
  auto* ws = app.add_subcommand("write-scenes", "Write analytic scenes as odometry sequences");
  ws->add_option("--out", out)->required();
  ws->add_option("--sequences", sequences);
  ws->add_option("--frames", frames);
  ws->add_option("--seed", seed);
  auto* tl = app.add_subcommand("train-ladder", "Train a ladder");
  tl->add_option("--data", data)->required();
  tl->add_option("--val", val);
  tl->add_option("--ranges", ranges);
  tl->add_option("--preset", preset);
  tl->add_option("--epochs", epochs);
  tl->add_option("--batch", batch);
  tl->add_option("--lr", lr);
  tl->add_option("--threads", threads);
  tl->add_option("--workers", workers);
  tl->add_option("--seed", seed);
  tl->add_option("--max-train-samples", max_train);
  tl->add_option("--max-val-samples", max_val);
  tl->add_option("--out", out)->required();
  tl->add_flag("--resume", resume);
  tl->add_option("--schedule", schedule, "constant, step (at 1/2 and 3/4 of the epochs), cosine");
  tl->add_option("--set", sets, "key=value architecture setting (as calibench train --set)");
  tl->add_option("--device", device, "cpu, cuda, cuda:N or auto (default)");
  auto* ev = app.add_subcommand("evaluate", "Evaluate a checkpoint or ladder");
  ev->add_option("--weights", weights)->required();
  ev->add_option("--data", data)->required();
  ev->add_option("--range", range);
  ev->add_option("--trials", trials);
  ev->add_option("--seed", seed);
  ev->add_option("--threads", threads);
  ev->add_option("--device", device, "cpu, cuda, cuda:N or auto (default)");
  CLI11_PARSE(app, argc, argv);
  try {
    if (*ws) return write_scenes(out, sequences, frames, seed);
    if (*ev) return evaluate(weights, data, range, trials, seed, threads, device);
    LadderJob job;
    job.base.architecture = "lccnet";
    job.base.preset = preset;
    for (const auto& d : data) job.base.train.push_back(open_dataset(d));
    for (const auto& d : val) job.base.val.push_back(open_dataset(d));
    job.base.settings.epochs = epochs;
    job.base.settings.batch_size = batch;
    job.base.settings.learning_rate = lr;
    job.base.settings.threads = threads;
    job.base.settings.workers = workers;
    job.base.settings.seed = seed;
    job.base.settings.device = device;
    job.base.settings.max_train_samples = max_train;
    job.base.settings.max_val_samples = max_val;
    job.base.settings.milestones = {epochs / 2, 3 * epochs / 4};
    job.base.settings.schedule = parse_lr_schedule(schedule);
    job.base.options = merge_options("", sets);
    if (!ranges.empty()) job.ranges = DecalibRange::parse_list(ranges);
    job.out_dir = out;
    job.resume = resume;
    TrainCallbacks cb;
    cb.on_epoch = [](const EpochStats& e) {
      std::printf(
          "epoch %d lr %.2e loss %.4f val_loss %.4f rot %.3f/%.3f deg trans %.2f/%.2f cm "
          "%.0f s %.2f samples/s wait %.1f%%\n",
          e.epoch, e.learning_rate, e.train_loss, e.val_loss, e.val.rot_deg_median,
          e.val.rot_deg_mean, e.val.trans_cm_median, e.val.trans_cm_mean, e.seconds,
          e.samples_per_second, 100 * e.data_wait_fraction);
      std::fflush(stdout);
    };
    const auto r = train_ladder(job, cb, [&](std::size_t k, std::size_t n) {
      std::printf("stage %zu/%zu %s\n", k + 1, n, job.ranges[k].label().c_str());
      std::fflush(stdout);
    });
    std::printf("manifest %s\n", r.manifest.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
