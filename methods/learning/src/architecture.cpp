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

}  // namespace calibench::learning
