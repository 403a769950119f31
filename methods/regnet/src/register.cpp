#include "calibench/core/error.hpp"
#include "calibench/learning/architecture.hpp"
#include "calibench/learning/learned_method.hpp"
#include "calibench/learning/options.hpp"
#include "calibench/regnet/regnet.hpp"

namespace calibench::regnet {

LossSettings loss_settings_from_yaml(const YAML::Node& options, std::string* resolved) {
  LossSettings s;
  learning::OptionReader r(options, "regnet");
  r.read("translation_weight", s.translation_weight);
  r.read("rotation_weight", s.rotation_weight);
  const std::string text = r.finish();
  if (!(s.translation_weight >= 0.0) || !(s.rotation_weight >= 0.0)) {
    throw ConfigError("regnet settings: translation_weight and rotation_weight must be >= 0");
  }
  if (resolved != nullptr) *resolved = text;
  return s;
}

void register_regnet_method(methods::MethodRegistry& registry) {
  auto& architectures = learning::ArchitectureRegistry::instance();
  if (!architectures.has("regnet")) {
    learning::Architecture a;
    a.name = "regnet";
    a.description =
        "RegNet (Schneider et al. 2017): NiN RGB + inverse-depth streams, "
        "translation + quaternion, five-stage ladder";
    a.create = [](const std::string& preset) -> std::shared_ptr<learning::CalibrationNet> {
      return std::make_shared<RegNetImpl>(RegNetConfig::preset_config(preset));
    };
    a.resolve_options = [](const YAML::Node& options) {
      std::string resolved;
      loss_settings_from_yaml(options, &resolved);
      return resolved;
    };
    a.create_with_options =
        [](const std::string& preset,
           const YAML::Node& options) -> std::shared_ptr<learning::CalibrationNet> {
      return std::make_shared<RegNetImpl>(RegNetConfig::preset_config(preset),
                                          loss_settings_from_yaml(options));
    };
    a.preprocess = [](const std::string& preset) {
      return RegNetConfig::preset_config(preset).preprocess();
    };
    architectures.add(std::move(a));
  }
  learning::register_learned_method(
      registry, "regnet",
      "RegNet (Schneider et al., IV 2017); weights: a checkpoint or a five-stage ladder manifest");
}

}  // namespace calibench::regnet
