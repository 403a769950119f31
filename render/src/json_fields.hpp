#pragma once
// Reading a settings struct from JSON through a field visitor: every key of the object must
// name a field (unknown keys are errors), and each value must have the field's type.
#include <set>
#include <string>
#include <type_traits>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "calibench/core/error.hpp"

namespace calibench::render::detail {

template <typename T>
void read_value(const nlohmann::json& v, const std::string& where, const char* key, T& out) {
  const bool ok = std::is_same_v<T, bool>          ? v.is_boolean()
                  : std::is_integral_v<T>          ? v.is_number_integer()
                  : std::is_floating_point_v<T>    ? v.is_number()
                  : std::is_same_v<T, std::string> ? v.is_string()
                                                   : true;
  if (!ok)
    throw ConfigError(fmt::format("{}: key '{}' has the wrong type ({})", where, key, v.dump()));
  out = v.get<T>();
}

/// `visit` is called with a functor f(key, field&); it must call f for every field.
template <typename Visit>
void read_fields(const nlohmann::json& j, const std::string& where, Visit&& visit) {
  if (!j.is_object()) throw ConfigError(fmt::format("{}: expected an object", where));
  std::set<std::string> known;
  visit([&](const char* key, auto& field) {
    known.insert(key);
    if (auto it = j.find(key); it != j.end()) read_value(*it, where, key, field);
  });
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!known.count(it.key()))
      throw ConfigError(fmt::format("{}: unknown key '{}'", where, it.key()));
}

}  // namespace calibench::render::detail
