#include "calibench/learning/options.hpp"

#include <algorithm>
#include <fstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "calibench/core/error.hpp"

namespace calibench::learning {

OptionReader::OptionReader(const YAML::Node& options, std::string architecture)
    : options_(options), architecture_(std::move(architecture)) {
  if (options_ && !options_.IsNull() && !options_.IsMap()) {
    throw ConfigError(architecture_ + " settings: expected a map of key: value");
  }
}

std::optional<YAML::Node> OptionReader::find(const std::string& key) {
  known_.push_back(key);
  if (!options_ || options_.IsNull()) return std::nullopt;
  for (auto it = options_.begin(); it != options_.end(); ++it) {
    if (!it->first.IsScalar())
      throw ConfigError(fmt::format("{} settings: a setting's name (line {}) must be a plain "
                                    "string, not a list or map",
                                    architecture_, it->first.Mark().line + 1));
    if (it->first.as<std::string>() == key) return it->second;
  }
  return std::nullopt;
}

void OptionReader::read(const std::string& key, double& value) {
  if (const auto node = find(key)) {
    try {
      value = node->as<double>();
    } catch (const YAML::Exception&) {
      throw ConfigError(fmt::format("{} settings: '{}' must be a number, got '{}'", architecture_,
                                    key, YAML::Dump(*node)));
    }
  }
  resolved_.emplace_back(key, nlohmann::json(value).dump());
}

void OptionReader::read(const std::string& key, int& value) {
  if (const auto node = find(key)) {
    try {
      value = node->as<int>();
    } catch (const YAML::Exception&) {
      throw ConfigError(fmt::format("{} settings: '{}' must be an integer, got '{}'", architecture_,
                                    key, YAML::Dump(*node)));
    }
  }
  resolved_.emplace_back(key, nlohmann::json(value).dump());
}

void OptionReader::read(const std::string& key, bool& value) {
  if (const auto node = find(key)) {
    try {
      value = node->as<bool>();
    } catch (const YAML::Exception&) {
      throw ConfigError(fmt::format("{} settings: '{}' must be true or false, got '{}'",
                                    architecture_, key, YAML::Dump(*node)));
    }
  }
  resolved_.emplace_back(key, nlohmann::json(value).dump());
}

std::string OptionReader::finish() const {
  std::vector<std::string> unknown;
  if (options_ && options_.IsMap()) {
    for (auto it = options_.begin(); it != options_.end(); ++it) {
      const std::string key = it->first.as<std::string>();
      if (std::find(known_.begin(), known_.end(), key) == known_.end()) unknown.push_back(key);
    }
  }
  if (!unknown.empty()) {
    throw ConfigError(
        fmt::format("{} settings: unknown key{} '{}'; known keys are {}", architecture_,
                    unknown.size() > 1 ? "s" : "", fmt::join(unknown, "', '"),
                    known_.empty() ? "(none)" : fmt::format("{}", fmt::join(known_, ", "))));
  }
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
