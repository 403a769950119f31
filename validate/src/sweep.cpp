// Running a sweep (sweep.hpp: run_sweep): generate what is missing, resume the folder, then
// run the pending trials on parallel_for workers, one frame read per work unit, each record
// appended as it completes. The plan (trials, shards, seeds, the spec check) is
// sweep_plan.cpp's; merging shards is sweep_merge.cpp's.
#include "calibench/validate/sweep.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <future>
#include <map>
#include <mutex>
#include <set>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/parallel.hpp"
#include "calibench/core/random.hpp"
#include "calibench/core/version.hpp"
#include "calibench/methods/method.hpp"
#include "calibench/methods/refined.hpp"
#include "calibench/validate/generation.hpp"
#include "calibench/validate/metrics.hpp"
#include "calibench/validate/robustness.hpp"
#include "sweep_plan.hpp"

namespace calibench::validate {

using nlohmann::json;
using namespace detail;

namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

using VariantDatasets = std::vector<std::vector<std::unique_ptr<Dataset>>>;

// Synthetic data first: missing sequences, then one per value of a regenerate axis.
void generate_datasets(const SweepSpec& spec, int threads, const ProgressCallback& progress) {
  for (const auto& d : spec.datasets) {
    if (d.generate.is_null()) continue;
    const auto generate = [&](const json& settings_json, const fs::path& dir) {
      try {
        ensure_generated(settings_json, dir, threads, progress);
      } catch (const ConfigError& e) {
        throw ConfigError(fmt::format(
            "dataset '{}': cannot generate or reuse the sequence in {} ({}); a sequence written "
            "with other settings must be removed, or the dataset's path changed",
            d.label, dir.string(), e.what()));
      }
    };
    generate(d.generate, d.path);
    if (spec.robustness && spec.robustness->regenerate && varies(spec, d))
      for (double v : spec.robustness->values)
        generate(with_generator_param(d.generate, spec.robustness->parameter, v),
                 robustness_cache_dir(d.path, spec.robustness->parameter, v));
  }
}

// Regenerated variants: out[d][v], empty for datasets not on the axis.
VariantDatasets open_variant_datasets(const SweepSpec& spec,
                                      const std::vector<std::unique_ptr<Dataset>>& datasets,
                                      const DatasetOpener& opener) {
  VariantDatasets out(spec.datasets.size());
  if (!spec.robustness || !spec.robustness->regenerate) return out;
  for (std::size_t d = 0; d < spec.datasets.size(); ++d) {
    if (!varies(spec, spec.datasets[d])) continue;
    for (double v : spec.robustness->values) {
      auto ds = opener(robustness_cache_dir(spec.datasets[d].path, spec.robustness->parameter, v));
      ds->label = spec.datasets[d].label;
      if (ds->size() != datasets[d]->size())
        throw DataError(ds->root().string(), fmt::format("has {} frames, the base sequence {}",
                                                         ds->size(), datasets[d]->size()));
      out[d].push_back(std::move(ds));
    }
  }
  return out;
}

// Rewrites records.jsonl without a partial last line (left by a killed run), so appends
// start on a fresh line.
void repair_records(const fs::path& file) {
  if (!fs::exists(file)) return;
  const std::string text = read_file(file);
  if (text.empty() || text.back() == '\n') return;
  const std::size_t last = text.rfind('\n');
  write_file_atomic(file, last == std::string::npos ? std::string() : text.substr(0, last + 1));
}

struct SweepFolder {
  Manifest manifest;
  std::set<std::string> done_keys;  ///< trials already recorded
};

// Resume: the folder must hold the same spec and shard; its records must all be trials of
// this sweep. Writes this run's manifest (not complete) and returns it with the done keys.
SweepFolder open_sweep_folder(const fs::path& out_dir, const fs::path& records_path,
                              const SweepSpec& spec, const json& spec_json, const Shard& shard,
                              const std::vector<Trial>& trials) {
  SweepFolder folder;
  Manifest& manifest = folder.manifest;
  const std::optional<std::string> shard_label =
      shard.whole() ? std::nullopt : std::optional<std::string>(shard.label());
  if (fs::exists(out_dir / "manifest.json")) {
    manifest = read_manifest(out_dir);
    if (manifest.spec != spec_json)
      throw ConfigError(
          fmt::format("{}: this folder holds a sweep of a different spec; use a new --out folder",
                      out_dir.string()));
    if (manifest.shard != shard_label)
      throw ConfigError(fmt::format("{}: this folder holds shard {}, not {}", out_dir.string(),
                                    manifest.shard.value_or("(whole sweep)"),
                                    shard_label.value_or("(whole sweep)")));
  } else {
    manifest.started_utc = utc_now();
  }
  manifest.calibench_version = version();
  manifest.spec = spec_json;
  manifest.seed = spec.seed;
  manifest.machine = machine_description();
  manifest.finished_utc.reset();
  manifest.complete = false;
  manifest.shard = shard_label;
  manifest.n_trials_expected = trials.size();
  fs::create_directories(out_dir);
  repair_records(records_path);
  std::set<std::string> expected;
  for (const auto& t : trials) expected.insert(t.key);
  for (const auto& r : read_records(records_path)) {
    if (!expected.count(r.key))
      throw DataError(records_path.string(),
                      fmt::format("holds key '{}', which this sweep does not have", r.key));
    folder.done_keys.insert(r.key);
  }
  write_manifest(out_dir, manifest);
  return folder;
}

// A work unit: pending trials of one (dataset, varied value, frame), so a frame is read once.
struct Unit {
  std::vector<const Trial*> trials;
  std::string frame_key;
};

// The pending trials in units, split when there are too few to keep every worker busy.
std::vector<Unit> make_units(const std::vector<const Trial*>& pending, int threads) {
  std::vector<Unit> units;
  for (const Trial* t : pending) {
    const std::string fk = fmt::format("{}|{}|{}", t->dataset, t->variant, t->frame);
    if (units.empty() || units.back().frame_key != fk) units.push_back({{}, fk});
    units.back().trials.push_back(t);
  }
  const std::size_t want = 2 * static_cast<std::size_t>(threads);
  if (units.empty() || units.size() >= want) return units;
  const std::size_t per = std::max<std::size_t>(1, (pending.size() + want - 1) / want);
  std::vector<Unit> split;
  for (auto& u : units)
    for (std::size_t i = 0; i < u.trials.size(); i += per)
      split.push_back({std::vector<const Trial*>(
                           u.trials.begin() + static_cast<std::ptrdiff_t>(i),
                           u.trials.begin() +
                               static_cast<std::ptrdiff_t>(std::min(i + per, u.trials.size()))),
                       u.frame_key});
  return split;
}

// A trial's frame and, for joint methods, the frames that follow it.
struct FrameSet {
  Frame frame;
  std::vector<Frame> extra;
};

// Frames shared between the pieces of a unit, loaded once by whichever worker asks first and
// dropped when the last piece is done. With joint_frames > 1 a set also holds the frames that
// follow its own.
class FrameCache {
 public:
  FrameCache(const SweepSpec& spec, const std::vector<std::unique_ptr<Dataset>>& datasets,
             const VariantDatasets& variants, const std::vector<Unit>& units)
      : spec_(spec), datasets_(datasets), variants_(variants) {
    for (const auto& m : spec.methods)
      joint_frames_ = std::max(joint_frames_, static_cast<std::size_t>(m.joint_frames));
    for (const auto& u : units) ++entries_[u.frame_key].users;
  }

