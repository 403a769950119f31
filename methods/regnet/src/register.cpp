#include "calibench/learning/architecture.hpp"
#include "calibench/learning/learned_method.hpp"
#include "calibench/regnet/regnet.hpp"

namespace calibench::regnet {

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
