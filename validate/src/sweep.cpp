#include "calibench/validate/sweep.hpp"

#include <algorithm>
#include <cmath>
#include <future>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/version.hpp"
#include "calibench/methods/method.hpp"
#include "calibench/methods/refined.hpp"
#include "calibench/validate/generation.hpp"
#include "calibench/validate/metrics.hpp"
#include "calibench/validate/robustness.hpp"

namespace calibench::validate {

using nlohmann::json;

namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

// FNV-1a, 64 bit: a stable string hash (std::hash is not specified across platforms).
std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

// A trial's frame and, for joint methods, the frames that follow it.
struct FrameSet {
  Frame frame;
  std::vector<Frame> extra;
};

// Dataset indices of the n - 1 frames fitted with frame `index` (of `size`): the ones after
// it, then the ones before it where the dataset ends.
std::vector<std::size_t> joint_frame_indices(std::size_t index, std::size_t size, std::size_t n) {
  std::vector<std::size_t> out;
  for (std::size_t k = index + 1; k < size && out.size() + 1 < n; ++k) out.push_back(k);
  for (std::size_t k = index; k-- > 0 && out.size() + 1 < n;) out.push_back(k);
  return out;
}

// One trial to run, by indices into the spec.
struct Trial {
  std::size_t dataset = 0;
  int variant = -1;       // index into robustness values, -1 without an axis
  std::size_t frame = 0;  // index into DatasetSpec::frames
  std::size_t range = 0;
  std::size_t protocol = 0;
  int trial = 0;
  std::size_t method = 0;
  std::string key;
};

bool varies(const SweepSpec& spec, const DatasetSpec& d) {
  if (!spec.robustness) return false;
  const auto& labels = spec.robustness->datasets;
  if (labels.empty()) return spec.robustness->regenerate ? !d.generate.is_null() : true;
  return std::find(labels.begin(), labels.end(), d.label) != labels.end();
}

std::optional<std::string> varied_param(const SweepSpec& spec, int variant) {
  if (variant < 0) return std::nullopt;
  return to_string(spec.robustness->parameter);
}
std::optional<double> varied_value(const SweepSpec& spec, int variant) {
  if (variant < 0) return std::nullopt;
  return spec.robustness->values[static_cast<std::size_t>(variant)];
}

// Every trial of the spec in a fixed order: dataset, varied value, frame, range, protocol,
// trial, method. The methods of one input sit side by side.
std::vector<Trial> enumerate_trials(const SweepSpec& spec,
                                    const std::vector<std::unique_ptr<Dataset>>& datasets) {
  std::vector<Trial> out;
  for (std::size_t d = 0; d < spec.datasets.size(); ++d) {
    const DatasetSpec& ds = spec.datasets[d];
    std::vector<int> variants{-1};
    if (varies(spec, ds)) {
      variants.clear();
      for (std::size_t v = 0; v < spec.robustness->values.size(); ++v)
        variants.push_back(static_cast<int>(v));
    }
    for (int v : variants) {
      const std::string varied = varied_label(varied_param(spec, v), varied_value(spec, v));
      for (std::size_t f = 0; f < ds.frames.size(); ++f) {
        const std::string frame_id = datasets[d]->frame_id(ds.frames[f]);
        for (std::size_t r = 0; r < spec.ranges.size(); ++r)
          for (std::size_t p = 0; p < spec.protocols.size(); ++p)
            for (int t = 0; t < spec.trials_per_frame; ++t)
              for (std::size_t m = 0; m < spec.methods.size(); ++m) {
                if (!spec.methods[m].runs_at(r)) continue;
                Trial tr{d, v, f, r, p, t, m, {}};
                tr.key = trial_key(ds.label, frame_id, spec.methods[m].label,
                                   spec.ranges[r].label(), to_string(spec.protocols[p]), varied, t);
                out.push_back(std::move(tr));
              }
      }
    }
  }
  return out;
}

std::vector<std::unique_ptr<Dataset>> open_datasets(const SweepSpec& spec,
                                                    const DatasetOpener& opener) {
  std::vector<std::unique_ptr<Dataset>> out;
  for (const auto& d : spec.datasets) {
    auto ds = opener(d.path);
    ds->label = d.label;
    out.push_back(std::move(ds));
  }
  return out;
}

DatasetOpener default_opener(const DatasetOpener& opener) {
  if (opener) return opener;
  return [](const fs::path& p) { return open_dataset(p); };
}

// Whether a dataset is generated before the sweep (it has settings and no finished sequence).
bool to_generate(const DatasetSpec& d) {
  return !d.generate.is_null() && !fs::exists(d.path / "manifest.json");
}

void check_dataset_frames(DatasetSpec& d, std::size_t n) {
  if (d.explicit_frames) {
    for (std::size_t i : d.frames)
      if (i >= n)
        throw DataError(d.path.string(),
                        fmt::format("dataset '{}': frame index {} selected but it has {} frames",
                                    d.label, i, n));
  } else {
    d.frames.clear();
    if (d.first >= n && n > 0)
      throw DataError(
          d.path.string(),
          fmt::format("dataset '{}': frames.first = {} but it has {} frames", d.label, d.first, n));
    for (std::size_t i = d.first; i < n; i += d.step) {
      if (d.count > 0 && d.frames.size() >= d.count) break;
      d.frames.push_back(i);
    }
  }
  if (d.frames.empty())
    throw DataError(d.path.string(), fmt::format("dataset '{}': no frames selected", d.label));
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

}  // namespace

std::string Shard::label() const {
  return fmt::format("{}/{}", index, count);
}

Shard Shard::parse(const std::string& text) {
  Shard s;
  char slash = 0;
  std::string rest;
  std::istringstream in(text);
  if (!(in >> s.index >> slash >> s.count) || slash != '/' || (in >> rest) || s.count < 1 ||
      s.index < 1 || s.index > s.count)
    throw ConfigError(fmt::format("--shard '{}': expected K/N with 1 <= K <= N", text));
  return s;
}

bool Shard::contains(const std::string& key) const {
  return count <= 1 ||
         static_cast<int>(fnv1a(key) % static_cast<std::uint64_t>(count)) == index - 1;
}

std::uint64_t trial_sample_index(const std::string& dataset, const std::string& frame,
                                 const std::string& range, int trial) {
  return mix_seed(fnv1a(dataset + "|" + frame + "|" + range), 0x7121A1,
                  static_cast<std::uint64_t>(trial));
}

std::uint64_t trial_method_seed(std::uint64_t spec_seed, const std::string& key) {
  return mix_seed(spec_seed, 0x3E7D0D, fnv1a(key));
}

void check_sweep_spec(SweepSpec& spec, const DatasetOpener& opener_in) {
  const DatasetOpener opener = default_opener(opener_in);
  for (auto& d : spec.datasets) {
    if (to_generate(d)) {
      check_dataset_frames(d, generated_frame_count(d.generate));
      continue;
    }
    std::unique_ptr<Dataset> ds;
    try {
      ds = opener(d.path);
    } catch (const DataError&) {
      throw;
    } catch (const std::exception& e) {
      throw DataError(d.path.string(), fmt::format("dataset '{}': {}", d.label, e.what()));
    }
    if (!ds) throw DataError(d.path.string(), fmt::format("dataset '{}' did not open", d.label));
    check_dataset_frames(d, ds->size());
  }
  for (const auto& m : spec.methods) {
    try {
      // The factories reject unknown keys and bad weights (the refiner's as well).
      methods::create_method(m.name, m.config, m.refine, m.refine_config);
    } catch (const ConfigError& e) {
      throw ConfigError(
          fmt::format("{}: method '{}': {}", spec.source.string(), m.label, e.what()));
    } catch (const DataError&) {
      throw;
    } catch (const std::exception& e) {
      throw ConfigError(fmt::format("{}: method '{}' cannot be created: {}", spec.source.string(),
                                    m.label, e.what()));
    }
  }
  if (spec.robustness && spec.robustness->regenerate) {
    if (!generator_available())
      throw ConfigError(fmt::format(
          "{}: robustness mode 'regenerate' needs the render module's generate_sequence; this "
          "build has none",
          spec.source.string()));
    for (const auto& d : spec.datasets)
      if (varies(spec, d) && d.generate.is_null())
        throw ConfigError(fmt::format(
            "{}: dataset '{}' is on a regenerate robustness axis but has no 'generate' block",
            spec.source.string(), d.label));
  }
  if (spec.robustness) {
    bool any = false;
    for (const auto& d : spec.datasets) any = any || varies(spec, d);
    if (!any)
      throw ConfigError(
          fmt::format("{}: the robustness axis applies to no dataset", spec.source.string()));
  }
}

void check_sweep_spec(SweepSpec& spec) {
  check_sweep_spec(spec, DatasetOpener{});
}

SweepResult run_sweep(SweepSpec spec, const fs::path& out_dir, const SweepSettings& settings,
                      const ProgressCallback& progress, const DatasetOpener& opener_in) {
  const DatasetOpener opener = default_opener(opener_in);
  check_sweep_spec(spec, opener);
  // Synthetic data first: missing sequences, then one per value of a regenerate axis.
  const int gen_threads = settings.threads;
  for (const auto& d : spec.datasets) {
    if (d.generate.is_null()) continue;
    const auto generate = [&](const json& settings_json, const fs::path& dir) {
      try {
        ensure_generated(settings_json, dir, gen_threads, progress);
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
  const std::vector<std::unique_ptr<Dataset>> datasets = open_datasets(spec, opener);
  // Regenerated variants: variant_datasets[d][v], empty for datasets not on the axis.
  std::vector<std::vector<std::unique_ptr<Dataset>>> variant_datasets(spec.datasets.size());
  if (spec.robustness && spec.robustness->regenerate)
    for (std::size_t d = 0; d < spec.datasets.size(); ++d) {
      if (!varies(spec, spec.datasets[d])) continue;
      for (double v : spec.robustness->values) {
        auto ds =
            opener(robustness_cache_dir(spec.datasets[d].path, spec.robustness->parameter, v));
        ds->label = spec.datasets[d].label;
        if (ds->size() != datasets[d]->size())
          throw DataError(ds->root().string(), fmt::format("has {} frames, the base sequence {}",
                                                           ds->size(), datasets[d]->size()));
        variant_datasets[d].push_back(std::move(ds));
      }
    }
  const json spec_json = spec_to_json(spec);

  std::vector<Trial> trials;
  for (Trial& t : enumerate_trials(spec, datasets))
    if (settings.shard.contains(t.key)) trials.push_back(std::move(t));

  SweepResult result;
  result.n_expected = trials.size();
  result.records_path = out_dir / "records.jsonl";
  result.summary_path = out_dir / "summary.json";

  // Resume: the folder must hold the same spec and shard; completed keys are skipped.
  Manifest manifest;
  const std::optional<std::string> shard_label =
      settings.shard.whole() ? std::nullopt : std::optional<std::string>(settings.shard.label());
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
  repair_records(result.records_path);
  std::set<std::string> done_keys;
  {
    std::set<std::string> expected;
    for (const auto& t : trials) expected.insert(t.key);
    for (const auto& r : read_records(result.records_path)) {
      if (!expected.count(r.key))
        throw DataError(result.records_path.string(),
                        fmt::format("holds key '{}', which this sweep does not have", r.key));
      done_keys.insert(r.key);
    }
  }
  write_manifest(out_dir, manifest);
  std::vector<const Trial*> pending;
  for (const auto& t : trials)
    if (!done_keys.count(t.key)) pending.push_back(&t);
  result.n_skipped = trials.size() - pending.size();

  // Work units: the pending trials of one (dataset, varied value, frame), so a frame is read
  // once per unit. Units are split when there are too few to keep every thread busy.
  const int threads = settings.threads > 0
                          ? settings.threads
                          : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  struct Unit {
    std::vector<const Trial*> trials;
    std::string frame_key;
  };
  std::vector<Unit> units;
  for (const Trial* t : pending) {
    const std::string fk = fmt::format("{}|{}|{}", t->dataset, t->variant, t->frame);
    if (units.empty() || units.back().frame_key != fk) units.push_back({{}, fk});
    units.back().trials.push_back(t);
  }
  if (!units.empty() && units.size() < static_cast<std::size_t>(2 * threads)) {
    const std::size_t per =
        std::max<std::size_t>(1, (pending.size() + 2 * static_cast<std::size_t>(threads) - 1) /
                                     (2 * static_cast<std::size_t>(threads)));
    std::vector<Unit> split;
    for (auto& u : units)
      for (std::size_t i = 0; i < u.trials.size(); i += per)
        split.push_back({std::vector<const Trial*>(
                             u.trials.begin() + static_cast<std::ptrdiff_t>(i),
                             u.trials.begin() +
                                 static_cast<std::ptrdiff_t>(std::min(i + per, u.trials.size()))),
                         u.frame_key});
    units = std::move(split);
  }

  // Frames shared between the pieces of a unit; dropped when the last piece is done. With
  // joint_frames > 1 a unit also holds the frames that follow its own.
  std::size_t joint_frames = 1;
  for (const auto& m : spec.methods)
    joint_frames = std::max(joint_frames, static_cast<std::size_t>(m.joint_frames));
  std::mutex cache_mutex;
  std::map<std::string, std::pair<std::shared_future<std::shared_ptr<const FrameSet>>, int>> cache;
  for (const auto& u : units) ++cache[u.frame_key].second;
  auto get_frame = [&](const Trial& t, const std::string& fk) {
    std::promise<std::shared_ptr<const FrameSet>> promise;
    std::shared_future<std::shared_ptr<const FrameSet>> future;
    bool load = false;
    {
      std::lock_guard<std::mutex> lock(cache_mutex);
      auto& entry = cache[fk];
      if (!entry.first.valid()) {
        entry.first = promise.get_future().share();
        load = true;
      }
      future = entry.first;
    }
    if (load) {
      try {
        const DatasetSpec& ds = spec.datasets[t.dataset];
        const bool regenerated = t.variant >= 0 && spec.robustness->regenerate;
        const Dataset& source =
            regenerated ? *variant_datasets[t.dataset][static_cast<std::size_t>(t.variant)]
                        : *datasets[t.dataset];
        auto load_one = [&](std::size_t index) {
          Frame frame = source.load(index);
          frame.dataset = ds.label;
          if (t.variant >= 0 && !regenerated)
            frame = apply_load_time_param(
                frame, spec.robustness->parameter, *varied_value(spec, t.variant),
                mix_seed(spec.seed, 0xF4A3E, fnv1a(ds.label + "|" + frame.id)));
          return frame;
        };
        auto set = std::make_shared<FrameSet>();
        const std::size_t index = ds.frames[t.frame];
        set->frame = load_one(index);
        for (const std::size_t k : joint_frame_indices(index, source.size(), joint_frames)) {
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
        promise.set_value(std::move(set));
      } catch (...) {
        promise.set_exception(std::current_exception());
      }
    }
    return future.get();
  };
  auto release_frame = [&](const std::string& fk) {
    std::lock_guard<std::mutex> lock(cache_mutex);
    auto it = cache.find(fk);
    if (it != cache.end() && --it->second.second <= 0) cache.erase(it);
  };

  std::mutex record_mutex;
  std::atomic<bool> stop{false};
  std::atomic<std::size_t> next_unit{0};
  std::exception_ptr error;
  std::size_t n_run = 0, n_failed = 0;
  const std::size_t total = trials.size();
  if (progress) progress(result.n_skipped, total, "resuming");

  auto worker = [&] {
    std::vector<std::unique_ptr<methods::Method>> method_instances(spec.methods.size());
    try {
      while (!stop.load()) {
        const std::size_t u = next_unit.fetch_add(1);
        if (u >= units.size()) break;
        const Unit& unit = units[u];
        const std::shared_ptr<const FrameSet> frames =
            get_frame(*unit.trials.front(), unit.frame_key);
        const Frame* frame = &frames->frame;
        for (const Trial* t : unit.trials) {
          if (stop.load() || (settings.cancel && settings.cancel->load())) {
            stop = true;
            break;
          }
          const DatasetSpec& ds = spec.datasets[t->dataset];
          const DecalibRange& range = spec.ranges[t->range];
          const DecalibProtocol protocol = spec.protocols[t->protocol];
          auto& method = method_instances[t->method];
          if (!method)
            method = methods::create_method(spec.methods[t->method].name,
                                            spec.methods[t->method].config,
                                            spec.methods[t->method].refine,
                                            spec.methods[t->method].refine_config);

          const SE3& T_gt = frame->T_cam_lidar;
          const DecalibrationSampler sampler(range, protocol, spec.seed);
          const SE3 T_init = sampler.perturb(
              T_gt, trial_sample_index(ds.label, frame->id, range.label(), t->trial));
          methods::Context context;
          context.seed = trial_method_seed(spec.seed, t->key);
          context.cancel = settings.cancel;
          // Each method entry's own logs (an external method's worker stderr) beside the records.
          context.log_dir = (out_dir / "logs" / spec.methods[t->method].label).string();
          // A method sees the range its T_init was drawn from only where the spec says so
          // (`knows_range: true`): otherwise it would know a bound on the answer.
          if (spec.methods[t->method].knows_range) {
            context.max_rotation_rad = range.max_rotation_rad;
            context.max_translation_m = range.max_translation_m;
          }
          const auto n_extra = static_cast<std::size_t>(spec.methods[t->method].joint_frames - 1);
          for (std::size_t i = 0; i < std::min(n_extra, frames->extra.size()); ++i)
            context.extra_frames.push_back(&frames->extra[i]);
          const methods::Estimate est = methods::run_method(*method, *frame, T_init, context);
          // A cancel that came while the method ran may have cut it short (it sees
          // context.cancel): such a trial is not recorded, and runs again on resume.
          if (settings.cancel && settings.cancel->load()) {
            stop = true;
            break;
          }

          TrialRecord rec;
          rec.key = t->key;
          rec.dataset = ds.label;
          rec.domain = ds.domain;
          rec.frame = frame->id;
          rec.frame_index = ds.frames[t->frame];
          rec.method = spec.methods[t->method].label;
          rec.range = range.label();
          rec.range_rot_deg = range.max_rotation_rad * kRadToDeg;
          rec.range_trans_m = range.max_translation_m;
          rec.protocol = to_string(protocol);
          rec.trial = t->trial;
          rec.varied_param = varied_param(spec, t->variant);
          rec.varied_value = varied_value(spec, t->variant);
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
            rec.stages.push_back({s.name, s.seconds, se.rotation_deg, se.translation_cm,
                                  se.translation_diff_cm, s.T_est});
          }
          rec.diagnostics = est.diagnostics;
          rec.provenance = est.provenance;
          const std::string line = to_json(rec).dump();

          std::lock_guard<std::mutex> lock(record_mutex);
          // After the test hook fired nothing more is recorded, as if the process had died.
          if (stop.load()) break;
          append_line(result.records_path, line);
          ++n_run;
          if (!rec.ok) ++n_failed;
          if (progress)
            progress(result.n_skipped + n_run, total,
                     fmt::format("{} {} {}", rec.method, rec.dataset, rec.frame));
          if (settings.abort_after_trials > 0 && n_run >= settings.abort_after_trials) stop = true;
        }
        release_frame(unit.frame_key);
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(record_mutex);
      if (!error) error = std::current_exception();
      stop = true;
    }
  };
  {
    std::vector<std::thread> pool;
    const int n_threads = std::max(1, std::min<int>(threads, static_cast<int>(units.size())));
    for (int i = 0; i < n_threads; ++i) pool.emplace_back(worker);
    for (auto& th : pool) th.join();
  }
  if (error) std::rethrow_exception(error);

  result.n_run = n_run;
  result.n_failed = n_failed;
  result.complete = result.n_skipped + n_run == result.n_expected;
  result.aborted = !result.complete;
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

MergeResult merge_sweeps(const std::vector<fs::path>& shard_dirs_in, const fs::path& out_dir,
                        const MergeSettings& settings) {
  if (shard_dirs_in.empty()) throw ConfigError("merge: no shard folders given");
  // What makes the set incomplete, each naming the shard: folders never started, shard
  // indices no folder holds, shards whose run stopped early.
  std::vector<std::string> problems;
  std::vector<fs::path> shard_dirs;
  std::vector<Manifest> manifests;
  for (const auto& d : shard_dirs_in) {
    if (!fs::exists(d / "manifest.json")) {
      problems.push_back(fmt::format("{} holds no shard (no manifest.json: never started)",
                                     d.string()));
      continue;
    }
    shard_dirs.push_back(d);
    manifests.push_back(read_manifest(d));
  }
  if (manifests.empty())
    throw ConfigError(fmt::format("merge: no shard to merge: {}", fmt::join(problems, "; ")));
  const Manifest& first = manifests.front();
  std::set<std::string> shards;
  int count = 0;
  for (std::size_t i = 0; i < manifests.size(); ++i) {
    const Manifest& m = manifests[i];
    if (m.spec != first.spec)
      throw ConfigError(fmt::format("merge: {} holds a different spec than {}",
                                    shard_dirs[i].string(), shard_dirs[0].string()));
    const Shard s = Shard::parse(m.shard.value_or("1/1"));
    if (count == 0) count = s.count;
    if (s.count != count)
      throw ConfigError(fmt::format("merge: {} is shard {}, but the others are of {}",
                                    shard_dirs[i].string(), s.label(), count));
    if (!shards.insert(s.label()).second)
      throw ConfigError(fmt::format("merge: shard {} is given twice", s.label()));
  }
  if (settings.expected_shards > 0 && count != settings.expected_shards)
    throw ConfigError(fmt::format("merge: {} is shard {} of {}, but {} shards were expected",
                                  shard_dirs[0].string(), first.shard.value_or("1/1"), count,
                                  settings.expected_shards));
  for (int k = 1; k <= count; ++k)
    if (!shards.count(Shard{k, count}.label()))
      problems.push_back(fmt::format("shard {}/{} is missing", k, count));
  for (std::size_t i = 0; i < manifests.size(); ++i)
    if (!manifests[i].complete)
      problems.push_back(fmt::format("shard {} ({}) is unfinished: {} of {} trials recorded",
                                     manifests[i].shard.value_or("1/1"), shard_dirs[i].string(),
                                     read_records(shard_dirs[i], true).size(),
                                     manifests[i].n_trials_expected));
  if (!problems.empty() && !settings.allow_incomplete)
    throw ConfigError(fmt::format(
        "merge: refusing an incomplete set of {} shards: {}. Run the missing shards again (each "
        "resumes where it stopped), then merge",
        count, fmt::join(problems, "; ")));
  std::map<std::string, TrialRecord> merged;
  std::map<std::string, std::string> source;
  for (std::size_t i = 0; i < shard_dirs.size(); ++i)
    for (auto& r : read_records(shard_dirs[i])) {
      const std::string key = r.key;
      auto [it, inserted] = merged.emplace(key, std::move(r));
      if (!inserted)
        throw DataError(shard_dirs[i].string(),
                        fmt::format("key '{}' is also in {}", key, source[key]));
      source[key] = shard_dirs[i].string();
    }

  Manifest out = first;
  out.shard.reset();
  out.n_trials_expected = 0;
  bool all_complete = true;
  std::set<std::string> machines;
  for (const auto& m : manifests) {
    out.n_trials_expected += m.n_trials_expected;
    all_complete = all_complete && m.complete;
    if (m.started_utc < out.started_utc) out.started_utc = m.started_utc;
    machines.insert(m.machine);
  }
  out.machine.clear();
  for (const auto& m : machines) out.machine += (out.machine.empty() ? "" : "; ") + m;
  out.complete = all_complete && static_cast<int>(manifests.size()) == count;
  out.finished_utc.reset();
  if (out.complete) {
    std::string latest;
    for (const auto& m : manifests) latest = std::max(latest, m.finished_utc.value_or(""));
    out.finished_utc = latest;
  }
  if (!out.complete) out.n_trials_expected = std::max(out.n_trials_expected, merged.size());
  {
    std::vector<TrialRecord> all;
    for (const auto& [key, r] : merged) all.push_back(r);
    out.method_provenance = gather_method_provenance(all);
  }

  fs::create_directories(out_dir);
  std::string text;
  for (const auto& [key, r] : merged) text += to_json(r).dump() + "\n";
  write_file_atomic(out_dir / "records.jsonl", text);
  write_manifest(out_dir, out);
  write_summary(out_dir, summarize_folder(out_dir));
  MergeResult result;
  result.n_records = merged.size();
  result.n_expected = out.n_trials_expected;
  result.complete = out.complete;
  return result;
}

}  // namespace calibench::validate
