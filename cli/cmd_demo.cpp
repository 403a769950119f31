// calibench demo [--quick] [--train] [--out DIR]
// The whole pipeline end to end on an embedded default: synthetic data of the kitti preset,
// the learned methods on the reference weights calibench ships (weights/; with --train, or for
// a method without them, short CPU training runs, or weights an earlier demo left), a sweep of
// every method on held-out synthetic and real KITTI frames, and the report.
// Each step uses whatever modules this calibench was built with and says what it skips.
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <optional>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/progress.hpp"
#include "calibench/methods/builtin.hpp"
#include "calibench/methods/method.hpp"
#include "calibench/reports/report.hpp"
#include "calibench/validate/spec.hpp"
#include "calibench/validate/sweep.hpp"
#include "command.hpp"

#if __has_include("calibench/render/generate.hpp")
#define CALIBENCH_DEMO_RENDER 1
#include "calibench/render/generate.hpp"
#else
#define CALIBENCH_DEMO_RENDER 0
#endif
#if __has_include("calibench/learning/trainer.hpp") && \
                  __has_include("calibench/learning/architecture.hpp")
#define CALIBENCH_DEMO_LEARNING 1
#include "calibench/learning/architecture.hpp"
#include "calibench/learning/reference.hpp"
#include "calibench/learning/trainer.hpp"
#else
#define CALIBENCH_DEMO_LEARNING 0
#endif

