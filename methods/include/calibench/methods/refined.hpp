#pragma once
// A method followed by a refinement stage (`refine: edges` on a sweep's method entry): the
// inner method runs from T_init, the refiner from the inner method's estimate. The record's
// stages hold the inner method's own stages, then the inner estimate (named after the inner
// method) and the refined estimate ("refine:<refiner>"), so the validator measures the error
// before and after refinement in one trial, as it does for a ladder's stages.
#include <memory>
#include <string>

#include "calibench/methods/method.hpp"

namespace calibench::methods {

class RefinedMethod final : public Method {
 public:
  RefinedMethod(std::unique_ptr<Method> inner, std::unique_ptr<Method> refiner);
  /// "<inner>+<refiner>".
  std::string name() const override;
  /// {method, settings, refine, refine_settings}.
  YAML::Node settings() const override;
  /// A failed inner method is the answer as it is (nothing to refine). A failed refinement is
  /// a failure with the refiner's reason, T_est the inner estimate.
  Estimate estimate(const Frame& frame, const SE3& T_init, const Context& context) override;

 private:
  std::unique_ptr<Method> inner_, refiner_;
};

/// Creates `name` from the registry, wrapped in a RefinedMethod when `refine` names a
/// refiner (empty: the method alone). ConfigErrors name the refiner when it is the one at fault.
std::unique_ptr<Method> create_method(const std::string& name, const YAML::Node& config,
                                      const std::string& refine = {},
                                      const YAML::Node& refine_config = {});

}  // namespace calibench::methods