  std::shared_ptr<const FrameSet> get(const Trial& t, const std::string& fk) {
    std::promise<std::shared_ptr<const FrameSet>> promise;
    std::shared_future<std::shared_ptr<const FrameSet>> future;
    bool load = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      auto& entry = entries_[fk];
      if (!entry.frames.valid()) {
        entry.frames = promise.get_future().share();
        load = true;
      }
      future = entry.frames;
    }
    if (load) {
      try {
        promise.set_value(this->load(t));
      } catch (...) {
        promise.set_exception(std::current_exception());
      }
    }
    return future.get();
  }

  void release(const std::string& fk) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = entries_.find(fk);
    if (it != entries_.end() && --it->second.users <= 0) entries_.erase(it);
  }

 private:
  std::shared_ptr<const FrameSet> load(const Trial& t) const {
    const DatasetSpec& ds = spec_.datasets[t.dataset];
    const bool regenerated = t.variant >= 0 && spec_.robustness->regenerate;
    const Dataset& source = regenerated
                                ? *variants_[t.dataset][static_cast<std::size_t>(t.variant)]
                                : *datasets_[t.dataset];
    auto load_one = [&](std::size_t index) {
      Frame frame = source.load(index);
      frame.dataset = ds.label;
      if (t.variant >= 0 && !regenerated)
        frame = apply_load_time_param(
            frame, spec_.robustness->parameter, *varied_value(spec_, t.variant),
            mix_seed(spec_.seed, 0xF4A3E, fnv1a(ds.label + "|" + frame.id)));
      return frame;
    };
    auto set = std::make_shared<FrameSet>();
    const std::size_t index = ds.frames[t.frame];
    set->frame = load_one(index);
    for (const std::size_t k : joint_frame_indices(index, source.size(), joint_frames_)) {
      Frame extra = load_one(k);
      // One calibration printed with other digits (KITTI's object files) is the same
      // calibration: 1e-6 rad and 1e-6 m, far below any method's resolution.
      const PoseErrors d = pose_errors(extra.T_cam_lidar, set->frame.T_cam_lidar);
      if (!(d.rotation_deg * M_PI / 180.0 < 1e-6 && d.translation_cm * 1e-2 < 1e-6))
        throw DataError(ds.path.string(),
                        fmt::format("joint_frames: frame {} has another T_cam_lidar than "
                                    "frame {}; frames fitted jointly must share one "
                                    "extrinsic (one sequence, one calibration)",
                                    extra.id, set->frame.id));
      set->extra.push_back(std::move(extra));
    }
    return set;
  }

  struct Entry {
    std::shared_future<std::shared_ptr<const FrameSet>> frames;
    int users = 0;
  };
  const SweepSpec& spec_;
  const std::vector<std::unique_ptr<Dataset>>& datasets_;
  const VariantDatasets& variants_;
  std::size_t joint_frames_ = 1;
  std::mutex mutex_;
  std::map<std::string, Entry> entries_;
};

