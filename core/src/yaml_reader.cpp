#include "calibench/core/yaml_reader.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "calibench/core/error.hpp"

namespace calibench {

namespace {

std::string scalar_text(const YAML::Node& v) {
  return v.IsScalar() ? "'" + v.Scalar() + "'" : v.IsSequence() ? "a list" : "a mapping";
}

}  // namespace

YamlReader::YamlReader(std::string source, Errors errors)
    : source_(std::move(source)), errors_(errors) {}

void YamlReader::fail(const YAML::Node& at, const std::string& key,
                      const std::string& what) const {
  const int line = at.IsDefined() && at.Mark().line >= 0 ? at.Mark().line + 1 : 0;
  if (errors_ == Errors::kData) throw DataError(source_, line, key, what);
  throw ConfigError(line > 0 ? fmt::format("{}:{}: '{}': {}", source_, line, key, what)
                             : fmt::format("{}: '{}': {}", source_, key, what));
}

void YamlReader::require_map(const YAML::Node& node, const std::string& section) const {
  if (!node.IsMap()) fail(node, section, "expected a mapping (key: value pairs)");
  for (auto it = node.begin(); it != node.end(); ++it)
    if (!it->first.IsScalar())
      fail(it->first, section, "a key must be a plain string, not a list or a mapping");
}

void YamlReader::check_keys(const YAML::Node& map, const std::string& section,
                            const std::vector<std::string>& allowed) const {
  require_map(map, section);
  for (auto it = map.begin(); it != map.end(); ++it) {
    const std::string key = it->first.Scalar();
    if (std::find(allowed.begin(), allowed.end(), key) != allowed.end()) continue;
    const std::string list =
        allowed.empty() ? std::string("(none)") : fmt::format("{}", fmt::join(allowed, ", "));
    fail(it->first, key, fmt::format("unknown key in {}; expected one of: {}", section, list));
  }
}

double YamlReader::as_number(const YAML::Node& v, const std::string& key) const {
  if (!v.IsScalar()) fail(v, key, fmt::format("expected a number, got {}", scalar_text(v)));
  double x = 0.0;
  try {
    x = v.as<double>();
  } catch (const YAML::BadConversion&) {
    fail(v, key, fmt::format("expected a number, got {}", scalar_text(v)));
  }
  if (!std::isfinite(x)) fail(v, key, "expected a finite number");
  return x;
}

std::int64_t YamlReader::as_integer(const YAML::Node& v, const std::string& key) const {
  if (!v.IsScalar()) fail(v, key, fmt::format("expected an integer, got {}", scalar_text(v)));
  try {
    return v.as<std::int64_t>();
  } catch (const YAML::BadConversion&) {
    fail(v, key, fmt::format("expected an integer, got {}", scalar_text(v)));
  }
}

bool YamlReader::as_boolean(const YAML::Node& v, const std::string& key) const {
  if (!v.IsScalar()) fail(v, key, fmt::format("expected true or false, got {}", scalar_text(v)));
  try {
    return v.as<bool>();
  } catch (const YAML::BadConversion&) {
    fail(v, key, fmt::format("expected true or false, got {}", scalar_text(v)));
  }
}

std::string YamlReader::as_string(const YAML::Node& v, const std::string& key) const {
  if (!v.IsScalar()) fail(v, key, fmt::format("expected a string, got {}", scalar_text(v)));
  return v.Scalar();
}

std::vector<double> YamlReader::as_numbers(const YAML::Node& v, const std::string& key,
                                           std::size_t n) const {
  if (!v.IsSequence() || (n > 0 && v.size() != n))
    fail(v, key,
         n > 0 ? fmt::format("expected a list of {} numbers", n) : "expected a list of numbers");
  std::vector<double> out;
  for (const YAML::Node& x : v) out.push_back(as_number(x, key));
  return out;
}

double YamlReader::number(const YAML::Node& map, const std::string& key, double fallback) const {
  const YAML::Node v = map[key];
  return v ? as_number(v, key) : fallback;
}

double YamlReader::positive(const YAML::Node& map, const std::string& key,
                            double fallback) const {
  const double x = number(map, key, fallback);
  if (!(x > 0.0)) fail(map[key], key, fmt::format("expected a positive number, got {}", x));
  return x;
}

double YamlReader::in_range(const YAML::Node& map, const std::string& key, double fallback,
                            double lo, double hi) const {
  const double x = number(map, key, fallback);
  if (x < lo || x > hi)
    fail(map[key], key, fmt::format("expected a number in [{}, {}], got {}", lo, hi, x));
  return x;
}

int YamlReader::integer(const YAML::Node& map, const std::string& key, int fallback) const {
  const YAML::Node v = map[key];
  if (!v) return fallback;
  const std::int64_t x = as_integer(v, key);
  if (x < std::numeric_limits<int>::min() || x > std::numeric_limits<int>::max())
    fail(v, key, fmt::format("expected an integer of at most 32 bits, got {}", x));
  return static_cast<int>(x);
}

bool YamlReader::boolean(const YAML::Node& map, const std::string& key, bool fallback) const {
  const YAML::Node v = map[key];
  return v ? as_boolean(v, key) : fallback;
}

std::string YamlReader::string(const YAML::Node& map, const std::string& key,
                               const std::string& fallback) const {
  const YAML::Node v = map[key];
  return v ? as_string(v, key) : fallback;
}

std::string YamlReader::required_string(const YAML::Node& map, const std::string& key) const {
  if (!map[key]) fail(map, key, "missing required key");
  return as_string(map[key], key);
}

void YamlReader::read(const YAML::Node& map, const std::string& key, double& field) const {
  field = number(map, key, field);
}
void YamlReader::read(const YAML::Node& map, const std::string& key, int& field) const {
  field = integer(map, key, field);
}
void YamlReader::read(const YAML::Node& map, const std::string& key, bool& field) const {
  field = boolean(map, key, field);
}
void YamlReader::read(const YAML::Node& map, const std::string& key, std::string& field) const {
  field = string(map, key, field);
}

YAML::Node load_yaml_file(const std::string& file) {
  try {
    return YAML::LoadFile(file);
  } catch (const YAML::BadFile&) {
    throw DataError(file, "cannot read the file (missing or unreadable)");
  } catch (const YAML::ParserException& e) {
    throw DataError(file, e.mark.line + 1, "yaml", "malformed YAML: " + e.msg);
  }
}

}  // namespace calibench
