#include "calibench/methods/reference.hpp"

namespace calibench::methods {

void register_reference_methods(MethodRegistry& registry) {
  registry.add("identity", "returns T_init unchanged (the no-calibration baseline)",
               create_identity_method);
  registry.add("perturbed-oracle",
               "returns T_gt disturbed by a known error distribution (validator self-check)",
               create_perturbed_oracle_method);
}

}  // namespace calibench::methods
