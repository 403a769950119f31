#pragma once
// Strict reading of a method's flat YAML settings into its Settings struct: every key must be
// known, every value of the right type, and an error names the method, the key, its line and
// what was expected. Defaults stay in the Settings struct (this only overrides).
#include <cmath>
#include <functional>
#include <map>
#include <string>
#include <type_traits>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "calibench/core/error.hpp"

namespace calibench::methods {

class SettingsReader {
 public:
  explicit SettingsReader(std::string method) : method_(std::move(method)) {}

  /// A number or integer field; `check` returns an empty string when the value is acceptable,
  /// else what was expected ("a positive number").
  template <typename T>
  SettingsReader& field(const std::string& key, T& target,
                        std::function<std::string(T)> check = {}) {
    fields_[key] = [this, key, &target, check](const YAML::Node& node) {
      T v{};
      try {
        if (!node.IsScalar()) throw YAML::Exception(node.Mark(), "not a scalar");
        v = node.as<T>();
      } catch (const YAML::Exception&) {
        throw ConfigError(fmt::format("method '{}': setting '{}' (line {}) must be {}", method_,
                                      key, node.Mark().line + 1, kind<T>()));
      }
      if constexpr (std::is_floating_point_v<T>)
        if (!std::isfinite(v))
          throw ConfigError(
              fmt::format("method '{}': setting '{}' must be finite", method_, key));
      if (check) {
        const std::string expected = check(v);
        if (!expected.empty())
          throw ConfigError(fmt::format("method '{}': setting '{}' (line {}) must be {}", method_,
                                        key, node.Mark().line + 1, expected));
      }
      target = v;
    };
    return *this;
  }

  /// Applies `config` (null or a mapping); throws ConfigError on unknown keys and bad values.
  void read(const YAML::Node& config) const {
    if (!config || config.IsNull()) return;
    if (!config.IsMap())
      throw ConfigError(fmt::format("method '{}': settings must be a mapping", method_));
    for (const auto& kv : config) {
      if (!kv.first.IsScalar())
        throw ConfigError(fmt::format("method '{}': a setting's name (line {}) must be a plain "
                                      "string, not a list or map",
                                      method_, kv.first.Mark().line + 1));
      const std::string key = kv.first.as<std::string>();
      const auto it = fields_.find(key);
      if (it == fields_.end()) {
        std::string known;
        for (const auto& [k, f] : fields_) known += (known.empty() ? "" : ", ") + k;
        throw ConfigError(fmt::format("method '{}': unknown setting '{}' (line {}); known: {}",
                                      method_, key, kv.first.Mark().line + 1, known));
      }
      it->second(kv.second);
    }
  }

 private:
  template <typename T>
  static const char* kind() {
    if constexpr (std::is_same_v<T, bool>) return "a boolean";
    if constexpr (std::is_floating_point_v<T>) return "a number";
    if constexpr (std::is_integral_v<T>) return "an integer";
    return "a string";
  }
  std::string method_;
  std::map<std::string, std::function<void(const YAML::Node&)>> fields_;
};

/// Common checks for SettingsReader::field.
inline std::function<std::string(double)> positive() {
  return [](double v) { return v > 0 ? std::string() : std::string("a positive number"); };
}
inline std::function<std::string(double)> non_negative() {
  return [](double v) { return v >= 0 ? std::string() : std::string("a non-negative number"); };
}
inline std::function<std::string(int)> at_least(int lo) {
  return [lo](int v) { return v >= lo ? std::string() : fmt::format("an integer >= {}", lo); };
}

}  // namespace calibench::methods