namespace calibench::cli {
namespace {

/// Sizes of one demo run. The two modes run the same pipeline; only the sizes differ.
struct DemoPlan {
  std::string mode;                   ///< "quick" or "full"
  int minutes = 15;                   ///< promised upper bound on 2 cores
  std::string generate_preset;        ///< render preset of the synthetic sequences
  std::string camera;                 ///< camera preset override (empty: the preset's)
  std::size_t train_sequences = 0;    ///< training sequences (seeds 101, 102, ...)
  std::size_t train_frames = 0;       ///< frames per training sequence
  std::size_t heldout_sequences = 0;  ///< held-out sequences (seeds 901, 902, ...)
  std::size_t heldout_frames = 0;
  std::string train_preset;  ///< network size preset
  int epochs = 1;
  std::size_t max_train_samples = 0;  ///< per epoch
  std::string train_range;            ///< decalibration range the networks learn
  std::vector<std::string> ranges;    ///< sweep ranges
  int trials_per_frame = 1;
  int calib_anything_samples = 0;  ///< poses per search round of calib-anything
};

DemoPlan make_plan(bool quick) {
  DemoPlan p;
  if (quick) {
    p.mode = "quick";
    p.minutes = 3;
    p.generate_preset = "fixture";
    p.train_sequences = 1;
    p.train_frames = 3;
    p.heldout_sequences = 1;
    p.heldout_frames = 2;
    p.train_preset = "tiny";
    p.epochs = 1;
    p.max_train_samples = 8;
    p.train_range = "10deg/0.5m";
    p.ranges = {"5deg/0.2m", "10deg/0.5m"};
    p.trials_per_frame = 1;
    p.calib_anything_samples = 100;
  } else {
    p.mode = "full";
    p.minutes = 15;
    // The KITTI-calibrated rig at KITTI's full camera size: what the reference weights were
    // trained on (scripts/train-reference.sh). The networks see the camera's intrinsics
    // through the image, and a half-size camera leaves them worse than the identity (measured
    // for LCCNet: 1.2x rotation at 20 deg / 1.5 m, against 0.02x at full size).
    p.generate_preset = "kitti";
    p.train_sequences = 2;
    p.train_frames = 8;
    p.heldout_sequences = 2;
    p.heldout_frames = 4;
    p.train_preset = "tiny";
    p.epochs = 4;
    p.max_train_samples = 64;
    p.train_range = "10deg/0.5m";
    p.ranges = {"5deg/0.2m", "10deg/0.5m", "20deg/1.5m"};
    p.trials_per_frame = 4;
    p.calib_anything_samples = 800;
  }
  return p;
}

struct DemoOptions {
  bool quick = false;
  bool train = false;  ///< train the learned methods briefly instead of using the reference weights
  std::string out = "demo-output";
  int threads = 0;
  bool quiet = false;
};

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

const std::vector<std::string> kLearned = {"lccnet", "regnet", "calibnet"};

struct SimData {
  std::vector<fs::path> train, heldout;
};

// Step 1: synthetic sequences of the plan's generate preset.
SimData generate_data(const DemoPlan& plan, const fs::path& work, const DemoOptions& o) {
  SimData data;
#if CALIBENCH_DEMO_RENDER
  auto generate = [&](const std::string& name, std::uint64_t seed, std::size_t frames) {
    render::GenerateSettings s = render::generate_preset(plan.generate_preset);
    s.frames = frames;
    if (!plan.camera.empty()) s.camera = plan.camera;
    s.seed = seed;
    s.out_dir = work / "data" / name;
    s.resume = true;  // an earlier demo's data is kept and completed
    s.threads = o.threads;
    ProgressBar bar("generate " + name, !o.quiet);
    const render::GenerateResult r = render::generate_sequence(s, bar.callback());
    bar.finish();
    fmt::print("  {}: {} frames ({} new, {} kept from an earlier run), {:.1f} s\n", r.dir.string(),
               r.frames, r.frames_written, r.frames_resumed, r.seconds);
    return r.dir;
  };
  for (std::size_t i = 0; i < plan.train_sequences; ++i)
    data.train.push_back(generate(fmt::format("train-{:02d}", i), 101 + i, plan.train_frames));
  for (std::size_t i = 0; i < plan.heldout_sequences; ++i)
    data.heldout.push_back(
        generate(fmt::format("heldout-{:02d}", i), 901 + i, plan.heldout_frames));
#else
  (void)plan;
  (void)work;
  (void)o;
  fmt::print(
      "  skipped: this calibench was built without the render module (it needs Embree); "
      "the sweep runs on real frames only\n");
#endif
  return data;
}

const char* const kReference = "reference";

std::string learning_weights_dir() {
#if CALIBENCH_DEMO_LEARNING
  return learning::reference_weights_dir().string();
#else
  return "weights/";
#endif
}

/// The learned methods this calibench has that will run on their shipped reference weights
/// (none with --train); `why` receives, per method without them, the reason.
std::vector<std::string> methods_on_reference(const DemoOptions& o,
                                              std::map<std::string, std::string>* why) {
  std::vector<std::string> out;
#if CALIBENCH_DEMO_LEARNING
  if (o.train) return out;
  methods::register_builtin_methods();
  for (const std::string& method : kLearned) {
    if (!learning::ArchitectureRegistry::instance().has(method)) continue;
    try {
      learning::reference_ladder(method);  // every file's sha256 checked
      out.push_back(method);
    } catch (const Error& e) {
      if (why != nullptr) (*why)[method] = e.what();
    }
  }
#else
  (void)o;
  (void)why;
#endif
  return out;
}

// Step 2: weights of the learned methods: the reference ladders calibench ships (weights/), or
// with --train (or where none ships) networks trained briefly on the training sequences (or
// the checkpoints an earlier demo left in WORK/weights, which training resumes from or reuses).
std::map<std::string, fs::path> get_weights(const DemoPlan& plan, const SimData& data,
                                            const fs::path& work, const DemoOptions& o) {
  std::map<std::string, fs::path> weights;
#if CALIBENCH_DEMO_LEARNING
  std::map<std::string, std::string> why;
  const std::vector<std::string> reference = methods_on_reference(o, &why);
  for (const std::string& method : reference) {
    const learning::ReferenceLadder r = learning::reference_ladder(method);
    fmt::print("  {}: reference weights {} ({} preset, {}; sha256 {} checked)\n", method,
               r.ladder.string(), r.preset, r.precision,
               learning::sha256_file(r.ladder).substr(0, 12));
    weights[method] = kReference;
  }
  for (const auto& [method, reason] : why) {
    fmt::print("  {}: no reference weights ({}); training briefly instead, as with --train\n",
               method, reason);
  }
  if (weights.size() == kLearned.size()) return weights;
  if (data.train.empty()) {
    fmt::print("  skipped training: no synthetic training data\n");
    return weights;
  }
  std::vector<std::shared_ptr<const Dataset>> train, val;
  for (const fs::path& p : data.train) train.push_back(open_dataset(p));
  for (const fs::path& p : data.heldout) val.push_back(open_dataset(p));
  for (const std::string& method : kLearned) {
    if (!learning::ArchitectureRegistry::instance().has(method) ||
        !methods::MethodRegistry::instance().has(method)) {
      fmt::print("  {}: not built into this calibench, skipped\n", method);
      continue;
    }
    if (weights.count(method)) continue;  // on its reference weights
    learning::TrainJob job;
    job.architecture = method;
    job.preset = plan.train_preset;
    job.train = train;
    job.val = val;
    job.range = DecalibRange::parse(plan.train_range);
    job.settings.epochs = plan.epochs;
    job.settings.max_train_samples = plan.max_train_samples;
    job.settings.max_val_samples = 8;
    job.settings.batch_size = 4;
    job.settings.device = "cpu";
    job.settings.threads = o.threads;
    job.settings.workers = 1;
    job.settings.schedule = learning::LrSchedule::kConstant;
    job.out = work / "weights" / (method + ".pt");
    job.resume = true;
    fs::create_directories(job.out.parent_path());
    const auto start = Clock::now();
    ProgressBar bar("train " + method, !o.quiet);
    learning::TrainCallbacks callbacks;
    callbacks.progress = bar.callback();
    const learning::TrainResult r = learning::train_network(job, callbacks);
    bar.finish();
    fmt::print("  {}: {} ({} preset, {} epochs at {}){}, {:.1f} s\n", method, r.checkpoint.string(),
               plan.train_preset, r.meta.epochs_done, plan.train_range,
               r.already_complete ? ", cached from an earlier demo" : "", seconds_since(start));
    weights[method] = r.checkpoint;
  }
#else
  (void)plan;
  (void)data;
  (void)work;
  (void)o;
  fmt::print("  skipped: this calibench was built without the learning module (LibTorch)\n");
#endif
  return weights;
}

std::string yaml_path(const fs::path& p) {
  return "'" + fs::absolute(p).lexically_normal().string() + "'";
}

// Step 3: the sweep spec, written out for provenance and re-use with `calibench sweep`.
std::string sweep_spec(const DemoPlan& plan, const SimData& data, const std::string& kitti,
                       const std::map<std::string, fs::path>& weights) {
  std::string s =
      "# Written by `calibench demo`; run again with: calibench sweep THIS_FILE --out DIR\n";
  s += "seed: 2024\n";
  s += fmt::format("trials_per_frame: {}\n", plan.trials_per_frame);
  s += "protocols: [uniform]\nranges: [";
  for (std::size_t i = 0; i < plan.ranges.size(); ++i) s += (i ? ", " : "") + plan.ranges[i];
  s += "]\ndatasets:\n";
  for (std::size_t i = 0; i < data.heldout.size(); ++i)
    s += fmt::format("  - {{label: sim-heldout-{:02d}, domain: sim, path: {}}}\n", i,
                     yaml_path(data.heldout[i]));
  if (!kitti.empty()) {
    s += fmt::format("  - {{label: kitti-object, domain: real, path: {}}}\n", yaml_path(kitti));
    // One real frame again, for a small robustness study: LiDAR range noise.
    s += fmt::format("  - {{label: kitti-range-noise, domain: real, path: {}, frames: [0]}}\n",
                     yaml_path(kitti));
  }
  s += "methods:\n";
  // Each method goes in only when this calibench has it and it accepts its settings, so a
  // module that is missing or changed costs a line of output, not the demo.
  auto add = [&](const std::string& name, const std::string& settings,
                 const std::string& weights_path) {
    if (!methods::MethodRegistry::instance().has(name)) {
      fmt::print("  {}: not built into this calibench, left out of the sweep\n", name);
      return;
    }
    try {
      YAML::Node config = settings.empty() ? YAML::Node(YAML::NodeType::Map) : YAML::Load(settings);
      if (!weights_path.empty())
        config["weights"] = fs::absolute(weights_path).lexically_normal().string();
      methods::MethodRegistry::instance().create(name, config);
    } catch (const std::exception& e) {
      fmt::print("  {}: left out of the sweep ({})\n", name, e.what());
      return;
    }
    s += "  - {name: " + name;
    if (!settings.empty()) s += ", settings: " + settings;
    if (!weights_path.empty()) s += ", weights: " + yaml_path(weights_path);
    s += "}\n";
  };
  add("identity", "", "");
  // The known-answer reference: ground truth disturbed by a known error (0.3 deg, 2 cm scale),
  // so the report shows what an accurate method looks like next to the real ones.
  add("perturbed-oracle",
      "{rotation_deg: {distribution: halfnormal, sigma: 0.3}, translation_cm: {distribution: "
      "halfnormal, sigma: 2.0}}",
      "");
  for (const std::string& m : kLearned) {
    auto it = weights.find(m);
    if (it == weights.end()) continue;
    if (it->second == kReference) {
      add(m, "{weights: reference}", "");
    } else {
      add(m, "", it->second.string());
    }
  }
  // The public code's shrinking random rounds with fewer samples: seconds, not minutes, per frame.
  add("calib-anything",
      fmt::format("{{search: {{schedule: random-rounds, rounds_samples: {}}}}}",
                  plan.calib_anything_samples),
      "");
  s += "success_thresholds: [1deg/2.5cm, 2deg/5cm]\n";
  if (!kitti.empty()) {
    s += "robustness: {parameter: range_noise_sigma, values: [0, 0.03, 0.1], datasets: "
         "[kitti-range-noise]}\n";
  }
  return s;
}

int run_demo(const DemoOptions& o) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // each step's lines appear as they happen
  methods::register_builtin_methods();
  DemoPlan plan = make_plan(o.quick);
  const std::vector<std::string> on_reference = methods_on_reference(o, nullptr);
  if (on_reference.size() == kLearned.size()) plan.train_sequences = 0;  // nothing to train
  const fs::path out = o.out;
  const fs::path work = out / ("work-" + plan.mode);
  const std::string kitti = find_shared_data("data/kitti-object");
  const auto start = Clock::now();

