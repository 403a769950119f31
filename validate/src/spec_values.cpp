// The small value types of a sweep spec: success thresholds, robustness parameters and their
// names, a method's ranges, and the built-in range lists.
#include "calibench/validate/spec.hpp"

#include <algorithm>
#include <sstream>

#include <fmt/format.h>

#include "calibench/core/defaults.hpp"
#include "calibench/core/error.hpp"

namespace calibench::validate {

std::string SuccessThreshold::label() const {
  return fmt::format("{:g}deg/{:g}cm", rotation_deg, translation_cm);
}

SuccessThreshold SuccessThreshold::parse(const std::string& text) {
  std::string s = text;
  for (const char* unit : {"deg", "cm"})
    for (auto pos = s.find(unit); pos != std::string::npos; pos = s.find(unit))
      s.erase(pos, std::string(unit).size());
  for (char& c : s)
    if (c == '/' || c == ',') c = ' ';
  std::istringstream in(s);
  SuccessThreshold t;
  std::string rest;
  if (!(in >> t.rotation_deg >> t.translation_cm) || (in >> rest) || t.rotation_deg < 0 ||
      t.translation_cm < 0)
    throw ConfigError(fmt::format(
        "success threshold '{}': expected 'DEG/CMcm' such as '1deg/2.5cm' (non-negative)", text));
  return t;
}

std::string to_string(RobustnessParam p) {
  switch (p) {
    case RobustnessParam::kIntrinsicsError:
      return "intrinsics_error";
    case RobustnessParam::kImageNoiseSigma:
      return "image_noise_sigma";
    case RobustnessParam::kImageBlurSigma:
      return "image_blur_sigma";
    case RobustnessParam::kRangeNoiseSigma:
      return "range_noise_sigma";
    case RobustnessParam::kRayDropRate:
      return "ray_drop_rate";
    case RobustnessParam::kTimeOffset:
      return "time_offset_s";
    case RobustnessParam::kSceneDensity:
      return "scene_density";
  }
  return "unknown";
}

RobustnessParam parse_robustness_param(const std::string& name) {
  for (RobustnessParam p : {RobustnessParam::kIntrinsicsError, RobustnessParam::kImageNoiseSigma,
                            RobustnessParam::kImageBlurSigma, RobustnessParam::kRangeNoiseSigma,
                            RobustnessParam::kRayDropRate, RobustnessParam::kTimeOffset,
                            RobustnessParam::kSceneDensity})
    if (to_string(p) == name) return p;
  throw ConfigError(fmt::format(
      "unknown robustness parameter '{}': expected intrinsics_error, image_noise_sigma, "
      "image_blur_sigma, range_noise_sigma, ray_drop_rate, time_offset_s or scene_density",
      name));
}

bool is_load_time(RobustnessParam p) {
  return p != RobustnessParam::kTimeOffset && p != RobustnessParam::kSceneDensity;
}

bool MethodSpec::runs_at(std::size_t range_index) const {
  return ranges.empty() || std::find(ranges.begin(), ranges.end(), range_index) != ranges.end();
}

std::vector<DecalibRange> lccnet_ladder() {
  return lccnet_ladder_ranges();
}

std::vector<DecalibRange> paper_ranges() {
  return {DecalibRange::from_deg_m(25, 1.5), DecalibRange::from_deg_m(10, 0.5)};
}

}  // namespace calibench::validate