// The Context a method gets for trial `t` on `frames`.
methods::Context trial_context(const SweepSpec& spec, const Trial& t, const FrameSet& frames,
                               const DecalibRange& range, const fs::path& out_dir,
                               const SweepSettings& settings) {
  const MethodSpec& m = spec.methods[t.method];
  methods::Context context;
  context.seed = trial_method_seed(spec.seed, t.key);
  context.cancel = settings.cancel;
  // Each method entry's own logs (an external method's worker stderr) beside the records.
  context.log_dir = (out_dir / "logs" / m.label).string();
  // A method sees the range its T_init was drawn from only where the spec says so
  // (`knows_range: true`): otherwise it would know a bound on the answer.
  if (m.knows_range) {
    context.max_rotation_rad = range.max_rotation_rad;
    context.max_translation_m = range.max_translation_m;
  }
  const auto n_extra = static_cast<std::size_t>(m.joint_frames - 1);
  for (std::size_t i = 0; i < std::min(n_extra, frames.extra.size()); ++i)
    context.extra_frames.push_back(&frames.extra[i]);
  return context;
}

// The record of trial `t`: what ran, from where, and its errors at the end and per stage.
TrialRecord make_record(const SweepSpec& spec, const Trial& t, const Frame& frame,
                        const DecalibRange& range, DecalibProtocol protocol, const SE3& T_init,
                        const methods::Estimate& est) {
  const DatasetSpec& ds = spec.datasets[t.dataset];
  const SE3& T_gt = frame.T_cam_lidar;
  TrialRecord rec;
  rec.key = t.key;
  rec.dataset = ds.label;
  rec.domain = ds.domain;
  rec.frame = frame.id;
  rec.frame_index = ds.frames[t.frame];
  rec.method = spec.methods[t.method].label;
  rec.range = range.label();
  rec.range_rot_deg = range.max_rotation_rad * kRadToDeg;
  rec.range_trans_m = range.max_translation_m;
  rec.protocol = to_string(protocol);
  rec.trial = t.trial;
  rec.varied_param = varied_param(spec, t.variant);
  rec.varied_value = varied_value(spec, t.variant);
  rec.T_init = T_init;
  rec.T_est = est.T_est;
  rec.T_gt = T_gt;
  rec.ok = est.ok;
  rec.failure_reason = est.failure_reason;
  const PoseErrors e = pose_errors(est.T_est, T_gt);
  const PoseErrors e0 = pose_errors(T_init, T_gt);
  rec.rot_err_deg = e.rotation_deg;
  rec.trans_err_cm = e.translation_cm;
  rec.trans_diff_cm = e.translation_diff_cm;
  rec.axis_err = e.axis;
  rec.init_rot_err_deg = e0.rotation_deg;
  rec.init_trans_err_cm = e0.translation_cm;
  rec.init_trans_diff_cm = e0.translation_diff_cm;
  rec.seconds = est.seconds;
  rec.iterations = est.iterations;
  rec.converged = est.converged;
  for (const auto& s : est.stages) {
    const PoseErrors se = pose_errors(s.T_est, T_gt);
    rec.stages.push_back(
        {s.name, s.seconds, se.rotation_deg, se.translation_cm, se.translation_diff_cm, s.T_est});
  }
  rec.diagnostics = est.diagnostics;
  rec.provenance = est.provenance;
  return rec;
}

}  // namespace

