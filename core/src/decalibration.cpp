#include "calibench/core/decalibration.hpp"

#include <cmath>
#include <sstream>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/random.hpp"

namespace calibench {

namespace {
constexpr double kDeg = M_PI / 180.0;
}

std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t stream, std::uint64_t index) {
  return splitmix64(splitmix64(splitmix64(seed) ^ (stream * kSplitMix64Increment)) ^ index);
}

DecalibRange DecalibRange::from_deg_m(double deg, double m) {
  return {deg * kDeg, m};
}

std::string DecalibRange::label() const {
  return fmt::format("{:g}deg/{:g}m", max_rotation_rad / kDeg, max_translation_m);
}

DecalibRange DecalibRange::parse(const std::string& text) {
  std::string s = text;
  for (const char* unit : {"deg", "m"}) {
    for (auto pos = s.find(unit); pos != std::string::npos; pos = s.find(unit))
      s.erase(pos, std::string(unit).size());
  }
  for (char& c : s)
    if (c == '/' || c == ',') c = ' ';
  std::istringstream in(s);
  double deg = 0, m = 0;
  std::string rest;
  if (!(in >> deg >> m) || (in >> rest) || !std::isfinite(deg) || !std::isfinite(m) || deg < 0 ||
      m < 0) {
    throw ConfigError(fmt::format(
        "decalibration range '{}': expected 'DEG,M' (for example '10,0.5' or '10deg/0.5m') with "
        "non-negative numbers",
        text));
  }
  return from_deg_m(deg, m);
}

std::vector<DecalibRange> DecalibRange::parse_list(const std::string& text) {
  std::vector<DecalibRange> out;
  std::string rest = text;
  while (!rest.empty()) {
    const auto cut = rest.find(';');
    out.push_back(parse(rest.substr(0, cut)));
    rest = cut == std::string::npos ? "" : rest.substr(cut + 1);
  }
  return out;
}

std::string to_string(DecalibProtocol p) {
  switch (p) {
    case DecalibProtocol::kUniformPerAxis:
      return "uniform";
    case DecalibProtocol::kMagnitudeThenDirection:
      return "magnitude";
    case DecalibProtocol::kFixedMagnitude:
      return "fixed";
  }
  return "unknown";
}

DecalibProtocol parse_protocol(const std::string& name) {
  if (name == "uniform" || name == "uniform-per-axis" || name == "lccnet")
    return DecalibProtocol::kUniformPerAxis;
  if (name == "magnitude" || name == "magnitude-then-direction" || name == "calibnet")
    return DecalibProtocol::kMagnitudeThenDirection;
  if (name == "fixed" || name == "fixed-magnitude") return DecalibProtocol::kFixedMagnitude;
  throw ConfigError(fmt::format(
      "unknown decalibration protocol '{}': expected uniform, magnitude or fixed", name));
}

DecalibrationSampler::DecalibrationSampler(DecalibRange range, DecalibProtocol protocol,
                                           std::uint64_t seed)
    : range_(range), protocol_(protocol), seed_(seed) {}

SE3 DecalibrationSampler::sample(std::uint64_t index) const {
  Rng rng(mix_seed(seed_, 0xDECA1B, index));
  const double R = range_.max_rotation_rad;
  const double T = range_.max_translation_m;
  switch (protocol_) {
    case DecalibProtocol::kUniformPerAxis: {
      const double roll = rng.uniform(-R, R), pitch = rng.uniform(-R, R), yaw = rng.uniform(-R, R);
      const Vec3 t(rng.uniform(-T, T), rng.uniform(-T, T), rng.uniform(-T, T));
      return make_transform(rotation_from_euler(roll, pitch, yaw), t);
    }
    case DecalibProtocol::kMagnitudeThenDirection: {
      const double angle = rng.uniform(0.0, R);
      const double norm = rng.uniform(0.0, T);
      const Vec3 axis = rng.unit_vector();
      const Vec3 dir = rng.unit_vector();
      return make_transform(Vec3(angle * axis), Vec3(norm * dir));
    }
    case DecalibProtocol::kFixedMagnitude: {
      const Vec3 axis = rng.unit_vector();
      const Vec3 dir = rng.unit_vector();
      return make_transform(Vec3(R * axis), Vec3(T * dir));
    }
  }
  return SE3::Identity();
}

}  // namespace calibench
