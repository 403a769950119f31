#pragma once
// The one strict reader of calibench's YAML configs (scenes, beam tables, sweep specs, method
// settings, architecture settings): every key of a mapping must be one the reader knows, every
// value must have the type asked for, and every error names the file, the line and the key:
//
//   "spec.yaml:12: 'trials': unknown key in the spec; expected one of: datasets, methods, ..."
//   "street.yaml:7: 'height_m': expected a positive number, got -2"
//
// A reader is made for one source (a file, or a label such as "calib-anything settings" for
// YAML that came from elsewhere) and throws DataError for data files (scenes, beam tables) or
// ConfigError for settings and specs. Typed reads take a fallback that is returned when the
// key is absent, so defaults stay where they belong: in the settings structs.
#include <cstdint>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

namespace calibench {

class YamlReader {
 public:
  enum class Errors { kConfig, kData };
  /// `source`: the file (or a label) named in every error.
  explicit YamlReader(std::string source, Errors errors = Errors::kConfig);

  const std::string& source() const { return source_; }

  /// Throws the reader's error: "SOURCE:LINE: 'KEY': WHAT" (the line of `at` when it has one).
  [[noreturn]] void fail(const YAML::Node& at, const std::string& key,
                         const std::string& what) const;

  /// `node` must be a mapping whose keys are plain strings.
  void require_map(const YAML::Node& node, const std::string& section) const;
  /// require_map, then every key must be in `allowed`; the error lists them.
  void check_keys(const YAML::Node& map, const std::string& section,
                  const std::vector<std::string>& allowed) const;

  /// Typed scalar values: `value` itself, with the error naming `key`.
  double as_number(const YAML::Node& value, const std::string& key) const;  ///< finite
  std::int64_t as_integer(const YAML::Node& value, const std::string& key) const;
  bool as_boolean(const YAML::Node& value, const std::string& key) const;
  std::string as_string(const YAML::Node& value, const std::string& key) const;
  /// Exactly `n` numbers (n = 0: any count).
  std::vector<double> as_numbers(const YAML::Node& value, const std::string& key,
                                 std::size_t n = 0) const;

  /// map[key] typed, or `fallback` when the key is absent.
  double number(const YAML::Node& map, const std::string& key, double fallback) const;
  double positive(const YAML::Node& map, const std::string& key, double fallback) const;
  double in_range(const YAML::Node& map, const std::string& key, double fallback, double lo,
                  double hi) const;
  int integer(const YAML::Node& map, const std::string& key, int fallback) const;
  bool boolean(const YAML::Node& map, const std::string& key, bool fallback) const;
  std::string string(const YAML::Node& map, const std::string& key,
                     const std::string& fallback) const;
  std::string required_string(const YAML::Node& map, const std::string& key) const;

  /// Overloads for settings structs: `field` keeps its value when the key is absent.
  void read(const YAML::Node& map, const std::string& key, double& field) const;
  void read(const YAML::Node& map, const std::string& key, int& field) const;
  void read(const YAML::Node& map, const std::string& key, bool& field) const;
  void read(const YAML::Node& map, const std::string& key, std::string& field) const;

 private:
  std::string source_;
  Errors errors_;
};

/// Loads a YAML file, or throws DataError naming it (missing, unreadable or malformed, with
/// the line of a syntax error).
YAML::Node load_yaml_file(const std::string& file);

}  // namespace calibench
