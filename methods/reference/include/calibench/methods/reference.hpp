#pragma once
// Reference methods that need no data: the baselines every results table needs, and the
// known-answer method the validator's statistics are checked against.
#include <cstdint>
#include <memory>
#include <string>

#include <yaml-cpp/yaml.h>

#include "calibench/methods/method.hpp"

namespace calibench::methods {

/// `identity`: returns T_init unchanged, the "no calibration" baseline. Takes no settings.
std::unique_ptr<Method> create_identity_method(const YAML::Node& config);

/// A distribution of a non-negative error magnitude (degrees or centimetres, see the owner).
struct MagnitudeDistribution {
  enum class Kind {
    kFixed,       ///< always `value`
    kUniform,     ///< uniform in [min, max]
    kHalfNormal,  ///< |N(0, sigma^2)|
    kGaussian3d,  ///< norm of an isotropic 3-D N(0, sigma^2 I) vector (chi with 3 dof, * sigma)
  };
  Kind kind = Kind::kFixed;
  double value = 0.0;
  double min = 0.0;
  double max = 0.0;
  double sigma = 0.0;
};
std::string to_string(MagnitudeDistribution::Kind kind);

/// Settings of `perturbed-oracle`. The estimate is T_est = T_delta * T_gt (the error in the
/// camera frame, as the decalibration sampler applies it), where R_delta turns by an angle
/// drawn from `rotation_deg` about a uniformly random axis and t_delta has a norm drawn from
/// `translation_cm` in a uniformly random direction. So E = T_est T_gt^-1 = T_delta: the
/// validator's rotation error (angle of R_E) is exactly the drawn angle and its translation
/// error (|t(E)|) exactly the drawn norm.
struct PerturbedOracleSettings {
  MagnitudeDistribution rotation_deg;    ///< degrees; default: fixed 0 (the exact ground truth)
  MagnitudeDistribution translation_cm;  ///< centimetres; default: fixed 0
  /// Probability that a call reports a failure (ok = false), to exercise failure counting.
  double failure_rate = 0.0;
};

/// Parses the YAML of `perturbed-oracle`:
///   rotation_deg:   {distribution: fixed|uniform|halfnormal|gaussian3d, value|min,max|sigma}
///   translation_cm: {same}
///   failure_rate:   0.0
/// Unknown keys, and parameters that do not belong to the chosen distribution, are ConfigErrors.
PerturbedOracleSettings parse_perturbed_oracle_settings(const YAML::Node& config);
YAML::Node to_yaml(const PerturbedOracleSettings& settings);

/// Draws one error: the rotation angle (rad) and translation norm (m) of the disturbance, and
/// whether this call fails. A pure function of (settings, seed).
struct OracleDraw {
  double angle_rad = 0.0;
  double norm_m = 0.0;
  Vec3 axis = Vec3::UnitX();
  Vec3 direction = Vec3::UnitX();
  bool fail = false;
};
OracleDraw draw_oracle_error(const PerturbedOracleSettings& settings, std::uint64_t seed);

/// `perturbed-oracle`: reads T_gt from the Frame (Frame::T_cam_lidar) and returns it disturbed
/// as above, seeded from Context::seed.
std::unique_ptr<Method> create_perturbed_oracle_method(const YAML::Node& config);

/// Registers `identity` and `perturbed-oracle`.
void register_reference_methods(MethodRegistry& registry);

}  // namespace calibench::methods
