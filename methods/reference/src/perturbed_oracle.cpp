#include <cmath>
#include <set>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/yaml_reader.hpp"
#include "calibench/core/random.hpp"
#include "calibench/methods/reference.hpp"

namespace calibench::methods {

namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr const char* kWhere = "method 'perturbed-oracle'";

double read_number(const YAML::Node& node, const std::string& field) {
  try {
    const double v = node.as<double>();
    if (!std::isfinite(v)) throw YAML::Exception(node.Mark(), "not finite");
    return v;
  } catch (const YAML::Exception&) {
    throw ConfigError(fmt::format("{}: '{}' (line {}) must be a finite number", kWhere, field,
                                  node.Mark().line + 1));
  }
}

MagnitudeDistribution parse_distribution(const YAML::Node& node, const std::string& field) {
  if (!node.IsMap())
    throw ConfigError(
        fmt::format("{}: '{}' must be a mapping such as {{distribution: uniform, min: 0, max: 1}}",
                    kWhere, field));
  MagnitudeDistribution d;
  std::string kind = "fixed";
  if (node["distribution"]) kind = node["distribution"].as<std::string>();
  std::set<std::string> allowed{"distribution"};
  if (kind == "fixed") {
    d.kind = MagnitudeDistribution::Kind::kFixed;
    allowed.insert("value");
  } else if (kind == "uniform") {
    d.kind = MagnitudeDistribution::Kind::kUniform;
    allowed.insert({"min", "max"});
  } else if (kind == "halfnormal") {
    d.kind = MagnitudeDistribution::Kind::kHalfNormal;
    allowed.insert("sigma");
  } else if (kind == "gaussian3d") {
    d.kind = MagnitudeDistribution::Kind::kGaussian3d;
    allowed.insert("sigma");
  } else {
    throw ConfigError(fmt::format(
        "{}: {}.distribution '{}' is unknown: expected fixed, uniform, halfnormal or gaussian3d",
        kWhere, field, kind));
  }
  YamlReader(kWhere).check_keys(node, fmt::format("{} (distribution '{}')", field, kind),
                               std::vector<std::string>(allowed.begin(), allowed.end()));
  for (const auto& kv : node) {
    const std::string key = kv.first.as<std::string>();
    if (key == "value") d.value = read_number(kv.second, field + ".value");
    if (key == "min") d.min = read_number(kv.second, field + ".min");
    if (key == "max") d.max = read_number(kv.second, field + ".max");
    if (key == "sigma") d.sigma = read_number(kv.second, field + ".sigma");
  }
  if (d.value < 0 || d.min < 0 || d.max < d.min || d.sigma < 0)
    throw ConfigError(fmt::format(
        "{}: '{}' needs non-negative magnitudes with min <= max (got value {}, min {}, max {}, "
        "sigma {})",
        kWhere, field, d.value, d.min, d.max, d.sigma));
  return d;
}

YAML::Node distribution_yaml(const MagnitudeDistribution& d) {
  YAML::Node n;
  n["distribution"] = to_string(d.kind);
  switch (d.kind) {
    case MagnitudeDistribution::Kind::kFixed:
      n["value"] = d.value;
      break;
    case MagnitudeDistribution::Kind::kUniform:
      n["min"] = d.min;
      n["max"] = d.max;
      break;
    case MagnitudeDistribution::Kind::kHalfNormal:
    case MagnitudeDistribution::Kind::kGaussian3d:
      n["sigma"] = d.sigma;
      break;
  }
  return n;
}

double draw(const MagnitudeDistribution& d, Rng& rng) {
  switch (d.kind) {
    case MagnitudeDistribution::Kind::kFixed:
      return d.value;
    case MagnitudeDistribution::Kind::kUniform:
      return rng.uniform(d.min, d.max);
    case MagnitudeDistribution::Kind::kHalfNormal:
      return std::abs(rng.normal(0.0, d.sigma));
    case MagnitudeDistribution::Kind::kGaussian3d: {
      const Vec3 v(rng.normal(), rng.normal(), rng.normal());
      return d.sigma * v.norm();
    }
  }
  return 0.0;
}

class PerturbedOracle final : public Method {
 public:
  explicit PerturbedOracle(PerturbedOracleSettings settings) : settings_(settings) {}
  std::string name() const override { return "perturbed-oracle"; }
  YAML::Node settings() const override { return to_yaml(settings_); }
  Estimate estimate(const Frame& frame, const SE3&, const Context& context) override {
    const OracleDraw d = draw_oracle_error(settings_, context.seed);
    Estimate est;
    const SE3& T_gt = frame.T_cam_lidar;
    // T_est = T_delta * T_gt, the injected error in the camera frame as the decalibration
    // sampler draws it, so the residual E = T_est T_gt^-1 is T_delta: the validator's rotation
    // and translation errors are exactly the injected angle and length.
    const SE3 T_delta = make_transform(Mat3(so3_exp(d.angle_rad * d.axis)),
                                       Vec3(d.norm_m * d.direction));
    est.T_est = T_delta * T_gt;
    est.diagnostics["injected_rotation_deg"] = d.angle_rad / kDeg;
    est.diagnostics["injected_translation_cm"] = d.norm_m * 100.0;
    if (d.fail) {
      est.ok = false;
      est.converged = false;
      est.failure_reason = "perturbed-oracle: injected failure (failure_rate)";
    }
    return est;
  }