  fmt::print(
      "calibench demo{}: the whole pipeline end to end, in under {} minutes on a 2-core machine.\n",
      o.quick ? " --quick" : "", plan.minutes);
  fmt::print("It will:\n");
  fmt::print(
      "  1. generate synthetic KITTI-layout sequences of the '{}' preset: {} for training ({} "
      "frames each) and {} held out with other seeds ({} frames each);\n",
      plan.generate_preset, plan.train_sequences, plan.train_frames, plan.heldout_sequences,
      plan.heldout_frames);
  if (on_reference.size() == kLearned.size()) {
    fmt::print("  2. run lccnet, regnet and calibnet on the reference weights calibench ships ({});\n",
               learning_weights_dir());
  } else {
    fmt::print(
        "  2. {} lccnet, regnet and calibnet briefly on the CPU ({} preset, {} epoch{}), or "
        "reuse the weights an earlier demo left in {};\n",
        on_reference.empty() ? "train" : "use the reference weights where they ship, else train",
        plan.train_preset, plan.epochs, plan.epochs == 1 ? "" : "s", (work / "weights").string());
  }
  std::string ranges;
  for (const std::string& r : plan.ranges) ranges += (ranges.empty() ? "" : ", ") + r;
  fmt::print(
      "  3. sweep identity, a perturbed-oracle reference and the four methods over decalibration "
      "ranges {} ({} trials per frame) on "
      "the held-out synthetic frames and {};\n",
      ranges, plan.trials_per_frame,
      kitti.empty() ? "(real KITTI frames not found)" : "the real KITTI frames in " + kitti);
  fmt::print("  4. write the report to {}.\n\n", (out / "report" / "index.html").string());
  if (kitti.empty()) {
    fmt::print(
        "note: ../shared/data/kitti-object was not found (set CALIBENCH_SHARED to the folder "
        "holding "
        "data/kitti-object); the demo runs on synthetic data alone.\n\n");
  }
  fs::create_directories(work);

