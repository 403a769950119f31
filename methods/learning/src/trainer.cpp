#include "calibench/learning/trainer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/version.hpp"
#include "calibench/learning/architecture.hpp"
#include "calibench/learning/device.hpp"
#include "calibench/learning/pretrained.hpp"

namespace calibench::learning {

namespace {

constexpr std::uint64_t kTorchSeedStream = 0x70c4;
constexpr const char* kCsvHeader =
    "epoch,learning_rate,train_loss,val_loss,val_rot_deg_mean,val_rot_deg_median,"
    "val_trans_cm_mean,val_trans_cm_median,seconds,data_wait_fraction,samples_per_second";

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double mean(const std::vector<double>& v) {
  if (v.empty()) return 0.0;
  double s = 0.0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

double learning_rate_at(const TrainSettings& s, int epoch) {
  switch (s.schedule) {
    case LrSchedule::kConstant:
      return s.learning_rate;
    case LrSchedule::kStep: {
      int passed = 0;
      for (int m : s.milestones) passed += epoch >= m ? 1 : 0;
      return s.learning_rate * std::pow(s.lr_gamma, passed);
    }
    case LrSchedule::kCosine: {
      const double x = s.epochs <= 1 ? 0.0 : static_cast<double>(epoch) / (s.epochs - 1);
      return s.min_learning_rate +
             0.5 * (s.learning_rate - s.min_learning_rate) * (1.0 + std::cos(M_PI * x));
    }
  }
  return s.learning_rate;
}

// What a resume under another epoch count does to the schedule, in words.
std::string changed_plan_notice(const fs::path& out, const CheckpointMeta& meta,
                                const TrainSettings& s) {
  std::string text = fmt::format(
      "resuming {} after epoch {}: it was planned for {} epochs, this run plans {}", out.string(),
      meta.epochs_done, meta.epochs_planned, s.epochs);
  if (s.schedule != LrSchedule::kCosine) return text + " (the " + to_string(s.schedule) +
                                                " schedule does not depend on the total)";
  TrainSettings before = s;
  before.epochs = meta.epochs_planned;
  return text + fmt::format(
                    "; the cosine schedule now spans {} epochs, so epoch {} runs at {:.3g} "
                    "instead of {:.3g} (a warm restart when the plan grows)",
                    s.epochs, meta.epochs_done + 1, learning_rate_at(s, meta.epochs_done),
                    learning_rate_at(before, meta.epochs_done));
}

void check_job(const TrainJob& job) {
  const auto& s = job.settings;
  if (job.out.empty()) throw ConfigError("train: no output checkpoint path given");
  if (job.train.empty()) throw ConfigError("train: no training data given");
  if (s.epochs <= 0) throw ConfigError("train: epochs must be at least 1");
  if (s.batch_size == 0) throw ConfigError("train: batch size must be at least 1");
  if (!(s.learning_rate > 0.0)) throw ConfigError("train: learning rate must be positive");
  if (s.weight_decay < 0.0) throw ConfigError("train: weight decay must be >= 0");
  if (s.grad_clip_norm < 0.0) throw ConfigError("train: grad_clip_norm must be >= 0");
  if (s.workers < 1) throw ConfigError("train: at least one loading worker is needed");
  if (!(job.range.max_rotation_rad > 0.0) && !(job.range.max_translation_m > 0.0)) {
    throw ConfigError("train: the decalibration range is zero");
  }
  if (!job.rgb_pretrained.empty() && !job.init_weights.empty()) {
    throw ConfigError("train: give either rgb_pretrained or init_weights, not both");
  }
}

std::string csv_row(const EpochStats& e) {
  return fmt::format("{},{:.6g},{:.6f},{:.6f},{:.4f},{:.4f},{:.4f},{:.4f},{:.2f},{:.4f},{:.3f}",
                     e.epoch, e.learning_rate, e.train_loss, e.val_loss, e.val.rot_deg_mean,
                     e.val.rot_deg_median, e.val.trans_cm_mean, e.val.trans_cm_median, e.seconds,
                     e.data_wait_fraction, e.samples_per_second);
}

fs::path csv_path(const fs::path& checkpoint) {
  return checkpoint.string() + ".csv";
}

/// Keep the header and the rows of epochs <= done (a crash between checkpoint and log, or a
/// log written past the checkpoint, must not leave duplicate or orphan rows).
void truncate_csv(const fs::path& file, int done) {
  std::string kept = std::string(kCsvHeader) + "\n";
  if (fs::exists(file)) {
    std::istringstream in(read_file(file));
    std::string line;
    std::getline(in, line);  // header
    const auto fields = [](const std::string& l) { return std::count(l.begin(), l.end(), ','); };
    const auto expected = fields(kCsvHeader);
    while (std::getline(in, line)) {
      // A row cut short by a kill ("1" of "12,...") is not a row of epoch 1.
      if (line.empty() || fields(line) != expected) continue;
      const int epoch = std::atoi(line.substr(0, line.find(',')).c_str());
      if (epoch >= 1 && epoch <= done) kept += line + "\n";
    }
  }
  write_file_atomic(file, kept);
}

}  // namespace

std::string to_string(LrSchedule schedule) {
  switch (schedule) {
    case LrSchedule::kConstant:
      return "constant";
    case LrSchedule::kStep:
      return "step";
    case LrSchedule::kCosine:
      return "cosine";
  }
  return "?";
}

LrSchedule parse_lr_schedule(const std::string& name) {
  if (name == "constant") return LrSchedule::kConstant;
  if (name == "step") return LrSchedule::kStep;
  if (name == "cosine") return LrSchedule::kCosine;
  throw ConfigError("unknown LR schedule '" + name + "': expected constant, step or cosine");
}

std::string TrainSettings::to_json() const {
  nlohmann::json j = {{"epochs", epochs},
                      {"batch_size", batch_size},
                      {"learning_rate", learning_rate},
                      {"weight_decay", weight_decay},
                      {"schedule", learning::to_string(schedule)},
                      {"milestones", milestones},
                      {"lr_gamma", lr_gamma},
                      {"min_learning_rate", min_learning_rate},
                      {"grad_clip_norm", grad_clip_norm},
                      {"workers", workers},
                      {"prefetch_batches", prefetch_batches},
                      {"max_train_samples", max_train_samples},
                      {"max_val_samples", max_val_samples},
                      {"seed", seed},
                      {"device", device},
                      {"threads", threads},
                      {"augment", augment},
                      {"loss_points", loss_points},
                      {"validation_epoch", validation_epoch}};
  return j.dump();
}

double rotation_error_deg(const SE3& T_est, const SE3& T_gt) {
  return calibration_error(T_est, T_gt).rotation_rad * 180.0 / M_PI;
}

double translation_error_cm(const SE3& T_est, const SE3& T_gt) {
  // |t(E)|, E = T_est T_gt^-1: the papers' metric, the same as the validator's.
  return calibration_error(T_est, T_gt).translation_m * 100.0;
}

ErrorSummary summarize_errors(const std::vector<double>& rot_deg,
                              const std::vector<double>& trans_cm) {
  ErrorSummary e;
  e.n = rot_deg.size();
  e.rot_deg_mean = mean(rot_deg);
  e.rot_deg_median = median(rot_deg);
  e.trans_cm_mean = mean(trans_cm);
  e.trans_cm_median = median(trans_cm);
  return e;
}

Evaluation evaluate_network(CalibrationNet& net, const CalibrationDataset& data,
                            const LoaderSettings& loader_settings, std::uint64_t epoch,
                            const torch::Device& device) {
  const bool was_training = net.is_training();
  net.eval();
  torch::NoGradGuard no_grad;
  LoaderSettings ls = loader_settings;
  ls.shuffle = false;
  ls.drop_last = false;
  BatchLoader loader(data, ls, epoch);
  std::vector<double> rot, trans, rot0, trans0;
  double loss_sum = 0.0;
  std::size_t n = 0;
  while (auto batch = loader.next()) {
    const Batch b = batch->to(device);
    const Prediction pred = net.forward(b.rgb, b.lidar);
    const LossTerms loss = net.loss(pred, b.target);
    loss_sum += loss.total.item<double>() * static_cast<double>(b.size());
    const auto t_cpu = pred.translation.to(torch::kCPU);
    const auto q_cpu = pred.rotation.to(torch::kCPU);
    for (std::size_t i = 0; i < b.size(); ++i) {
      const auto ii = static_cast<std::int64_t>(i);
      const SE3 T_est = correction_to_se3(t_cpu[ii], q_cpu[ii]) * b.T_init[i];
      rot.push_back(rotation_error_deg(T_est, b.T_gt[i]));
      trans.push_back(translation_error_cm(T_est, b.T_gt[i]));
      rot0.push_back(rotation_error_deg(b.T_init[i], b.T_gt[i]));
      trans0.push_back(translation_error_cm(b.T_init[i], b.T_gt[i]));
    }
    n += b.size();
  }
  if (was_training) net.train();
  Evaluation ev;
  ev.errors = summarize_errors(rot, trans);
  ev.initial = summarize_errors(rot0, trans0);
  ev.loss = n == 0 ? 0.0 : loss_sum / static_cast<double>(n);
  return ev;
}

namespace {

TrainingDataSettings training_data_settings(const TrainJob& job, const Architecture& arch,
                                            const std::string& options) {
  const TrainSettings& s = job.settings;
  TrainingDataSettings d;
  d.range = job.range;
  d.protocol = job.protocol;
  d.seed = s.seed;
  d.augment = s.augment;
  d.loss_points = s.loss_points;
  d.gt_depth = arch.needs_gt_depth;
  d.preprocess = preprocess_settings(arch, job.preset, options);
  return d;
}

// --resume continues only the run it was: the same range, protocol, seed and settings.
void check_resumable(const CheckpointMeta& old, const TrainJob& job, const std::string& options) {
  const TrainSettings& s = job.settings;
  std::string why;
  if (old.range.label() != job.range.label()) why += " range " + old.range.label();
  if (old.protocol != job.protocol) why += " protocol " + calibench::to_string(old.protocol);
  if (old.seed != s.seed) why += fmt::format(" seed {}", old.seed);
  if (nlohmann::json::parse(old.architecture_options) != nlohmann::json::parse(options)) {
    why += " settings " + old.architecture_options;
  }
  if (!why.empty()) {
    throw ConfigError(
        fmt::format("--resume: {} was trained with{}; this run asks for range {}, "
                    "protocol {}, seed {}, settings {}",
                    job.out.string(), why, job.range.label(), calibench::to_string(job.protocol),
                    s.seed, options));
  }
}

// The metadata of a run that starts afresh (not resumed).
CheckpointMeta fresh_meta(const TrainJob& job, const Architecture& arch, const std::string& options,
                          int in_w, int in_h, const CalibrationDataset& train_data,
                          const CalibrationDataset* val_data) {
  CheckpointMeta meta;
  meta.architecture = arch.name;
  meta.preset = job.preset;
  meta.input_width = in_w;
  meta.input_height = in_h;
  meta.range = job.range;
  meta.protocol = job.protocol;
  meta.seed = job.settings.seed;
  meta.architecture_options = options;
  meta.training_data = train_data.describe();
  if (val_data) meta.validation_data = val_data->describe();
  return meta;
}

LoaderSettings train_loader_settings(const TrainSettings& s, std::size_t train_size) {
  LoaderSettings l;
  l.batch_size = s.batch_size;
  l.workers = s.workers;
  l.queue_batches = s.prefetch_batches;
  l.shuffle = true;
  l.drop_last = train_size >= s.batch_size;
  l.max_samples = s.max_train_samples;
  return l;
}

// Where an epoch's batches stand in the whole run, for the progress callback.
struct BatchProgress {
  const TrainCallbacks& callbacks;
  std::size_t batches_per_epoch, total_batches;
  const std::string& last_val;  ///< the last validation's errors, shown beside the loss
};

// What one epoch's training pass saw.
struct EpochPass {
  double loss_sum = 0.0;  ///< the loss summed over samples
  std::size_t samples = 0;
  double wait_seconds = 0.0;  ///< spent waiting for the data loader
};

// One pass over the training data at the optimizer's current learning rate.
EpochPass train_epoch(CalibrationNet& net, torch::optim::Adam& optimizer,
                      const CalibrationDataset& train_data, const LoaderSettings& train_loader,
                      const TrainSettings& s, int epoch, const torch::Device& device,
                      const BatchProgress& progress) {
  torch::manual_seed(mix_seed(s.seed, kTorchSeedStream, static_cast<std::uint64_t>(epoch) + 1));
  net.train();
  BatchLoader loader(train_data, train_loader, static_cast<std::uint64_t>(epoch));
  EpochPass pass;
  std::size_t batch_index = 0;
  while (auto batch = loader.next()) {
    const Batch b = batch->to(device);
    const Prediction pred = net.forward(b.rgb, b.lidar);
    const LossTerms loss = net.loss(pred, b.target);
    optimizer.zero_grad();
    loss.total.backward();
    if (s.grad_clip_norm > 0.0)
      torch::nn::utils::clip_grad_norm_(net.parameters(), s.grad_clip_norm);
    optimizer.step();
    const double l = loss.total.item<double>();
    if (!std::isfinite(l)) {
      throw Error(fmt::format("train: the loss became {} in epoch {} (lower the learning rate)", l,
                              epoch + 1));
    }
    pass.loss_sum += l * static_cast<double>(b.size());
    pass.samples += b.size();
    ++batch_index;
    if (progress.callbacks.progress) {
      progress.callbacks.progress(
          static_cast<std::size_t>(epoch) * progress.batches_per_epoch + batch_index,
          progress.total_batches,
          fmt::format("epoch {}/{} loss {:.4f} {}", epoch + 1, s.epochs,
                      pass.loss_sum / static_cast<double>(pass.samples), progress.last_val));
    }
  }
  pass.wait_seconds = loader.wait_seconds();
  return pass;
}

}  // namespace

TrainResult train_network(const TrainJob& job, const TrainCallbacks& callbacks) {
  check_job(job);
  const TrainSettings& s = job.settings;
  const Architecture& arch = ArchitectureRegistry::instance().get(job.architecture);
  check_preset(arch, job.preset);
  const std::string options = resolve_architecture_options(arch, job.options);
  const torch::Device device = select_device(s.device);
  set_torch_threads(s.threads);

  const TrainingDataSettings data_settings = training_data_settings(job, arch, options);
  const CalibrationDataset train_data(job.train, data_settings);
  std::unique_ptr<CalibrationDataset> val_data;
  if (!job.val.empty()) {
    TrainingDataSettings v = data_settings;
    v.augment = false;
    val_data = std::make_unique<CalibrationDataset>(job.val, v);
  }

  // Same seed, same initial weights.
  torch::manual_seed(mix_seed(s.seed, kTorchSeedStream));
  std::shared_ptr<CalibrationNet> net = create_network(arch, job.preset, job.options);
  net->to(device);
  torch::optim::Adam optimizer(
      net->parameters(), torch::optim::AdamOptions(s.learning_rate).weight_decay(s.weight_decay));

  TrainResult result;
  result.checkpoint = job.out;
  CheckpointMeta& meta = result.meta;
  const int in_w = data_settings.preprocess.input_width;
  const int in_h = data_settings.preprocess.input_height;
  bool resumed = false;
  const std::optional<CheckpointMeta> resume_meta =
      job.resume ? read_resume_meta(job.out) : std::nullopt;
  if (resume_meta) {
    check_resumable(*resume_meta, job, options);
    meta = load_training_state(job.out, *net, in_w, in_h, optimizer);
    result.start_epoch = meta.epochs_done;
    resumed = true;
    if (callbacks.notice && meta.epochs_planned != s.epochs && meta.epochs_done < s.epochs)
      callbacks.notice(changed_plan_notice(job.out, meta, s));
  } else if (!job.init_weights.empty()) {
    load_checkpoint(job.init_weights, *net, in_w, in_h);
  } else if (!job.rgb_pretrained.empty()) {
    if (!arch.load_rgb_pretrained) {
      throw ConfigError("architecture '" + arch.name + "' has no pretrained RGB loader");
    }
    arch.load_rgb_pretrained(*net, job.rgb_pretrained);
  }
  if (!resumed) meta = fresh_meta(job, arch, options, in_w, in_h, train_data, val_data.get());
  meta.epochs_planned = s.epochs;
  meta.calibench_version = calibench::version();
  meta.torch_version = TORCH_VERSION;
  meta.settings_json = s.to_json();
  truncate_csv(csv_path(job.out), result.start_epoch);
  if (result.start_epoch >= s.epochs) {
    result.already_complete = true;
    return result;
  }

  const LoaderSettings train_loader = train_loader_settings(s, train_data.size());
  LoaderSettings val_loader = train_loader;
  val_loader.shuffle = false;
  val_loader.drop_last = false;
  val_loader.max_samples = s.max_val_samples;

  const std::size_t n_train = s.max_train_samples > 0
                                  ? std::min(s.max_train_samples, train_data.size())
                                  : train_data.size();
  const std::size_t batches_per_epoch =
      train_loader.drop_last ? n_train / s.batch_size : (n_train + s.batch_size - 1) / s.batch_size;
  std::string last_val = "val -";
  const BatchProgress progress{callbacks, batches_per_epoch,
                               batches_per_epoch * static_cast<std::size_t>(s.epochs), last_val};

  if (val_data && !resumed) {
    const Evaluation ev = evaluate_network(*net, *val_data, val_loader, s.validation_epoch, device);
    meta.initial = ev.initial;
    meta.final_errors = ev.initial;
  }

  for (int epoch = result.start_epoch; epoch < s.epochs; ++epoch) {
    const auto start = std::chrono::steady_clock::now();
    const double lr = learning_rate_at(s, epoch);
    for (auto& group : optimizer.param_groups()) {
      static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
    }
    const EpochPass pass =
        train_epoch(*net, optimizer, train_data, train_loader, s, epoch, device, progress);
    const double train_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EpochStats stats;
    stats.epoch = epoch + 1;
    stats.learning_rate = lr;
    stats.train_loss = pass.samples == 0 ? 0.0 : pass.loss_sum / static_cast<double>(pass.samples);
    stats.data_wait_fraction = train_seconds > 0.0 ? pass.wait_seconds / train_seconds : 0.0;
    stats.samples_per_second =
        train_seconds > 0.0 ? static_cast<double>(pass.samples) / train_seconds : 0.0;
    if (val_data) {
      const Evaluation ev =
          evaluate_network(*net, *val_data, val_loader, s.validation_epoch, device);
      stats.val_loss = ev.loss;
      stats.val = ev.errors;
      meta.final_errors = ev.errors;
      last_val = fmt::format("val {:.2f}deg/{:.1f}cm", ev.errors.rot_deg_median,
                             ev.errors.trans_cm_median);
    }
    stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    meta.epochs_done = epoch + 1;
    meta.created_utc = utc_timestamp();
    // The row first: a kill before the state is saved resumes this epoch again and
    // truncate_csv drops the row; after, FILE.optim and the rows agree.
    append_line(csv_path(job.out), csv_row(stats));
    save_training_state(job.out, *net, meta, optimizer);
    result.epochs.push_back(stats);
    if (callbacks.on_epoch) callbacks.on_epoch(stats);
  }
  return result;
}

}  // namespace calibench::learning
