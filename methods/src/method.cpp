#include "calibench/methods/method.hpp"

#include <chrono>
#include <exception>

#include <fmt/format.h>

#include "calibench/core/error.hpp"

namespace calibench::methods {

MethodRegistry& MethodRegistry::instance() {
  static MethodRegistry registry;
  return registry;
}

void MethodRegistry::add(const std::string& name, const std::string& description,
                         MethodFactory factory) {
  factories_[name] = {description, std::move(factory)};
}

bool MethodRegistry::has(const std::string& name) const {
  return factories_.count(name) != 0;
}

std::unique_ptr<Method> MethodRegistry::create(const std::string& name,
                                               const YAML::Node& config) const {
  const auto it = factories_.find(name);
  if (it == factories_.end()) {
    std::string known;
    for (const auto& [n, f] : factories_) known += (known.empty() ? "" : ", ") + n;
    throw ConfigError(fmt::format("unknown method '{}': known methods are {}", name,
                                  known.empty() ? "(none)" : known));
  }
  return it->second.second(config);
}

std::vector<std::pair<std::string, std::string>> MethodRegistry::list() const {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& [name, entry] : factories_) out.emplace_back(name, entry.first);
  return out;
}

Estimate run_method(Method& method, const Frame& frame, const SE3& T_init, const Context& context) {
  const auto start = std::chrono::steady_clock::now();
  Estimate est;
  try {
    est = method.estimate(frame, T_init, context);
  } catch (const std::exception& e) {
    est = Estimate{};
    est.T_est = T_init;
    est.ok = false;
    est.converged = false;
    est.failure_reason = fmt::format("{} threw: {}", method.name(), e.what());
  }
  est.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (est.ok && !est.T_est.matrix().allFinite()) {
    est.ok = false;
    est.converged = false;
    est.failure_reason = fmt::format("{} returned a non-finite T_est", method.name());
  }
  return est;
}

}  // namespace calibench::methods
