// calibench calibrate --method NAME [--config method.yaml | --weights PATH] --data DATASET
//   --frame N [--decalib DEG,M --seed S --protocol P --trial K] [--frames-joint K]
//   [--refine edges|mutual_info [--refine-config refine.yaml]]
//   [--out result.json] [--overlay out.png]
// Runs one registered method on one frame (optionally jointly with the next K-1 frames of the
// sequence) from a decalibrated start and prints T_est and its errors against ground truth.
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>

#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/defaults.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/overlay.hpp"
#include "calibench/core/version.hpp"
#include "calibench/methods/builtin.hpp"
#include "calibench/methods/method.hpp"
#include "calibench/methods/refined.hpp"
#include "calibench/validate/metrics.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

struct CalibrateOptions {
  std::string method;
  std::string config;   ///< YAML file of method settings
  std::string weights;  ///< shorthand for a config with only `weights: PATH`
  std::string data;
  std::size_t frame = 0;
  std::string decalib;  ///< "DEG,M"; empty starts from the ground truth
  std::uint64_t seed = 0;
  std::string protocol = to_string(kDefaultProtocol);
  std::uint64_t trial = 0;
  std::size_t frames_joint = 1;
  bool knows_range = false;
  std::string refine;         ///< refinement stage after the method (methods::RefinedMethod)
  std::string refine_config;  ///< YAML file of the refiner's settings
  std::string out;
  std::string overlay;
};

// The validator's definitions: translation |t(E)|, E = T_est T_gt^-1, beside |t_est - t_gt|.
using Errors = validate::PoseErrors;
Errors errors(const SE3& T, const SE3& T_gt) {
  return validate::pose_errors(T, T_gt);
}

nlohmann::json to_json(const SE3& T) {
  nlohmann::json a = nlohmann::json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.push_back(T.matrix()(r, c));
  return a;
}

void print_matrix(const std::string& label, const SE3& T) {
  for (int r = 0; r < 3; ++r) {
    fmt::print("{:<9}[{:10.6f} {:10.6f} {:10.6f} {:10.5f}]\n", r == 0 ? label : "",
               T.matrix()(r, 0), T.matrix()(r, 1), T.matrix()(r, 2), T.matrix()(r, 3));
  }
}

// The method's settings: --config (an external method's `cwd` made absolute), --weights.
YAML::Node method_config(const CalibrateOptions& o) {
  YAML::Node config;
  if (!o.config.empty()) {
    try {
      config = YAML::LoadFile(o.config);
    } catch (const YAML::Exception& e) {
      throw ConfigError(fmt::format("--config {}: {}", o.config, e.what()));
    }
    // An external method's workers run in its `cwd`, relative to the config file's folder,
    // which is also the default (as in a sweep spec): the script beside the config is found
    // from wherever calibench is started.
    if (o.method == "external" && (config.IsMap() || config.IsNull()) &&
        (!config["cwd"] || config["cwd"].IsScalar())) {
      if (config.IsNull()) config = YAML::Node(YAML::NodeType::Map);
      const fs::path dir = fs::absolute(o.config).parent_path();
      const fs::path cwd(config["cwd"] ? config["cwd"].as<std::string>() : std::string("."));
      fs::path folder = (cwd.is_absolute() ? cwd : dir / cwd).lexically_normal();
      if (!folder.has_filename()) folder = folder.parent_path();  // "dir/." -> "dir"
      config["cwd"] = folder.string();
    }
  }
  if (!o.weights.empty()) config["weights"] = o.weights;
  return config;
}

// --frames-joint, --overlay and --out, checked before any work.
void check_output_options(const CalibrateOptions& o) {
  if (o.frames_joint < 1) throw ConfigError("--frames-joint must be >= 1");
  if (!o.overlay.empty()) {
    const std::string ext = fs::path(o.overlay).extension().string();
    if (ext != ".png" && ext != ".jpg" && ext != ".jpeg")
      throw ConfigError(fmt::format("--overlay {}: expected a .png or .jpg file", o.overlay));
  }
  if (!o.out.empty() && fs::path(o.out).extension() != ".json")
    throw ConfigError(fmt::format("--out {}: expected a .json file", o.out));
}

YAML::Node refine_config(const CalibrateOptions& o) {
  YAML::Node config;
  if (!o.refine_config.empty()) {
    if (o.refine.empty()) throw ConfigError("--refine-config needs --refine");
    try {
      config = YAML::LoadFile(o.refine_config);
    } catch (const YAML::Exception& e) {
      throw ConfigError(fmt::format("--refine-config {}: {}", o.refine_config, e.what()));
    }
  }
  return config;
}

