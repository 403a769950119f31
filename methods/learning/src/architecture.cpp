#include "calibench/learning/architecture.hpp"

#include <algorithm>

#include "calibench/core/error.hpp"

namespace calibench::learning {

ArchitectureRegistry& ArchitectureRegistry::instance() {
  static ArchitectureRegistry registry;
  return registry;
}

void ArchitectureRegistry::add(Architecture architecture) {
  if (!architecture.create || !architecture.preprocess) {
    throw ConfigError("architecture '" + architecture.name +
                      "': create and preprocess are required");
  }
  if (static_cast<bool>(architecture.resolve_options) !=
      static_cast<bool>(architecture.create_with_options)) {
    throw ConfigError("architecture '" + architecture.name +
                      "': resolve_options and create_with_options go together");
  }
  for (auto& a : architectures_) {
    if (a.name == architecture.name) {
      a = std::move(architecture);
      return;
    }
  }
  architectures_.push_back(std::move(architecture));
}

bool ArchitectureRegistry::has(const std::string& name) const {
  return std::any_of(architectures_.begin(), architectures_.end(),
                     [&](const Architecture& a) { return a.name == name; });
}

const Architecture& ArchitectureRegistry::get(const std::string& name) const {
  for (const auto& a : architectures_) {
    if (a.name == name) return a;
  }
  std::string known;
  for (const auto& a : architectures_) known += (known.empty() ? "" : ", ") + a.name;
  throw ConfigError("unknown learned architecture '" + name + "': known are " +
                    (known.empty() ? std::string("(none registered)") : known));
}

std::vector<std::string> ArchitectureRegistry::names() const {
  std::vector<std::string> out;
  for (const auto& a : architectures_) out.push_back(a.name);
  return out;
}

void check_preset(const Architecture& architecture, const std::string& preset) {
  if (std::find(architecture.presets.begin(), architecture.presets.end(), preset) !=
      architecture.presets.end()) {
    return;
  }
  std::string known;
  for (const auto& p : architecture.presets) known += (known.empty() ? "" : ", ") + p;
  throw ConfigError("architecture '" + architecture.name + "' has no preset '" + preset +
                    "': presets are " + known);
}

std::string resolve_architecture_options(const Architecture& architecture,
                                         const YAML::Node& options) {
  if (architecture.resolve_options) return architecture.resolve_options(options);
  if (options && options.IsMap() && options.size() > 0) {
    throw ConfigError("architecture '" + architecture.name +
                      "' takes no settings, but some were given (--config/--set)");
  }
  if (options && !options.IsNull() && !options.IsMap()) {
    throw ConfigError(architecture.name + " settings: expected a map of key: value");
  }
  return "{}";
}

PreprocessSettings preprocess_settings(const Architecture& architecture, const std::string& preset,
                                       const std::string& options) {
  check_preset(architecture, preset);
  if (!architecture.preprocess_with_options) return architecture.preprocess(preset);
  return architecture.preprocess_with_options(preset, YAML::Load(options.empty() ? "{}" : options));
}

std::shared_ptr<CalibrationNet> create_network(const Architecture& architecture,
                                               const std::string& preset,
                                               const YAML::Node& options) {
  check_preset(architecture, preset);
  if (architecture.create_with_options) {
    return architecture.create_with_options(preset, options);
  }
  resolve_architecture_options(architecture, options);  // rejects settings it cannot take
  return architecture.create(preset);
}

}  // namespace calibench::learning
