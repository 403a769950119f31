#include "calibench/methods/refined.hpp"

#include <chrono>

#include <fmt/format.h>

#include "calibench/core/error.hpp"

namespace calibench::methods {

RefinedMethod::RefinedMethod(std::unique_ptr<Method> inner, std::unique_ptr<Method> refiner)
    : inner_(std::move(inner)), refiner_(std::move(refiner)) {}

std::string RefinedMethod::name() const {
  return inner_->name() + "+" + refiner_->name();
}

YAML::Node RefinedMethod::settings() const {
  YAML::Node n;
  n["method"] = inner_->name();
  n["settings"] = inner_->settings();
  n["refine"] = refiner_->name();
  n["refine_settings"] = refiner_->settings();
  return n;
}

Estimate RefinedMethod::estimate(const Frame& frame, const SE3& T_init, const Context& context) {
  Estimate first = run_method(*inner_, frame, T_init, context);
  if (!first.ok) return first;
  Estimate est;
  est.stages = first.stages;
  est.stages.push_back({inner_->name(), first.T_est, first.seconds});
  est.diagnostics = first.diagnostics;
  est.provenance = first.provenance;
  const Estimate refined = run_method(*refiner_, frame, first.T_est, context);
  est.stages.push_back({"refine:" + refiner_->name(), refined.ok ? refined.T_est : first.T_est,
                        refined.seconds});
  for (const auto& [key, value] : refined.diagnostics) est.diagnostics["refine." + key] = value;
  for (const auto& [key, value] : refined.provenance) est.provenance["refine." + key] = value;
  est.iterations = first.iterations + refined.iterations;
  if (!refined.ok) {
    est.T_est = first.T_est;
    est.ok = false;
    est.converged = false;
    est.failure_reason = fmt::format("refinement by {} failed: {}", refiner_->name(),
                                     refined.failure_reason);
    return est;
  }
  est.T_est = refined.T_est;
  est.converged = first.converged && refined.converged;
  return est;
}

std::unique_ptr<Method> create_method(const std::string& name, const YAML::Node& config,
                                      const std::string& refine, const YAML::Node& refine_config) {
  auto& registry = MethodRegistry::instance();
  std::unique_ptr<Method> method = registry.create(name, config);
  if (refine.empty()) return method;
  std::unique_ptr<Method> refiner;
  try {
    refiner = registry.create(refine, refine_config);
  } catch (const ConfigError& e) {
    throw ConfigError(fmt::format("refine: {}", e.what()));
  }
  return std::make_unique<RefinedMethod>(std::move(method), std::move(refiner));
}

}  // namespace calibench::methods
