// calibench_nets_experiment: the accuracy runs recorded in methods/regnet/README.md and
// methods/calibnet/README.md. Trains RegNet or CalibNet on in-memory synthetic frames (the
// planes-and-boxes scene of tests/regnet/synthetic_frames.hpp, rendered at KITTI's 1242 x 375)
// through the shared trainer, then evaluates a checkpoint or ladder through the registered
// method on held-out synthetic frames and on real KITTI frames, with the validator's error
// definitions. Every trial is written to a JSONL file; a summary JSON goes beside it.
//
//   calibench_nets_experiment train --arch regnet --preset small --range 20,1.5
//       --epochs 40 --frames 160 --val-frames 16 --out runs/regnet-small.pt [--resume]
//   calibench_nets_experiment eval --arch regnet --weights runs/regnet-small.pt
//       --range 20,1.5 --frames 20 --trials 5 --kitti ../shared/data/kitti-object
//       --out runs/regnet-eval
#include <algorithm>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "regnet/synthetic_frames.hpp"
#include "calibench/calibnet/calibnet.hpp"
#include "calibench/core/dataset.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/version.hpp"
#include "calibench/learning/learning.hpp"
#include "calibench/regnet/regnet.hpp"

namespace fs = std::filesystem;
using namespace calibench;

namespace {

constexpr std::uint64_t kTrainSeedBase = 0;
constexpr std::uint64_t kValSeedBase = 1000000;
constexpr std::uint64_t kTestSeedBase = 2000000;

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

struct Group {
  std::vector<double> rot, trans, rot0, trans0, seconds;
  std::size_t failed = 0;
  nlohmann::json summary() const {
    return {{"n", rot.size()},
            {"n_failed", failed},
            {"rot_deg_mean", mean(rot)},
            {"rot_deg_median", median(rot)},
            {"trans_cm_mean", mean(trans)},
            {"trans_cm_median", median(trans)},
            {"init_rot_deg_mean", mean(rot0)},
            {"init_trans_cm_mean", mean(trans0)},
            {"seconds_mean", mean(seconds)}};
  }
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"RegNet / CalibNet accuracy experiments on synthetic and KITTI frames"};
  app.require_subcommand(1);
  std::string arch = "regnet", preset = "tiny", range_text = "20,1.5", protocol_text = "uniform";
  std::string out, weights, kitti;
  int epochs = 10, frames = 64, val_frames = 16, trials = 5, iterations = 1, threads = 1;
  std::size_t batch = 8;
  double lr = 0.0;
  std::uint64_t seed = 1;
  bool resume = false;

  auto* train = app.add_subcommand("train", "train one network on synthetic frames");
  train->add_option("--arch", arch)->required()->check(CLI::IsMember({"regnet", "calibnet"}));
  train->add_option("--preset", preset);
  train->add_option("--range", range_text, "deg,m");
  train->add_option("--protocol", protocol_text);
  train->add_option("--epochs", epochs);
  train->add_option("--frames", frames, "synthetic training frames");
  train->add_option("--val-frames", val_frames);
  train->add_option("--batch", batch);
  train->add_option("--lr", lr, "0: the architecture's published value");
  train->add_option("--threads", threads);
  train->add_option("--seed", seed);
  train->add_option("--out", out)->required();
  train->add_flag("--resume", resume);

  auto* eval = app.add_subcommand("eval", "evaluate a checkpoint or ladder");
  eval->add_option("--arch", arch)->required()->check(CLI::IsMember({"regnet", "calibnet"}));
  eval->add_option("--weights", weights)->required();
  eval->add_option("--range", range_text, "deg,m");
  eval->add_option("--protocol", protocol_text);
  eval->add_option("--frames", frames, "held-out synthetic frames");
  eval->add_option("--trials", trials, "decalibrations per frame");
  eval->add_option("--iterations", iterations, "calibnet: refinement passes");
  eval->add_option("--kitti", kitti, "a KITTI folder (optional)");
  eval->add_option("--threads", threads);
  eval->add_option("--seed", seed);
  eval->add_option("--out", out)->required();
  CLI11_PARSE(app, argc, argv);