SweepResult run_sweep(SweepSpec spec, const fs::path& out_dir, const SweepSettings& settings,
                      const ProgressCallback& progress, const DatasetOpener& opener_in) {
  const DatasetOpener opener = default_opener(opener_in);
  check_sweep_spec(spec, opener);
  generate_datasets(spec, settings.threads, progress);
  const std::vector<std::unique_ptr<Dataset>> datasets = open_datasets(spec, opener);
  const VariantDatasets variant_datasets = open_variant_datasets(spec, datasets, opener);

  std::vector<Trial> trials;
  for (Trial& t : enumerate_trials(spec, datasets))
    if (settings.shard.contains(t.key)) trials.push_back(std::move(t));

  SweepResult result;
  result.n_expected = trials.size();
  result.records_path = out_dir / "records.jsonl";
  result.summary_path = out_dir / "summary.json";
  SweepFolder folder = open_sweep_folder(out_dir, result.records_path, spec, spec_to_json(spec),
                                         settings.shard, trials);
  std::vector<const Trial*> pending;
  for (const auto& t : trials)
    if (!folder.done_keys.count(t.key)) pending.push_back(&t);
  result.n_skipped = trials.size() - pending.size();

  const int threads = resolve_threads(settings.threads);
  const std::vector<Unit> units = make_units(pending, threads);
  FrameCache frame_cache(spec, datasets, variant_datasets, units);

  std::mutex record_mutex;
  std::atomic<bool> stop{false};
  std::size_t n_run = 0, n_failed = 0;
  const std::size_t total = trials.size();
  if (progress) progress(result.n_skipped, total, "resuming");
  // One instance of each method per worker, made when the worker first needs it.
  std::vector<std::vector<std::unique_ptr<methods::Method>>> instances(
      static_cast<std::size_t>(parallel_workers(units.size(), threads)));
  for (auto& per_worker : instances) per_worker.resize(spec.methods.size());

  const auto run_unit = [&](const Unit& unit, int worker) {
    const std::shared_ptr<const FrameSet> frames =
        frame_cache.get(*unit.trials.front(), unit.frame_key);
    const Frame& frame = frames->frame;
    for (const Trial* t : unit.trials) {
      if (stop.load() || (settings.cancel && settings.cancel->load())) {
        stop = true;
        return;
      }
      const DecalibRange& range = spec.ranges[t->range];
      const DecalibProtocol protocol = spec.protocols[t->protocol];
      const MethodSpec& m = spec.methods[t->method];
      auto& method = instances[static_cast<std::size_t>(worker)][t->method];
      if (!method) method = methods::create_method(m.name, m.config, m.refine, m.refine_config);
      const DecalibrationSampler sampler(range, protocol, spec.seed);
      const SE3 T_init = sampler.perturb(
          frame.T_cam_lidar,
          trial_sample_index(spec.datasets[t->dataset].label, frame.id, range.label(), t->trial));
      const methods::Estimate est = methods::run_method(
          *method, frame, T_init, trial_context(spec, *t, *frames, range, out_dir, settings));
      // A cancel that came while the method ran may have cut it short (it sees
      // context.cancel): such a trial is not recorded, and runs again on resume.
      if (settings.cancel && settings.cancel->load()) {
        stop = true;
        return;
      }
      const TrialRecord rec = make_record(spec, *t, frame, range, protocol, T_init, est);
      const std::string line = to_json(rec).dump();

      std::lock_guard<std::mutex> lock(record_mutex);
      // After the test hook fired nothing more is recorded, as if the process had died.
      if (stop.load()) return;
      append_line(result.records_path, line);
      ++n_run;
      if (!rec.ok) ++n_failed;
      if (progress)
        progress(result.n_skipped + n_run, total,
                 fmt::format("{} {} {}", rec.method, rec.dataset, rec.frame));
      if (settings.abort_after_trials > 0 && n_run >= settings.abort_after_trials) stop = true;
    }
  };
  parallel_for(units.size(), threads, [&](std::size_t u, int worker) {
    if (stop.load()) return;
    try {
      run_unit(units[u], worker);
    } catch (...) {
      stop = true;  // the other workers record nothing more; parallel_for rethrows this
      throw;
    }
    frame_cache.release(units[u].frame_key);
  });

  result.n_run = n_run;
  result.n_failed = n_failed;
  result.complete = result.n_skipped + n_run == result.n_expected;
  result.aborted = !result.complete;
  Manifest& manifest = folder.manifest;
  if (result.complete) {
    manifest.complete = true;
    manifest.finished_utc = utc_now();
  }
  // What each method said ran (an external worker's name and version), over every record of
  // the folder, so a resumed sweep keeps the earlier runs' too.
  manifest.method_provenance = gather_method_provenance(read_records(result.records_path));
  write_manifest(out_dir, manifest);
  write_summary(out_dir, summarize_folder(out_dir));
  return result;
}

}  // namespace calibench::validate
