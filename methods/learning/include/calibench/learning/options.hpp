#pragma once
// Architecture-specific settings (loss weights and the like) given as a YAML map, read
// strictly: every key must be known, every value of the right type. The resolved settings
// (every key, defaults filled in) are kept as JSON text in the checkpoint metadata, so a
// network is rebuilt with what it was trained with.
//
//   OptionReader r(options, "lccnet");
//   r.read("lambda_T", s.lambda_T);   // keeps the in-class default when the key is absent
//   const std::string resolved = r.finish();   // throws ConfigError on unknown keys
#include <optional>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

namespace calibench::learning {

class OptionReader {
 public:
  /// `options` may be null (no settings given) or a map; anything else throws ConfigError.
  OptionReader(const YAML::Node& options, std::string architecture);
  void read(const std::string& key, double& value);
  void read(const std::string& key, int& value);
  void read(const std::string& key, bool& value);
  /// Throws ConfigError naming every unknown key and listing the known ones. Returns the
  /// resolved settings as a JSON object text, keys in the order they were read.
  std::string finish() const;

 private:
  std::optional<YAML::Node> find(const std::string& key);  ///< nullopt when absent
  YAML::Node options_;
  std::string architecture_;
  std::vector<std::string> known_;
  std::vector<std::pair<std::string, std::string>> resolved_;  ///< key, JSON value text
};

/// A YAML map of settings from an optional YAML file (a map; empty file = no settings) and
/// `key=value` overrides applied in order (each value parsed as YAML, so `0.5`, `true` and
/// `[1, 2]` keep their types). Throws ConfigError naming the file or the malformed override.
YAML::Node merge_options(const std::string& file, const std::vector<std::string>& overrides);

}  // namespace calibench::learning
