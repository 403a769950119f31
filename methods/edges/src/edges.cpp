#include "calibench/edges/edges.hpp"

#include "calibench/methods/settings_reader.hpp"

namespace calibench::edges {

namespace {

methods::SettingsReader reader(EdgeSettings& s) {
  using methods::at_least;
  using methods::non_negative;
  using methods::positive;
  methods::SettingsReader r("edges");
  r.field("min_discontinuity_m", s.min_discontinuity_m, positive())
      .field("discontinuity_gamma", s.discontinuity_gamma, positive())
      .field("max_azimuth_gap_deg", s.max_azimuth_gap_deg, positive())
      .field("max_elevation_gap_deg", s.max_elevation_gap_deg, positive())
      .field("min_range_m", s.min_range_m, non_negative())
      .field("max_range_m", s.max_range_m, positive())
      .field("min_edge_points", s.min_edge_points, at_least(1))
      .field("edge_between_rays", s.edge_between_rays)
      .field("image_blur_px", s.image_blur_px, non_negative())
      .field("edge_saturation", s.edge_saturation, positive())
      .field<double>("idt_alpha", s.idt_alpha,
                     [](double v) { return v >= 0 && v <= 1 ? "" : "a number in [0, 1]"; })
      .field<double>("idt_gamma", s.idt_gamma,
                     [](double v) { return v > 0 && v < 1 ? "" : "a number in (0, 1)"; })
      .field("levels", s.levels, at_least(1))
      .field("coarse_blur_px", s.coarse_blur_px, non_negative())
      .field("fine_blur_px", s.fine_blur_px, non_negative())
      .field("rotation_only_levels", s.rotation_only_levels, at_least(0))
      .field<std::string>("ego_motion", s.ego_motion,
                          [](const std::string& v) {
                            return v == "known" || v == "fit" || v == "none"
                                       ? ""
                                       : "one of known, fit or none";
                          })
      .field("ego_speed_levels", s.ego_speed_levels, at_least(1))
      .field("sweep_period_s", s.sweep_period_s, positive())
      .field("max_ego_speed_mps", s.max_ego_speed_mps, positive())
      .field("loss_scale", s.loss_scale, positive())
      .field("max_iterations", s.max_iterations, at_least(1))
      .field("flat_tolerance", s.flat_tolerance, non_negative())
      .field("max_correction_factor", s.max_correction_factor, positive())
      .field("max_correction_deg", s.max_correction_deg, positive())
      .field("max_correction_m", s.max_correction_m, positive())
      .field("threads", s.threads, at_least(1));
  return r;
}

}  // namespace

EdgeSettings edge_settings_from_yaml(const YAML::Node& config) {
  EdgeSettings s;
  reader(s).read(config);
  if (s.max_range_m <= s.min_range_m)
    throw ConfigError("method 'edges': max_range_m must exceed min_range_m");
  return s;
}

YAML::Node to_yaml(const EdgeSettings& s) {
  YAML::Node n;
  n["min_discontinuity_m"] = s.min_discontinuity_m;
  n["discontinuity_gamma"] = s.discontinuity_gamma;
  n["max_azimuth_gap_deg"] = s.max_azimuth_gap_deg;
  n["max_elevation_gap_deg"] = s.max_elevation_gap_deg;
  n["min_range_m"] = s.min_range_m;
  n["max_range_m"] = s.max_range_m;
  n["min_edge_points"] = s.min_edge_points;
  n["edge_between_rays"] = s.edge_between_rays;
  n["image_blur_px"] = s.image_blur_px;
  n["edge_saturation"] = s.edge_saturation;
  n["idt_alpha"] = s.idt_alpha;
  n["idt_gamma"] = s.idt_gamma;
  n["levels"] = s.levels;
  n["coarse_blur_px"] = s.coarse_blur_px;
  n["fine_blur_px"] = s.fine_blur_px;
  n["rotation_only_levels"] = s.rotation_only_levels;
  n["ego_motion"] = s.ego_motion;
  n["ego_speed_levels"] = s.ego_speed_levels;
  n["sweep_period_s"] = s.sweep_period_s;
  n["max_ego_speed_mps"] = s.max_ego_speed_mps;
  n["loss_scale"] = s.loss_scale;
  n["max_iterations"] = s.max_iterations;
  n["flat_tolerance"] = s.flat_tolerance;
  n["max_correction_factor"] = s.max_correction_factor;
  n["max_correction_deg"] = s.max_correction_deg;
  n["max_correction_m"] = s.max_correction_m;
  n["threads"] = s.threads;
  return n;
}

methods::Estimate EdgeMethod::estimate(const Frame& frame, const SE3& T_init,
                                       const methods::Context& context) {
  std::vector<const Frame*> frames{&frame};
  for (const Frame* f : context.extra_frames)
    if (f != nullptr && f != &frame) frames.push_back(f);
  const EdgeObjective objective(frames, T_init, settings_);
  return objective.solve(context);
}

void register_edges_method(methods::MethodRegistry& registry) {
  registry.add("edges",
               "Edge alignment (Levinson & Thrun 2013): LiDAR depth edges on the image's inverse "
               "distance transform, Ceres, coarse to fine, multi-frame",
               [](const YAML::Node& config) {
                 return std::make_unique<EdgeMethod>(edge_settings_from_yaml(config));
               });
}

}  // namespace calibench::edges
