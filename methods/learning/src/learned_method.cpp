#include "calibench/learning/learned_method.hpp"

#include <cmath>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/yaml_reader.hpp"
#include "calibench/learning/architecture.hpp"
#include "calibench/learning/device.hpp"
#include "calibench/learning/reference.hpp"

namespace calibench::learning {

LearnedMethodSettings LearnedMethodSettings::from_yaml(const YAML::Node& config,
                                                       const std::string& method) {
  LearnedMethodSettings s;
  if (!config || config.IsNull()) return s;  // the reference weights
  YamlReader(fmt::format("method '{}'", method))
      .check_keys(config, "the method's config",
                  {"weights", "preset", "device", "threads", "min_lidar_pixels"});
  try {
    for (const auto& kv : config) {
      const std::string key = kv.first.as<std::string>();
      if (key == "weights") {
        s.weights = kv.second.as<std::string>();
      } else if (key == "preset") {
        s.preset = kv.second.as<std::string>();
      } else if (key == "device") {
        s.device = kv.second.as<std::string>();
      } else if (key == "threads") {
        s.threads = kv.second.as<int>();
      } else {  // min_lidar_pixels
        s.min_lidar_pixels = kv.second.as<std::size_t>();
      }
    }
  } catch (const YAML::Exception& e) {
    throw ConfigError(fmt::format("method '{}': bad config value: {}", method, e.what()));
  }
  if (s.weights.empty()) {
    throw ConfigError(fmt::format(
        "method '{}': 'weights' is empty (give a checkpoint, a ladder manifest or 'reference')",
        method));
  }
  if (s.threads < 0) throw ConfigError(fmt::format("method '{}': threads must be >= 0", method));
  return s;
}

YAML::Node LearnedMethodSettings::to_yaml() const {
  YAML::Node n;
  n["weights"] = weights;
  if (!preset.empty()) n["preset"] = preset;
  n["device"] = device;
  n["threads"] = threads;
  n["min_lidar_pixels"] = min_lidar_pixels;
  return n;
}

LearnedMethod::LearnedMethod(std::string architecture, LearnedMethodSettings settings)
    : architecture_(std::move(architecture)), settings_(std::move(settings)) {
  set_torch_threads(settings_.threads);
  if (settings_.weights == "reference") {
    const ReferenceLadder ref = reference_ladder(architecture_);  // every sha256 checked
    weights_file_ = ref.ladder;
    weights_source_ = "reference";
  } else {
    weights_file_ = settings_.weights;
    weights_source_ = "user";
  }
  estimator_ = std::make_shared<Estimator>(Estimator::load(
      weights_file_, select_device(settings_.device), architecture_, settings_.preset));
  weights_sha256_ = sha256_file(weights_file_);
}

methods::Estimate LearnedMethod::estimate(const Frame& frame, const SE3& T_init,
                                          const methods::Context& context) {
  methods::Estimate est;
  est.T_est = T_init;
  est.provenance["weights"] = weights_file_.string();
  est.provenance["weights_sha256"] = weights_sha256_;
  est.provenance["weights_source"] = weights_source_;
  record_trained_range(*estimator_, est);
  SE3 T = T_init;
  for (std::size_t k = 0; k < estimator_->n_stages(); ++k) {
    if (context.cancelled()) {
      est.ok = false;
      est.converged = false;
      est.failure_reason = "cancelled";
      return est;
    }
    const StageOutput stage = estimator_->run_stage(k, frame, T);
    if (stage.n_lidar_pixels < settings_.min_lidar_pixels) {
      est.ok = false;
      est.converged = false;
      est.failure_reason =
          fmt::format("stage {}: only {} projected LiDAR pixels (need {})", stage.name,
                      stage.n_lidar_pixels, settings_.min_lidar_pixels);
      return est;
    }
    T = stage.T_est;
    est.stages.push_back({stage.name, stage.T_est, stage.seconds});
    est.diagnostics[fmt::format("stage{}_preprocess_s", k + 1)] = stage.preprocess_seconds;
    est.diagnostics[fmt::format("stage{}_network_s", k + 1)] = stage.network_seconds;
    est.diagnostics[fmt::format("stage{}_lidar_pixels", k + 1)] =
        static_cast<double>(stage.n_lidar_pixels);
  }
  est.T_est = T;
  est.iterations = static_cast<int>(estimator_->n_stages());
  return est;
}

void record_trained_range(const Estimator& estimator, methods::Estimate& estimate) {
  // The range the first stage was trained for: a start outside it is outside what the ladder
  // learned, and reports say so beside the figures.
  if (estimator.n_stages() == 0) return;
  const DecalibRange& trained = estimator.meta(0).range;
  estimate.diagnostics["trained_max_rotation_deg"] = trained.max_rotation_rad * 180.0 / M_PI;
  estimate.diagnostics["trained_max_translation_m"] = trained.max_translation_m;
}

void register_learned_method(methods::MethodRegistry& registry, const std::string& architecture,
                             const std::string& description) {
  registry.add(architecture, description, [architecture](const YAML::Node& config) {
    if (!ArchitectureRegistry::instance().has(architecture)) {
      throw ConfigError("method '" + architecture + "': its architecture is not registered");
    }
    return std::make_unique<LearnedMethod>(architecture,
                                           LearnedMethodSettings::from_yaml(config, architecture));
  });
}

}  // namespace calibench::learning
