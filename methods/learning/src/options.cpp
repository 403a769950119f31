#include "calibench/learning/options.hpp"

#include <algorithm>
#include <fstream>
#include <limits>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/yaml_reader.hpp"

namespace calibench::learning {

namespace {

YamlReader reader_for(const std::string& architecture) {
  return YamlReader(architecture + " settings");
}

}  // namespace

OptionReader::OptionReader(const YAML::Node& options, std::string architecture)
    : options_(options), architecture_(std::move(architecture)) {
  if (options_ && !options_.IsNull()) reader_for(architecture_).require_map(options_, "settings");
}

std::optional<YAML::Node> OptionReader::find(const std::string& key) {
  known_.push_back(key);
  if (!options_ || options_.IsNull()) return std::nullopt;
  for (auto it = options_.begin(); it != options_.end(); ++it)
    if (it->first.Scalar() == key) return it->second;
  return std::nullopt;
}

void OptionReader::read(const std::string& key, double& value) {
  if (const auto node = find(key)) value = reader_for(architecture_).as_number(*node, key);
  resolved_.emplace_back(key, nlohmann::json(value).dump());
}

void OptionReader::read(const std::string& key, int& value) {
  if (const auto node = find(key)) {
    const std::int64_t x = reader_for(architecture_).as_integer(*node, key);
    if (x < std::numeric_limits<int>::min() || x > std::numeric_limits<int>::max())
      reader_for(architecture_).fail(*node, key, "expected an integer of at most 32 bits");
    value = static_cast<int>(x);
  }
  resolved_.emplace_back(key, nlohmann::json(value).dump());
}

void OptionReader::read(const std::string& key, bool& value) {
  if (const auto node = find(key)) value = reader_for(architecture_).as_boolean(*node, key);
  resolved_.emplace_back(key, nlohmann::json(value).dump());
}

std::string OptionReader::finish() const {
  if (options_ && options_.IsMap())
    reader_for(architecture_).check_keys(options_, "the settings", known_);
  std::string out = "{";
  for (std::size_t k = 0; k < resolved_.size(); ++k) {
    out += fmt::format("{}{}:{}", k == 0 ? "" : ",", nlohmann::json(resolved_[k].first).dump(),
                       resolved_[k].second);
  }
  return out + "}";
}

YAML::Node merge_options(const std::string& file, const std::vector<std::string>& overrides) {
  YAML::Node out(YAML::NodeType::Map);
  if (!file.empty()) {
    YAML::Node loaded;
    try {
      loaded = YAML::LoadFile(file);
    } catch (const YAML::BadFile&) {
      throw ConfigError(file + ": cannot read the settings file");
    } catch (const YAML::Exception& e) {
      throw ConfigError(fmt::format("{}:{}: {}", file, e.mark.line + 1, e.msg));
    }
    if (loaded && !loaded.IsNull()) {
      if (!loaded.IsMap()) throw ConfigError(file + ": expected a map of key: value settings");
      for (auto it = loaded.begin(); it != loaded.end(); ++it) {
        if (!it->first.IsScalar())
          throw ConfigError(fmt::format("{}:{}: a setting's name must be a plain string, not a "
                                        "list or map",
                                        file, it->first.Mark().line + 1));
        out[it->first.as<std::string>()] = it->second;
      }
    }
  }
  for (const auto& o : overrides) {
    const auto eq = o.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw ConfigError("--set '" + o + "': expected key=value");
    }
    const std::string key = o.substr(0, eq);
    try {
      out[key] = YAML::Load(o.substr(eq + 1));
    } catch (const YAML::Exception& e) {
      throw ConfigError("--set '" + o + "': the value is not valid YAML (" + e.msg + ")");
    }
  }
  return out;
}

}  // namespace calibench::learning
