// calibench train --method lccnet --data DIR [--data DIR ...] [--val DIR] --range 10,1.0
//   [--preset small] [--epochs E --batch B] --out weights/lccnet_10_1.pt [--resume]
// calibench train-ladder --method lccnet --data DIR [--val DIR] [--ranges "20,1.5;10,1.0"]
//   --out weights/lccnet-ladder [--resume]
// Architecture settings (loss weights, ...): --config FILE.yaml (a map) and repeated
// --set key=value (applied after the file); unknown keys are errors, and the resolved settings
// go into the checkpoint metadata ("architecture_options").
// Generic over every learned architecture registered with the learning layer.
#if __has_include("calibench/learning/trainer.hpp")
#include <fmt/format.h>

#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/defaults.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/progress.hpp"
#include "calibench/learning/architecture.hpp"
#include "calibench/learning/defaults.hpp"
#include "calibench/learning/ladder.hpp"
#include "calibench/learning/options.hpp"
#include "calibench/learning/reference.hpp"
#include "calibench/learning/trainer.hpp"
#include "calibench/methods/builtin.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

using learning::TrainSettings;

struct TrainOptions {
  std::string method, preset, range, ranges, protocol = to_string(kDefaultProtocol), out;
  std::vector<std::string> data, val, set;
  std::vector<int> milestones;
  std::string schedule, device, rgb_pretrained, init, config;
  int epochs = 0, workers = 0, threads = -1;
  std::size_t batch = 0, max_train = 0, max_val = 0, loss_points = 0;
  double lr = 0, weight_decay = -1, grad_clip = -1;
  std::uint64_t seed = 0;
  bool seed_given = false, resume = false, quiet = false, no_augment = false;
};

std::vector<std::shared_ptr<const Dataset>> open_all(const std::vector<std::string>& dirs,
                                                     const std::string& what) {
  std::vector<std::shared_ptr<const Dataset>> out;
  for (const auto& d : dirs) {
    std::shared_ptr<const Dataset> ds = open_dataset(d);
    if (ds->size() == 0) throw ConfigError(fmt::format("{} {}: no frames", what, d));
    out.push_back(ds);
  }
  return out;
}

/// Settings struct defaults, overridden only by options given on the command line.
learning::TrainJob make_job(const TrainOptions& o) {
  methods::register_builtin_methods();
  if (o.method.empty()) throw ConfigError("--method is required (e.g. lccnet)");
  const auto& arch = learning::ArchitectureRegistry::instance().get(o.method);
  learning::TrainJob job;
  job.architecture = o.method;
  // Fine-tuning from the reference weights trains their preset unless told otherwise.
  job.preset = !o.preset.empty()        ? o.preset
               : o.init == "reference" ? learning::reference_ladder(o.method).preset
                                       : job.preset;
  learning::check_preset(arch, job.preset);
  if (o.data.empty()) throw ConfigError("--data DIR is required");
  job.protocol = parse_protocol(o.protocol);
  TrainSettings& s = job.settings;
  if (o.epochs > 0) s.epochs = o.epochs;
  if (o.batch > 0) s.batch_size = o.batch;
  if (o.lr > 0) s.learning_rate = o.lr;
  if (o.weight_decay >= 0) s.weight_decay = o.weight_decay;
  if (o.grad_clip >= 0) s.grad_clip_norm = o.grad_clip;
  if (!o.schedule.empty()) s.schedule = learning::parse_lr_schedule(o.schedule);
  if (!o.milestones.empty()) s.milestones = o.milestones;
  if (o.workers > 0) s.workers = o.workers;
  if (o.threads >= 0) s.threads = o.threads;
  if (!o.device.empty()) s.device = o.device;
  if (o.seed_given) s.seed = o.seed;
  if (o.max_train > 0) s.max_train_samples = o.max_train;
  if (o.max_val > 0) s.max_val_samples = o.max_val;
  if (o.loss_points > 0) s.loss_points = o.loss_points;
  if (o.no_augment) s.augment = false;
  job.options = learning::merge_options(o.config, o.set);
  const std::string resolved = learning::resolve_architecture_options(arch, job.options);
  if (!o.quiet) fmt::print("{} settings: {}\n", o.method, resolved);
  job.rgb_pretrained = o.rgb_pretrained;
  job.init_weights = o.init;
  job.resume = o.resume;
  job.train = open_all(o.data, "--data");
  job.val = open_all(o.val, "--val");
  return job;
}

