#include "calibench/mutual_info/mutual_info.hpp"

#include "calibench/methods/settings_reader.hpp"

namespace calibench::mutual_info {

MutualInfoSettings mutual_info_settings_from_yaml(const YAML::Node& config) {
  using methods::at_least;
  using methods::non_negative;
  using methods::positive;
  MutualInfoSettings s;
  std::string objective = "mi";
  methods::SettingsReader r("mutual_info");
  r.field<std::string>("objective", objective,
                       [](std::string v) { return v == "mi" || v == "nid" ? "" : "mi or nid"; })
      .field("bins", s.bins, at_least(4))
      .field("min_range_m", s.min_range_m, non_negative())
      .field("max_range_m", s.max_range_m, positive())
      .field("min_points", s.min_points, at_least(1))
      .field("max_points_per_frame", s.max_points_per_frame, at_least(1))
      .field("levels", s.levels, at_least(1))
      .field("coarse_blur_px", s.coarse_blur_px, non_negative())
      .field("max_iterations", s.max_iterations, at_least(1))
      .field("flat_tolerance", s.flat_tolerance, non_negative())
      .field("max_correction_factor", s.max_correction_factor, positive())
      .field("max_correction_deg", s.max_correction_deg, positive())
      .field("max_correction_m", s.max_correction_m, positive())
      .field<std::string>("ego_motion", s.ego_motion,
                          [](const std::string& v) {
                            return v == "known" || v == "none" ? "" : "known or none";
                          })
      .field("sweep_period_s", s.sweep_period_s, positive());
  r.read(config);
  s.objective = objective == "nid" ? Objective::kNormalisedDistance : Objective::kMutualInformation;
  if (s.max_range_m <= s.min_range_m)
    throw ConfigError("method 'mutual_info': max_range_m must exceed min_range_m");
  return s;
}

YAML::Node to_yaml(const MutualInfoSettings& s) {
  YAML::Node n;
  n["objective"] = s.objective == Objective::kNormalisedDistance ? "nid" : "mi";
  n["bins"] = s.bins;
  n["min_range_m"] = s.min_range_m;
  n["max_range_m"] = s.max_range_m;
  n["min_points"] = s.min_points;
  n["max_points_per_frame"] = s.max_points_per_frame;
  n["levels"] = s.levels;
  n["coarse_blur_px"] = s.coarse_blur_px;
  n["max_iterations"] = s.max_iterations;
  n["flat_tolerance"] = s.flat_tolerance;
  n["max_correction_factor"] = s.max_correction_factor;
  n["max_correction_deg"] = s.max_correction_deg;
  n["max_correction_m"] = s.max_correction_m;
  n["ego_motion"] = s.ego_motion;
  n["sweep_period_s"] = s.sweep_period_s;
  return n;
}

methods::Estimate MutualInfoMethod::estimate(const Frame& frame, const SE3& T_init,
                                             const methods::Context& context) {
  std::vector<const Frame*> frames{&frame};
  for (const Frame* f : context.extra_frames)
    if (f != nullptr && f != &frame) frames.push_back(f);
  const MutualInfoObjective objective(frames, T_init, settings_);
  return objective.solve(context);
}

void register_mutual_info_method(methods::MethodRegistry& registry) {
  registry.add("mutual_info",
               "Mutual information of LiDAR reflectivity and grey level (Pandey et al. 2015): "
               "Parzen histogram, Ceres L-BFGS over SE(3), coarse to fine, multi-frame",
               [](const YAML::Node& config) {
                 return std::make_unique<MutualInfoMethod>(mutual_info_settings_from_yaml(config));
               });
}

}  // namespace calibench::mutual_info