  fmt::print("[1/4] synthetic data\n");
  auto t = Clock::now();
  const SimData data = generate_data(plan, work, o);
  fmt::print("      done in {:.1f} s\n", seconds_since(t));

  fmt::print("[2/4] weights of the learned methods\n");
  t = Clock::now();
  const auto weights = get_weights(plan, data, work, o);
  fmt::print("      done in {:.1f} s\n", seconds_since(t));

  fmt::print("[3/4] sweep\n");
  t = Clock::now();
  if (data.heldout.empty() && kitti.empty()) {
    throw ConfigError(
        "demo: there is nothing to sweep: no synthetic data (render module not built) and no "
        "real KITTI frames (../shared/data/kitti-object not found; set CALIBENCH_SHARED)");
  }
  const std::string spec_text = sweep_spec(plan, data, kitti, weights);
  const fs::path spec_path = work / "sweep-spec.yaml";
  write_file_atomic(spec_path, spec_text);
  validate::SweepSpec spec = validate::load_sweep_spec(spec_path);
  const fs::path sweep_dir = work / "sweep";
  if (fs::exists(sweep_dir / "manifest.json")) {
    // A sweep of an earlier demo is resumed when its spec is the same, else started afresh.
    const nlohmann::json old = nlohmann::json::parse(read_file(sweep_dir / "manifest.json"));
    validate::SweepSpec probe = spec;
    validate::check_sweep_spec(probe);
    if (old.value("spec", nlohmann::json()) != validate::spec_to_json(probe))
      fs::remove_all(sweep_dir);
  }
  validate::SweepSettings sweep_settings;
  sweep_settings.threads = o.threads;
  ProgressBar bar("sweep", !o.quiet);
  const validate::SweepResult sweep =
      validate::run_sweep(std::move(spec), sweep_dir, sweep_settings, bar.callback());
  bar.finish();
  fmt::print(
      "  {} trials ({} run now, {} kept from an earlier run, {} failed and recorded) in {}\n",
      sweep.n_expected, sweep.n_run, sweep.n_skipped, sweep.n_failed, sweep_dir.string());
  fmt::print("      done in {:.1f} s\n", seconds_since(t));

