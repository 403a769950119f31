#pragma once
// Strict reading of a method's flat YAML settings into its Settings struct, on core's YAML
// reader: every key must be known, every value of the right type, and an error names the
// method, the key, its line and what was expected. Defaults stay in the Settings struct (this
// only overrides).
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <type_traits>
#include <vector>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "calibench/core/error.hpp"
#include "calibench/core/yaml_reader.hpp"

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
      const YamlReader r = reader();
      T v{};
      if constexpr (std::is_same_v<T, bool>) {
        v = r.as_boolean(node, key);
      } else if constexpr (std::is_floating_point_v<T>) {
        v = static_cast<T>(r.as_number(node, key));
      } else if constexpr (std::is_same_v<T, std::string>) {
        v = r.as_string(node, key);
      } else {
        static_assert(std::is_integral_v<T>, "a number, integer, boolean or string field");
        const std::int64_t x = r.as_integer(node, key);
        if (x < static_cast<std::int64_t>(std::numeric_limits<T>::min()) ||
            static_cast<std::uint64_t>(x) > std::numeric_limits<T>::max())
          r.fail(node, key, fmt::format("expected an integer in [{}, {}], got {}",
                                        std::numeric_limits<T>::min(),
                                        std::numeric_limits<T>::max(), x));
        v = static_cast<T>(x);
      }
      if (check) {
        const std::string expected = check(v);
        if (!expected.empty()) r.fail(node, key, fmt::format("expected {}, got {}", expected, v));
      }
      target = v;
    };
    return *this;
  }

  /// Applies `config` (null or a mapping); throws ConfigError on unknown keys and bad values.
  void read(const YAML::Node& config) const {
    if (!config || config.IsNull()) return;
    std::vector<std::string> known;
    for (const auto& [k, f] : fields_) known.push_back(k);
    reader().check_keys(config, "its settings", known);
    for (const auto& kv : config) fields_.at(kv.first.Scalar())(kv.second);
  }

 private:
  YamlReader reader() const { return YamlReader(fmt::format("method '{}'", method_)); }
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