 private:
  PerturbedOracleSettings settings_;
};

}  // namespace

std::string to_string(MagnitudeDistribution::Kind kind) {
  switch (kind) {
    case MagnitudeDistribution::Kind::kFixed:
      return "fixed";
    case MagnitudeDistribution::Kind::kUniform:
      return "uniform";
    case MagnitudeDistribution::Kind::kHalfNormal:
      return "halfnormal";
    case MagnitudeDistribution::Kind::kGaussian3d:
      return "gaussian3d";
  }
  return "unknown";
}

PerturbedOracleSettings parse_perturbed_oracle_settings(const YAML::Node& config) {
  PerturbedOracleSettings s;
  if (!config || config.IsNull()) return s;
  YamlReader(kWhere).check_keys(config, "the settings",
                                {"rotation_deg", "translation_cm", "failure_rate"});
  for (const auto& kv : config) {
    const std::string key = kv.first.as<std::string>();
    if (key == "rotation_deg") {
      s.rotation_deg = parse_distribution(kv.second, key);
    } else if (key == "translation_cm") {
      s.translation_cm = parse_distribution(kv.second, key);
    } else {  // failure_rate
      s.failure_rate = read_number(kv.second, key);
      if (s.failure_rate < 0 || s.failure_rate > 1)
        throw ConfigError(fmt::format("{}: failure_rate must lie in [0, 1]", kWhere));
    }
  }
  return s;
}

YAML::Node to_yaml(const PerturbedOracleSettings& settings) {
  YAML::Node n;
  n["rotation_deg"] = distribution_yaml(settings.rotation_deg);
  n["translation_cm"] = distribution_yaml(settings.translation_cm);
  n["failure_rate"] = settings.failure_rate;
  return n;
}

OracleDraw draw_oracle_error(const PerturbedOracleSettings& settings, std::uint64_t seed) {
  Rng rng(splitmix64(seed ^ 0x0AC1E5EEDULL));
  OracleDraw d;
  d.angle_rad = draw(settings.rotation_deg, rng) * kDeg;
  d.norm_m = draw(settings.translation_cm, rng) / 100.0;
  d.axis = rng.unit_vector();
  d.direction = rng.unit_vector();
  d.fail = settings.failure_rate > 0 && rng.uniform() < settings.failure_rate;
  return d;
}

std::unique_ptr<Method> create_perturbed_oracle_method(const YAML::Node& config) {
  return std::make_unique<PerturbedOracle>(parse_perturbed_oracle_settings(config));
}

}  // namespace calibench::methods