  fmt::print("[4/4] report\n");
  t = Clock::now();
  reports::ReportSettings report;
  report.results_dir = sweep_dir;
  report.out_dir = out / "report";
  report.title = o.quick ? "calibench demo (quick)" : "calibench demo";
  ProgressBar report_bar("report", !o.quiet);
  const reports::ReportResult r = reports::write_report(report, report_bar.callback());
  report_bar.finish();
  for (const std::string& w : r.warnings) fmt::print("  warning: {}\n", w);
  fmt::print("      done in {:.1f} s\n\n", seconds_since(t));
  fmt::print("demo finished in {:.1f} s. Open the report:\n  {}\n", seconds_since(start),
             fs::absolute(r.html).lexically_normal().string());
  return 0;
}

CALIBENCH_COMMAND(
    "demo",
    "The whole pipeline end to end: synthetic data, the learned methods on their reference "
    "weights (--train: trained briefly), a sweep of every method on synthetic and real KITTI "
    "frames, and the report (under 15 minutes; --quick: under 3)",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<DemoOptions>();
      sub.add_flag("--quick", o->quick, "The same pipeline at toy sizes (under 3 minutes)");
      sub.add_flag("--train", o->train,
                   "Train the learned methods briefly on the CPU instead of running the "
                   "reference weights calibench ships");
      sub.add_option("--out", o->out, "Output folder (data, weights, sweep, report)")
          ->capture_default_str();
      sub.add_option("--threads", o->threads, "Worker threads (0: all cores)")
          ->capture_default_str();
      sub.add_flag("--quiet", o->quiet, "No progress bars");
      return [o] { return run_demo(*o); };
    });

}  // namespace
}  // namespace calibench::cli