// --frame and --frames-joint against the dataset's frames.
void check_frames(const CalibrateOptions& o, const Dataset& dataset) {
  if (o.frame >= dataset.size())
    throw ConfigError(fmt::format("--frame {}: {} has frames 0..{}", o.frame,
                                  dataset.root().string(),
                                  static_cast<long long>(dataset.size()) - 1));
  if (o.frame + o.frames_joint > dataset.size())
    throw ConfigError(fmt::format("--frames-joint {} from frame {}: {} has only {} frames",
                                  o.frames_joint, o.frame, dataset.root().string(),
                                  dataset.size()));
}

// One run: the start, the estimate and their errors against ground truth.
struct CalibrateRun {
  const CalibrateOptions& o;
  const methods::Method& method;
  const Dataset& dataset;
  const Frame& frame;
  const std::optional<DecalibrationSampler>& sampler;
  SE3 T_init, T_gt;
  methods::Estimate est;
  Errors init, fin;
};

void print_run(const CalibrateRun& r) {
  const CalibrateOptions& o = r.o;
  const methods::Estimate& est = r.est;
  fmt::print("method   {}\n", r.method.name());
  fmt::print(
      "frame    {} ({} of {}){}\n", r.frame.id, o.frame, r.dataset.size(),
      o.frames_joint > 1 ? fmt::format(", jointly with the next {}", o.frames_joint - 1) : "");
  if (r.sampler) {
    fmt::print("start    {} {} seed {} trial {}\n", r.sampler->range().label(),
               to_string(r.sampler->protocol()), o.seed, o.trial);
  }
  print_matrix("T_est", est.T_est);
  fmt::print("init     {:.3f} deg, {:.2f} cm |t(E)| ({:.2f} cm |t_est - t_gt|) from ground truth\n",
             r.init.rotation_deg, r.init.translation_cm, r.init.translation_diff_cm);
  if (est.ok) {
    fmt::print(
        "result   {:.3f} deg, {:.2f} cm |t(E)| ({:.2f} cm |t_est - t_gt|) from ground truth "
        "({:.2f} s)\n",
        r.fin.rotation_deg, r.fin.translation_cm, r.fin.translation_diff_cm, est.seconds);
  } else {
    fmt::print("FAILED   {} ({:.2f} s)\n", est.failure_reason, est.seconds);
  }
  for (const auto& st : est.stages) {
    const Errors e = errors(st.T_est, r.T_gt);
    fmt::print("  stage  {:<16} {:7.2f} s  {:.3f} deg  {:.2f} cm\n", st.name, st.seconds,
               e.rotation_deg, e.translation_cm);
  }
  for (const auto& [k, v] : est.diagnostics) fmt::print("  {:<22} {}\n", k, v);
  for (const auto& [k, v] : est.provenance) fmt::print("  {:<22} {}\n", k, v);
}

// --out: the run with its provenance, settings, poses, errors and stages.
nlohmann::json run_json(const CalibrateRun& r) {
  const CalibrateOptions& o = r.o;
  const methods::Estimate& est = r.est;
  nlohmann::json j;
  j["calibench_version"] = version();
  j["machine"] = machine_description();
  j["method"] = o.method;
  YAML::Emitter emitter;
  emitter << YAML::Flow << r.method.settings();
  j["settings_yaml"] = emitter.c_str();
  j["dataset"] = r.dataset.root().string();
  j["frame"] = r.frame.id;
  j["frame_index"] = o.frame;
  j["frames_joint"] = o.frames_joint;
  j["seed"] = o.seed;
  j["trial"] = o.trial;
  j["protocol"] = r.sampler ? to_string(r.sampler->protocol()) : "none";
  j["range"] = r.sampler ? r.sampler->range().label() : "none";
  j["T_init"] = to_json(r.T_init);
  j["T_est"] = to_json(est.T_est);
  j["T_gt"] = to_json(r.T_gt);
  j["ok"] = est.ok;
  j["failure_reason"] = est.failure_reason;
  j["rot_err_deg"] = r.fin.rotation_deg;
  j["metrics_version"] = validate::kMetricsVersion;
  j["knows_range"] = o.knows_range;
  j["trans_err_cm"] = r.fin.translation_cm;
  j["trans_diff_cm"] = r.fin.translation_diff_cm;
  j["init_rot_err_deg"] = r.init.rotation_deg;
  j["init_trans_err_cm"] = r.init.translation_cm;
  j["init_trans_diff_cm"] = r.init.translation_diff_cm;
  j["seconds"] = est.seconds;
  j["iterations"] = est.iterations;
  j["converged"] = est.converged;
  nlohmann::json stages = nlohmann::json::array();
  for (const auto& st : est.stages) {
    const Errors e = errors(st.T_est, r.T_gt);
    stages.push_back({{"name", st.name},
                      {"seconds", st.seconds},
                      {"rot_err_deg", e.rotation_deg},
                      {"trans_err_cm", e.translation_cm},
                      {"trans_diff_cm", e.translation_diff_cm}});
  }
  j["stages"] = stages;
  nlohmann::json diagnostics = nlohmann::json::object();
  for (const auto& [k, v] : est.diagnostics)
    diagnostics[k] = std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
  j["diagnostics"] = diagnostics;
  if (!est.provenance.empty()) j["provenance"] = est.provenance;
  return j;
}

