#include "calibench/learning/ladder.hpp"

#include <chrono>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "calibench/core/defaults.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/learning/architecture.hpp"

namespace calibench::learning {

using nlohmann::json;

std::string LadderManifest::to_json() const {
  json stages_json = json::array();
  for (const auto& s : stages) {
    stages_json.push_back({{"name", s.name},
                           {"checkpoint", s.checkpoint.generic_string()},
                           {"range",
                            {{"label", s.range.label()},
                             {"max_rotation_rad", s.range.max_rotation_rad},
                             {"max_translation_m", s.range.max_translation_m}}}});
  }
  const json j = {{"format", format},
                  {"kind", "calibench-ladder"},
                  {"architecture", architecture},
                  {"preset", preset},
                  {"stages", stages_json}};
  return j.dump(2) + "\n";
}

LadderManifest LadderManifest::from_json(const std::string& text, const std::string& file) {
  LadderManifest m;
  std::string field = "(document)";
  try {
    const json j = json::parse(text);
    field = "format";
    m.format = j.at("format").get<int>();
    field = "architecture";
    m.architecture = j.at("architecture").get<std::string>();
    field = "preset";
    m.preset = j.at("preset").get<std::string>();
    field = "stages";
    for (const auto& s : j.at("stages")) {
      LadderStageSpec spec;
      spec.name = s.at("name").get<std::string>();
      field = "stages[" + spec.name + "]";
      spec.checkpoint = s.at("checkpoint").get<std::string>();
      spec.range.max_rotation_rad = s.at("range").at("max_rotation_rad").get<double>();
      spec.range.max_translation_m = s.at("range").at("max_translation_m").get<double>();
      m.stages.push_back(spec);
    }
  } catch (const std::exception& e) {
    throw DataError(file, 0, field, std::string("ladder manifest: ") + e.what());
  }
  if (m.stages.empty()) throw DataError(file, 0, "stages", "ladder manifest lists no stages");
  return m;
}

LadderManifest LadderManifest::read(const fs::path& file) {
  return from_json(read_file(file), file.string());
}

void LadderManifest::write(const fs::path& file) const {
  write_file_atomic(file, to_json());
}

bool is_ladder_manifest(const fs::path& file) {
  if (!fs::exists(file)) throw DataError(file.string(), "weights file does not exist");
  if (file.extension() != ".json") return false;
  try {
    const json j = json::parse(read_file(file));
    return j.is_object() && j.contains("stages") && j["stages"].is_array();
  } catch (const std::exception&) {
    return false;
  }
}

LadderStageSpec ladder_stage(std::size_t k, const DecalibRange& range) {
  return {fmt::format("stage{}-{}", k + 1, range.label()),
          fmt::format("stage{}_{:g}deg_{:g}m.pt", k + 1, range.max_rotation_rad * 180.0 / M_PI,
                      range.max_translation_m),
          range};
}

LadderManifest assemble_ladder(const std::vector<fs::path>& checkpoints,
                               const fs::path& manifest_file) {
  if (checkpoints.empty()) throw ConfigError("ladder: no checkpoints given");
  const fs::path folder = fs::absolute(manifest_file).parent_path();
  LadderManifest manifest;
  for (std::size_t k = 0; k < checkpoints.size(); ++k) {
    const CheckpointMeta meta = read_checkpoint_meta(checkpoints[k]);
    if (k == 0) {
      manifest.architecture = meta.architecture;
      manifest.preset = meta.preset;
    } else if (meta.architecture != manifest.architecture || meta.preset != manifest.preset) {
      throw DataError(checkpoints[k].string(),
                      fmt::format("is a {} {} checkpoint; stage 1 ({}) is {} {}", meta.architecture,
                                  meta.preset, checkpoints[0].string(), manifest.architecture,
                                  manifest.preset));
    }
    LadderStageSpec stage = ladder_stage(k, meta.range);
    stage.checkpoint = fs::absolute(checkpoints[k]).lexically_relative(folder);
    manifest.stages.push_back(std::move(stage));
  }
  fs::create_directories(folder);
  manifest.write(manifest_file);
  return manifest;
}

std::vector<DecalibRange> default_ladder_ranges() { return lccnet_ladder_ranges(); }

// ---- Estimator ----

Estimator::Estimator(std::vector<LoadedNetwork> stages, std::vector<std::string> names,
                     torch::Device device)
    : stages_(std::move(stages)), names_(std::move(names)), device_(device) {
  if (stages_.empty()) throw ConfigError("estimator: no networks");
  if (names_.size() != stages_.size()) throw ConfigError("estimator: one name per stage needed");
  for (const auto& s : stages_) {
    const Architecture& arch = ArchitectureRegistry::instance().get(s.net->architecture());
    pre_.push_back(preprocess_settings(arch, s.net->preset(), s.meta.architecture_options));
    s.net->eval();
  }
}

Estimator Estimator::load(const fs::path& weights, const torch::Device& device,
                          const std::string& expected_architecture,
                          const std::string& expected_preset) {
  std::vector<LoadedNetwork> nets;
  std::vector<std::string> names;
  if (is_ladder_manifest(weights)) {
    const LadderManifest m = LadderManifest::read(weights);
    if (!expected_architecture.empty() && m.architecture != expected_architecture) {
      throw DataError(weights.string(), fmt::format("ladder is for architecture '{}', not '{}'",
                                                    m.architecture, expected_architecture));
    }
    for (const auto& stage : m.stages) {
      const fs::path file = stage.checkpoint.is_absolute()
                                ? stage.checkpoint
                                : weights.parent_path() / stage.checkpoint;
      nets.push_back(load_network(file, device, m.architecture,
                                  expected_preset.empty() ? m.preset : expected_preset));
      names.push_back(stage.name);
    }
  } else {
    nets.push_back(load_network(weights, device, expected_architecture, expected_preset));
    names.push_back(nets.back().meta.range.label());
  }
  return Estimator(std::move(nets), std::move(names), device);
}

std::string Estimator::architecture() const {
  return stages_.front().net->architecture();
}
std::string Estimator::preset() const {
  return stages_.front().net->preset();
}

StageOutput Estimator::run_stage(std::size_t stage, const Frame& frame,
                                 const SE3& T_current) const {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  const NetworkInput in = prepare_input(frame, T_current, pre_.at(stage));
  const auto t1 = clock::now();
  torch::NoGradGuard no_grad;
  auto& net = *stages_.at(stage).net;
  const Prediction pred =
      net.forward(in.rgb.unsqueeze(0).to(device_), in.lidar.unsqueeze(0).to(device_));
  const SE3 T_corr = correction_to_se3(pred.translation[0], pred.rotation[0]);
  const auto t2 = clock::now();
  StageOutput out;
  out.name = names_.at(stage);
  out.T_est = T_corr * T_current;
  out.preprocess_seconds = std::chrono::duration<double>(t1 - t0).count();
  out.network_seconds = std::chrono::duration<double>(t2 - t1).count();
  out.seconds = std::chrono::duration<double>(t2 - t0).count();
  out.n_lidar_pixels = in.n_lidar_pixels;
  return out;
}

std::vector<StageOutput> Estimator::run(const Frame& frame, const SE3& T_init) const {
  std::vector<StageOutput> out;
  SE3 T = T_init;
  for (std::size_t k = 0; k < stages_.size(); ++k) {
    out.push_back(run_stage(k, frame, T));
    T = out.back().T_est;
  }
  return out;
}

// ---- Ladder training ----

LadderTrainResult train_ladder(const LadderJob& job, const TrainCallbacks& callbacks,
                               const std::function<void(std::size_t, std::size_t)>& on_stage) {
  if (job.ranges.empty()) throw ConfigError("train-ladder: no stage ranges");
  if (job.out_dir.empty()) throw ConfigError("train-ladder: no output folder");
  fs::create_directories(job.out_dir);
  LadderManifest manifest;
  manifest.architecture = job.base.architecture;
  manifest.preset = job.base.preset;
  LadderTrainResult result;
  result.manifest = job.out_dir / "ladder.json";
  for (std::size_t k = 0; k < job.ranges.size(); ++k) {
    if (on_stage) on_stage(k, job.ranges.size());
    const DecalibRange& range = job.ranges[k];
    TrainJob stage = job.base;
    stage.range = range;
    const LadderStageSpec spec = ladder_stage(k, range);
    stage.out = job.out_dir / spec.checkpoint;
    stage.resume = job.resume;
    result.stages.push_back(train_network(stage, callbacks));
    manifest.stages.push_back(spec);
    manifest.write(result.manifest);  // usable after every finished stage
  }
  return result;
}

}  // namespace calibench::learning