  try {
    regnet::register_regnet_method(methods::MethodRegistry::instance());
    calibnet::register_calibnet_method(methods::MethodRegistry::instance());
    const DecalibRange range = DecalibRange::parse(range_text);
    const DecalibProtocol protocol = parse_protocol(protocol_text);
    if (train->parsed()) {
      auto train_set = std::make_shared<learning::FrameListDataset>(
          synthetic::make_frames(kTrainSeedBase, frames, 1.0), "synthetic-train");
      auto val_set = std::make_shared<learning::FrameListDataset>(
          synthetic::make_frames(kValSeedBase, val_frames, 1.0), "synthetic-val");
      learning::TrainJob job;
      job.architecture = arch;
      job.preset = preset;
      job.train = {train_set};
      job.val = {val_set};
      job.range = range;
      job.protocol = protocol;
      job.settings.epochs = epochs;
      job.settings.batch_size = batch;
      // Published optimisers: CalibNet Adam 5e-4; RegNet gives none, LCCNet's 3e-4 is used.
      job.settings.learning_rate = lr > 0 ? lr : (arch == "calibnet" ? 5e-4 : 3e-4);
      job.settings.schedule = learning::LrSchedule::kCosine;
      job.settings.device = "auto";
      job.settings.threads = threads;
      job.settings.workers = 1;
      job.settings.seed = seed;
      job.out = out;
      job.resume = resume;
      fs::create_directories(fs::path(out).parent_path().empty() ? fs::path(".")
                                                                 : fs::path(out).parent_path());
      learning::TrainCallbacks callbacks;
      callbacks.on_epoch = [](const learning::EpochStats& e) {
        std::cerr << "epoch " << e.epoch << " lr " << e.learning_rate << " train " << e.train_loss
                  << " val " << e.val_loss << " | val " << e.val.rot_deg_mean << " deg "
                  << e.val.trans_cm_mean << " cm (median " << e.val.rot_deg_median << " / "
                  << e.val.trans_cm_median << ") " << e.seconds << " s" << std::endl;
      };
      const auto result = learning::train_network(job, callbacks);
      std::cerr << "initial " << result.meta.initial.rot_deg_mean << " deg "
                << result.meta.initial.trans_cm_mean << " cm; final "
                << result.meta.final_errors.rot_deg_mean << " deg "
                << result.meta.final_errors.trans_cm_mean << " cm" << std::endl;
      return 0;
    }
    // eval
    learning::set_torch_threads(threads);
    YAML::Node config;
    config["weights"] = weights;
    config["device"] = "auto";
    if (arch == "calibnet") config["iterations"] = iterations;
    auto method = methods::MethodRegistry::instance().create(arch, config);
    const DecalibrationSampler sampler(range, protocol, seed);
    fs::create_directories(out);
    const fs::path records = fs::path(out) / "records.jsonl";
    std::map<std::string, Group> groups;
    auto run_frame = [&](const std::string& domain, const Frame& frame, std::uint64_t stream) {
      for (int t = 0; t < trials; ++t) {
        const std::uint64_t index = mix_seed(stream, static_cast<std::uint64_t>(t));
        const SE3 T_init = sampler.perturb(frame.T_cam_lidar, index);
        methods::Context context;
        context.seed = index;
        const auto e = methods::run_method(*method, frame, T_init, context);
        auto& g = groups[domain];
        const double rot0 = learning::rotation_error_deg(T_init, frame.T_cam_lidar);
        const double trans0 = learning::translation_error_cm(T_init, frame.T_cam_lidar);
        nlohmann::json rec = {{"domain", domain},
                              {"frame", frame.id},
                              {"trial", t},
                              {"ok", e.ok},
                              {"failure_reason", e.failure_reason},
                              {"init_rot_deg", rot0},
                              {"init_trans_cm", trans0},
                              {"seconds", e.seconds}};
        if (!e.ok) {
          ++g.failed;
        } else {
          const double rot = learning::rotation_error_deg(e.T_est, frame.T_cam_lidar);
          const double trans = learning::translation_error_cm(e.T_est, frame.T_cam_lidar);
          g.rot.push_back(rot);
          g.trans.push_back(trans);
          g.rot0.push_back(rot0);
          g.trans0.push_back(trans0);
          g.seconds.push_back(e.seconds);
          rec["rot_err_deg"] = rot;
          rec["trans_err_cm"] = trans;
          nlohmann::json stages = nlohmann::json::array();
          for (const auto& s : e.stages) {
            stages.push_back(
                {{"name", s.name},
                 {"seconds", s.seconds},
                 {"rot_err_deg", learning::rotation_error_deg(s.T_est, frame.T_cam_lidar)},
                 {"trans_err_cm", learning::translation_error_cm(s.T_est, frame.T_cam_lidar)}});
          }
          rec["stages"] = stages;
        }
        append_line(records, rec.dump());
      }
    };
    for (int i = 0; i < frames; ++i) {
      run_frame("sim", synthetic::make_frame(kTestSeedBase + static_cast<std::uint64_t>(i), 1.0),
                kTestSeedBase + static_cast<std::uint64_t>(i));
    }
    if (!kitti.empty()) {
      const auto dataset = open_dataset(kitti);
      for (std::size_t i = 0; i < dataset->size(); ++i) run_frame("real", dataset->load(i), i);
    }
    nlohmann::json summary = {{"calibench_version", version()},
                              {"machine", machine_description()},
                              {"method", arch},
                              {"settings", YAML::Dump(method->settings())},
                              {"range", range.label()},
                              {"protocol", to_string(protocol)},
                              {"seed", seed},
                              {"trials_per_frame", trials}};
    for (const auto& [domain, g] : groups) summary["groups"][domain] = g.summary();
    write_file_atomic(fs::path(out) / "summary.json", summary.dump(2));
    std::cout << summary.dump(2) << std::endl;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << std::endl;
    return 1;
  }
}