int run_calibrate(const CalibrateOptions& o) {
  // Validate every option before reading data.
  methods::register_builtin_methods();
  if (!methods::MethodRegistry::instance().has(o.method)) {
    methods::MethodRegistry::instance().create(o.method);  // throws, listing the known names
  }
  const YAML::Node config = method_config(o);
  std::optional<DecalibrationSampler> sampler;
  if (!o.decalib.empty())
    sampler.emplace(DecalibRange::parse(o.decalib), parse_protocol(o.protocol), o.seed);
  check_output_options(o);
  // Reads the settings; with --refine, the method followed by the refinement stage.
  auto method = methods::create_method(o.method, config, o.refine, refine_config(o));
  const auto dataset = open_dataset(o.data);
  check_frames(o, *dataset);
  const Frame frame = dataset->load(o.frame);
  std::vector<Frame> extra;
  for (std::size_t k = 1; k < o.frames_joint; ++k) extra.push_back(dataset->load(o.frame + k));

  const SE3& T_gt = frame.T_cam_lidar;
  const SE3 T_init = sampler ? sampler->perturb(T_gt, o.trial) : T_gt;
  methods::Context context;
  context.seed = mix_seed(o.seed, 0x63616c6962ULL, o.trial);
  if (sampler && o.knows_range) {
    context.max_rotation_rad = sampler->range().max_rotation_rad;
    context.max_translation_m = sampler->range().max_translation_m;
  }
  for (const Frame& f : extra) context.extra_frames.push_back(&f);
  const methods::Estimate est = methods::run_method(*method, frame, T_init, context);

  const CalibrateRun run{o,
                         *method,
                         *dataset,
                         frame,
                         sampler,
                         T_init,
                         T_gt,
                         est,
                         errors(T_init, T_gt),
                         errors(est.T_est, T_gt)};
  print_run(run);
  if (!o.out.empty()) {
    write_file_atomic(o.out, run_json(run).dump(2) + "\n");
    fmt::print("wrote    {}\n", o.out);
  }
  if (!o.overlay.empty()) {
    write_image_atomic(o.overlay, draw_overlay(frame, est.T_est).image);
    fmt::print("wrote    {}\n", o.overlay);
  }
  return est.ok ? 0 : 1;
}

CALIBENCH_COMMAND(
    "calibrate",
    "Run one calibration method on one frame from a (decalibrated) start and print T_est and "
    "its errors against ground truth",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<CalibrateOptions>();
      sub.add_option("--method", o->method, "Registered method name (e.g. calib-anything)")
          ->required();
      CLI::Option* config =
          sub.add_option("--config", o->config, "Method settings (YAML)")->check(CLI::ExistingFile);
      sub.add_option("--weights", o->weights, "Checkpoint or ladder manifest (learned methods)")
          ->excludes(config);
      sub.add_option("--refine", o->refine,
                     "Follow the method by a refinement stage (edges or mutual_info)");
      sub.add_option("--refine-config", o->refine_config, "Refiner settings (YAML)")
          ->check(CLI::ExistingFile);
      sub.add_option("--data", o->data, "Dataset folder (any KITTI layout)")
          ->required()
          ->check(CLI::ExistingDirectory);
      sub.add_option("--frame", o->frame, "Frame index (0-based, in file name order)")->required();
      CLI::Option* decalib =
          sub.add_option("--decalib", o->decalib,
                         "Start decalibrated: max rotation (deg), translation (m), e.g. 10,0.5");
      sub.add_option("--seed", o->seed, "Seed of the decalibration and the method")
          ->capture_default_str();
      sub.add_option("--protocol", o->protocol, "Decalibration protocol: uniform, magnitude, fixed")
          ->needs(decalib)
          ->capture_default_str();
      sub.add_option("--trial", o->trial, "Sample index within the seed")
          ->needs(decalib)
          ->capture_default_str();
      sub.add_option("--frames-joint", o->frames_joint,
                     "Optimise jointly over this many consecutive frames")
          ->capture_default_str();
      sub.add_flag("--knows-range", o->knows_range,
                   "Tell the method the --decalib range (as `knows_range: true` in a sweep "
                   "spec); by default it searches its own configured range");
      sub.add_option("--out", o->out, "Write the result as JSON");
      sub.add_option("--overlay", o->overlay, "Draw the points with T_est on the image");
      return [o] { return run_calibrate(*o); };
    });

}  // namespace
}  // namespace calibench::cli