void print_epoch(const learning::EpochStats& e) {
  fmt::print(
      "epoch {:3d}  lr {:.2e}  loss {:.4f}  val loss {:.4f}  val rot {:.3f}/{:.3f} deg  trans "
      "{:.2f}/{:.2f} cm (median/mean)  {:.1f} s  {:.1f} samples/s  data wait {:.1f}%\n",
      e.epoch, e.learning_rate, e.train_loss, e.val_loss, e.val.rot_deg_median, e.val.rot_deg_mean,
      e.val.trans_cm_median, e.val.trans_cm_mean, e.seconds, e.samples_per_second,
      100.0 * e.data_wait_fraction);
  std::fflush(stdout);
}

void print_notice(const std::string& text) {
  fmt::print("{}\n", text);
  std::fflush(stdout);
}

void print_result(const learning::TrainResult& r) {
  const auto& m = r.meta;
  if (r.already_complete) {
    fmt::print("{}: already trained ({} of {} epochs)\n", r.checkpoint.string(), m.epochs_done,
               m.epochs_planned);
  }
  fmt::print("checkpoint {} ({} {}, range {}, {} epochs)\n", r.checkpoint.string(), m.architecture,
             m.preset, m.range.label(), m.epochs_done);
  if (m.final_errors.n > 0) {
    fmt::print(
        "validation ({} samples): initial {:.3f} deg / {:.2f} cm -> {:.3f} deg / {:.2f} cm "
        "(medians); means {:.3f} deg / {:.2f} cm -> {:.3f} deg / {:.2f} cm\n",
        m.final_errors.n, m.initial.rot_deg_median, m.initial.trans_cm_median,
        m.final_errors.rot_deg_median, m.final_errors.trans_cm_median, m.initial.rot_deg_mean,
        m.initial.trans_cm_mean, m.final_errors.rot_deg_mean, m.final_errors.trans_cm_mean);
  }
}

void add_common(CLI::App& sub, const std::shared_ptr<TrainOptions>& o) {
  sub.add_option("--method", o->method, "Learned architecture: lccnet, regnet, calibnet")
      ->required();
  sub.add_option("--data", o->data, "Training dataset folder (repeatable): synthetic or KITTI")
      ->required();
  sub.add_option("--val", o->val, "Validation dataset folder (repeatable)");
  sub.add_option("--preset", o->preset,
                 fmt::format("Size preset: paper, small, lean (CPU-sized, as the reference "
                             "weights), tiny; LCCNet also lean-unpooled (default {}; with "
                             "--init reference, the reference's)",
                             learning::kDefaultPreset));
  sub.add_option("--protocol", o->protocol, "Decalibration protocol: uniform, magnitude, fixed")
      ->capture_default_str();
  sub.add_option("--epochs", o->epochs,
                 fmt::format("Epochs per network (default {})", TrainSettings{}.epochs));
  sub.add_option("--batch", o->batch,
                 fmt::format("Batch size (default {})", learning::kDefaultBatchSize));
  sub.add_option("--lr", o->lr,
                 fmt::format("Adam learning rate (default {})", TrainSettings{}.learning_rate));
  sub.add_option("--weight-decay", o->weight_decay,
                 fmt::format("Adam weight decay (default {})", TrainSettings{}.weight_decay));
  sub.add_option("--schedule", o->schedule,
                 fmt::format("LR schedule: constant, step, cosine (default {})",
                             learning::to_string(TrainSettings{}.schedule)));
  sub.add_option("--milestones", o->milestones,
                 "Step schedule: epochs where the LR is multiplied by 0.5 (e.g. 20,50,70)")
      ->delimiter(',');
  sub.add_option("--grad-clip", o->grad_clip,
                 fmt::format("Max gradient norm (0 = off; default {})",
                             TrainSettings{}.grad_clip_norm));
  sub.add_option("--config", o->config,
                 "YAML map of the architecture's settings (e.g. lambda_T: 0.5; see the "
                 "method's README)");
  sub.add_option("--set", o->set,
                 "key=value: one architecture setting (repeatable, after --config)");
  sub.add_option("--workers", o->workers,
                 fmt::format("Data loading threads (default {})", learning::kDefaultLoaderWorkers));
  sub.add_option("--threads", o->threads, "LibTorch threads (0 = default)");
  sub.add_option("--device", o->device, "cpu, cuda, cuda:N or auto");
  sub.add_option("--seed", o->seed, "Random seed")->each([o](const std::string&) {
    o->seed_given = true;
  });
  sub.add_option("--max-train-samples", o->max_train, "Samples per epoch (0 = all frames)");
  sub.add_option("--max-val-samples", o->max_val, "Validation samples (0 = all)");
  sub.add_option("--loss-points", o->loss_points, "Points per sample for the point loss");
  sub.add_flag("--no-augment", o->no_augment, "No colour jitter");
  sub.add_option("--rgb-pretrained", o->rgb_pretrained,
                 "ImageNet ResNet-18 state dict (torchvision keys) for the RGB branch");
  sub.add_option("--init", o->init,
                 "Start from this checkpoint's weights ('reference': the shipped reference "
                 "ladder's stage for --range, and its preset)");
  sub.add_flag("--resume", o->resume, "Continue an interrupted run exactly");
  sub.add_flag("--quiet", o->quiet, "No progress bar");
}

// The default ladder's ranges as --ranges takes them ("20deg/1.5m;10deg/1m;...").
std::string default_ranges_text() {
  std::string text;
  for (const auto& range : lccnet_ladder_ranges())
    text += (text.empty() ? "" : ";") + range.label();
  return text;
}

}  // namespace

CALIBENCH_COMMAND(
    "train", "Train one learned calibration network for one decalibration range",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<TrainOptions>();
      add_common(sub, o);
      sub.add_option("--range", o->range, "Decalibration range DEG,M (e.g. 10,1.0)")->required();
      sub.add_option("--out", o->out, "Checkpoint file (FILE.json, .optim, .csv beside it)")
          ->required();
      return [o] {
        learning::TrainJob job = make_job(*o);
        job.range = DecalibRange::parse(o->range);
        job.out = o->out;
        if (job.init_weights == "reference") {
          std::string chosen;
          job.init_weights = learning::reference_stage_for(
              learning::reference_ladder(o->method), job.range, &chosen);
          fmt::print("starting from {}: {}\n", chosen, job.init_weights.string());
        }
        ProgressBar bar("train " + job.range.label(), !o->quiet);
        learning::TrainCallbacks cb;
        cb.progress = bar.callback();
        cb.on_epoch = print_epoch;
        cb.notice = print_notice;
        const learning::TrainResult r = learning::train_network(job, cb);
        bar.finish();
        print_result(r);
        return 0;
      };
    });

CALIBENCH_COMMAND(
    "train-ladder",
    "Train a multi-range ladder (one network per range, by default LCCNet's five)",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<TrainOptions>();
      add_common(sub, o);
      sub.add_option("--ranges", o->ranges,
                     "Stage ranges DEG,M separated by ';' (default " + default_ranges_text() + ")");
      sub.add_option("--out", o->out, "Output folder (stageK_*.pt and ladder.json)")->required();
      return [o] {
        if (o->init == "reference") {
          throw ConfigError(
              "train-ladder --init reference: fine-tune each stage with `calibench train --init "
              "reference --range DEG,M` (it starts from the reference stage of that range), then "
              "join them with `calibench make-ladder`");
        }
        learning::LadderJob job;
        job.base = make_job(*o);
        if (!o->ranges.empty()) job.ranges = DecalibRange::parse_list(o->ranges);
        job.out_dir = o->out;
        job.resume = o->resume;
        auto bar = std::make_shared<std::unique_ptr<ProgressBar>>();
        learning::TrainCallbacks cb;
        cb.progress = [bar](std::size_t d, std::size_t t, const std::string& w) {
          if (*bar) (*bar)->update(d, t, w);
        };
        cb.on_epoch = print_epoch;
        cb.notice = print_notice;
        const auto r = learning::train_ladder(job, cb, [&](std::size_t k, std::size_t n) {
          if (*bar) (*bar)->finish();
          *bar = std::make_unique<ProgressBar>(
              fmt::format("stage {}/{} {}", k + 1, n, job.ranges[k].label()), !o->quiet);
        });
        if (*bar) (*bar)->finish();
        for (const auto& stage : r.stages) print_result(stage);
        fmt::print("ladder manifest {}\n", r.manifest.string());
        return 0;
      };
    });

}  // namespace calibench::cli
#endif
