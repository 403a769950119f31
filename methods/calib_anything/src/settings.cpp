#include "calibench/calib_anything/settings.hpp"

#include <functional>
#include <map>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/yaml_reader.hpp"

namespace calibench::calib_anything {
namespace {

// A table of setters per key: unknown keys are errors, every value is checked by type.
using Setter = std::function<void(const YAML::Node&, const std::string& key)>;

const YamlReader& reader() {
  static const YamlReader r("calib-anything settings");
  return r;
}

template <typename T>
T read_scalar(const YAML::Node& value, const std::string& key) {
  if constexpr (std::is_same_v<T, bool>) {
    return reader().as_boolean(value, key);
  } else if constexpr (std::is_floating_point_v<T>) {
    return static_cast<T>(reader().as_number(value, key));
  } else if constexpr (std::is_integral_v<T>) {
    const std::int64_t x = reader().as_integer(value, key);
    if (std::is_unsigned_v<T> && x < 0)
      reader().fail(value, key, fmt::format("expected a non-negative integer, got {}", x));
    return static_cast<T>(x);
  } else {
    return reader().as_string(value, key);
  }
}

template <typename T>
Setter set(T& field) {
  return [&field](const YAML::Node& value, const std::string& key) {
    field = read_scalar<T>(value, key);
  };
}

Setter set_list(std::vector<double>& field) {
  return [&field](const YAML::Node& value, const std::string& key) {
    if (!value.IsSequence())
      throw ConfigError(
          fmt::format("calib-anything setting '{}': expected a list of numbers", key));
    field.clear();
    for (const auto& x : value) field.push_back(read_scalar<double>(x, key));
  };
}

template <typename E>
Setter set_enum(E& field, std::map<std::string, E> names) {
  return [&field, names](const YAML::Node& value, const std::string& key) {
    const std::string text = read_scalar<std::string>(value, key);
    const auto it = names.find(text);
    if (it == names.end()) {
      std::string known;
      for (const auto& [n, e] : names) known += (known.empty() ? "" : ", ") + n;
      reader().fail(value, key, fmt::format("'{}' is not one of {}", text, known));
    }
    field = it->second;
  };
}

void apply(const YAML::Node& node, const std::string& prefix,
           const std::map<std::string, Setter>& setters,
           const std::map<std::string, std::function<void(const YAML::Node&)>>& sections = {}) {
  if (!node || node.IsNull()) return;
  if (!node.IsMap()) {
    throw ConfigError(fmt::format("calib-anything settings{}: expected a map",
                                  prefix.empty() ? "" : " '" + prefix + "'"));
  }
  std::vector<std::string> known;
  for (const auto& [n, f] : setters) known.push_back(n);
  for (const auto& [n, f] : sections) known.push_back(n);
  reader().check_keys(node, prefix.empty() ? "the settings" : "'" + prefix + "'", known);
  for (const auto& entry : node) {
    const std::string key = entry.first.as<std::string>();
    const std::string full = prefix.empty() ? key : prefix + "." + key;
    if (const auto s = setters.find(key); s != setters.end()) {
      s->second(entry.second, full);
    } else {
      sections.at(key)(entry.second);
    }
  }
}

const std::map<std::string, Profile> kProfiles{{"calibench", Profile::kCalibench},
                                               {"paper", Profile::kPaper}};
const std::map<std::string, MaskSource> kMaskSources{
    {"builtin", MaskSource::kBuiltin}, {"sam", MaskSource::kSam}, {"gt", MaskSource::kGroundTruth}};
const std::map<std::string, ScoreForm> kForms{
    {"paper", ScoreForm::kPaper}, {"code", ScoreForm::kCode}, {"balanced", ScoreForm::kBalanced}};
const std::map<std::string, SegmenterAlgorithm> kSegmenterAlgorithms{
    {"graph", SegmenterAlgorithm::kGraph},
    {"slic", SegmenterAlgorithm::kSlic},
    {"seeds", SegmenterAlgorithm::kSeeds},
    {"lsc", SegmenterAlgorithm::kLsc}};
const std::map<std::string, MaskWeight> kMaskWeights{
    {"points", MaskWeight::kPoints}, {"sqrt", MaskWeight::kSqrt}, {"equal", MaskWeight::kEqual}};
const std::map<std::string, SegmentTerm> kSegmentTerms{{"paper", SegmentTerm::kPaper},
                                                       {"nmi", SegmentTerm::kNmi}};
const std::map<std::string, NormalTerm> kNormalTerms{{"squared", NormalTerm::kSquared},
                                                     {"absolute", NormalTerm::kAbsolute}};
const std::map<std::string, Schedule> kSchedules{{"paper", Schedule::kPaper},
                                                 {"random-rounds", Schedule::kRandomRounds},
                                                 {"coarse-to-fine", Schedule::kCoarseToFine}};

template <typename E>
std::string name_of(const std::map<std::string, E>& names, E value) {
  for (const auto& [n, e] : names)
    if (e == value) return n;
  return "?";
}

void weights(ScoreWeights& w, const YAML::Node& node, const std::string& prefix) {
  apply(node, prefix,
        {{"normal", set(w.normal)},
         {"intensity", set(w.intensity)},
         {"segment", set(w.segment)},
         {"mask_count", set(w.mask_count)},
         {"cluster", set(w.cluster)}});
}

YAML::Node weights_yaml(const ScoreWeights& w) {
  YAML::Node n;
  n["normal"] = w.normal;
  n["intensity"] = w.intensity;
  n["segment"] = w.segment;
  n["mask_count"] = w.mask_count;
  n["cluster"] = w.cluster;
  return n;
}

void check(bool ok, const std::string& what) {
  if (!ok) throw ConfigError("calib-anything: " + what);
}

void read_segmenter(SegmenterSettings& seg, const YAML::Node& n) {
  apply(n, "segmenter",
        {{"algorithm", set_enum(seg.algorithm, kSegmenterAlgorithms)},
         {"region_size", set(seg.region_size)},
         {"hierarchy_k", set_list(seg.hierarchy_k)},
         {"sigma", set(seg.sigma)},
         {"k", set(seg.k)},
         {"min_size", set(seg.min_size)},
         {"min_area_fraction", set(seg.min_area_fraction)},
         {"merge_color_distance", set(seg.merge_color_distance)},
         {"max_masks", set(seg.max_masks)},
         {"edge_band", set(seg.edge_band)}});
}

void read_preprocess(PreprocessSettings& pre, const YAML::Node& n) {
  apply(n, "preprocess",
        {{"voxel_leaf_m", set(pre.voxel_leaf_m)},
         {"normal_k", set(pre.normal_k)},
         {"crop_margin_px", set(pre.crop_margin_px)},
         {"min_depth_m", set(pre.min_depth_m)},
         {"plane_distance_m", set(pre.plane_distance_m)},
         {"plane_normal_weight", set(pre.plane_normal_weight)},
         {"plane_max_iterations", set(pre.plane_max_iterations)},
         {"min_plane_points", set(pre.min_plane_points)},
         {"max_planes", set(pre.max_planes)},
         {"cluster_tolerance_m", set(pre.cluster_tolerance_m)},
         {"min_cluster_points", set(pre.min_cluster_points)},
         {"max_cluster_points", set(pre.max_cluster_points)},
         {"min_points", set(pre.min_points)}});
}

void read_score(ScoreSettings& sc, const YAML::Node& n) {
  apply(n, "score",
        {{"form", set_enum(sc.form, kForms)},
         {"normal_term", set_enum(sc.normal_term, kNormalTerms)},
         {"mask_weight", set_enum(sc.mask_weight, kMaskWeights)},
         {"segment_term", set_enum(sc.segment_term, kSegmentTerms)},
         {"min_mask_pixels_divisor", set(sc.min_mask_pixels_divisor)},
         {"min_mask_pixels_cap", set(sc.min_mask_pixels_cap)},
         {"min_points_per_mask", set(sc.min_points_per_mask)},
         {"min_mask_fill", set(sc.min_mask_fill)},
         {"point_range_top", set(sc.point_range_top)},
         {"point_range_bottom", set(sc.point_range_bottom)},
         {"bottom_band_min_ratio", set(sc.bottom_band_min_ratio)},
         {"min_projected_ratio", set(sc.min_projected_ratio)},
         {"min_scored_ratio", set(sc.min_scored_ratio)},
         {"coverage_exponent", set(sc.coverage_exponent)},
         {"coverage_tolerance", set(sc.coverage_tolerance)}},
        {{"paper_weights",
          [&](const YAML::Node& w) { weights(sc.paper_weights, w, "score.paper_weights"); }},
         {"code_weights",
          [&](const YAML::Node& w) { weights(sc.code_weights, w, "score.code_weights"); }},
         {"balanced_weights", [&](const YAML::Node& w) {
            weights(sc.balanced_weights, w, "score.balanced_weights");
          }}});
}

void read_search(SearchSettings& se, const YAML::Node& n) {
  apply(n, "search",
        {{"schedule", set_enum(se.schedule, kSchedules)},
         {"rotation_range_deg", set(se.rotation_range_deg)},
         {"translation_range_m", set(se.translation_range_m)},
         {"coarse_half_steps", set(se.coarse_half_steps)},
         {"fine_half_width", set(se.fine_half_width)},
         {"fine_step", set(se.fine_step)},
         {"random_samples", set(se.random_samples)},
         {"random_rotation", set(se.random_rotation)},
         {"random_translation_m", set(se.random_translation_m)},
         {"random_min_translation_m", set(se.random_min_translation_m)},
         {"final_rotation_grid", set(se.final_rotation_grid)},
         {"rounds_samples", set(se.rounds_samples)},
         {"rounds_rotation_shrink", set(se.rounds_rotation_shrink)},
         {"rounds_translation_shrink", set(se.rounds_translation_shrink)},
         {"rounds_stop_rotation_deg", set(se.rounds_stop_rotation_deg)},
         {"pyramid_stride", set(se.pyramid_stride)},
         {"pyramid_keep", set(se.pyramid_keep)},
         {"min_improvement", set(se.min_improvement)},
         {"c2f_rotation_range_deg", set(se.c2f_rotation_range_deg)},
         {"c2f_rotation_step_deg", set(se.c2f_rotation_step_deg)},
         {"c2f_stride", set(se.c2f_stride)},
         {"c2f_keep", set(se.c2f_keep)},
         {"c2f_min_separation_deg", set(se.c2f_min_separation_deg)},
         {"c2f_translation_step_m", set(se.c2f_translation_step_m)},
         {"c2f_rounds", set(se.c2f_rounds)},
         {"c2f_samples", set(se.c2f_samples)},
         {"c2f_polish_step_m", set(se.c2f_polish_step_m)},
         {"c2f_polish_half_steps", set(se.c2f_polish_half_steps)},
         {"threads", set(se.threads)}});
}

void read_edge_refine(EdgeRefineSettings& e, const YAML::Node& n) {
  apply(n, "edge_refine",
        {{"enabled", set(e.enabled)},
         {"blur_px", set(e.blur_px)},
         {"canny_low", set(e.canny_low)},
         {"canny_high", set(e.canny_high)},
         {"sigma_px", set(e.sigma_px)},
         {"jump_m", set(e.jump_m)},
         {"jump_rel", set(e.jump_rel)},
         {"ring_elevations_deg", set_list(e.ring_elevations_deg)},
         {"firings_per_revolution", set(e.firings_per_revolution)},
         {"min_smooth_run", set(e.min_smooth_run)},
         {"sample_stride", set(e.sample_stride)},
         {"rotation_range_deg", set(e.rotation_range_deg)},
         {"translation_range_m", set(e.translation_range_m)},
         {"hold_optical_axis", set(e.hold_optical_axis)},
         {"rounds", set(e.rounds)},
         {"samples", set(e.samples)},
         {"min_edge_points", set(e.min_edge_points)},
         {"min_improvement", set(e.min_improvement)}});
}

// Every setting's range, checked after the YAML is read (the errors name the setting).
void check_settings(const CalibAnythingSettings& s) {
  const auto& seg = s.segmenter;
  const auto& pre = s.preprocess;
  const auto& sc = s.score;
  const auto& se = s.search;
  check(s.masks != MaskSource::kSam || !s.sam_dir.empty(), "masks: sam needs sam_dir: PATH");
  check(s.masks == MaskSource::kSam || s.sam_dir.empty(),
        "sam_dir is given but masks is not 'sam'");
  check(pre.voxel_leaf_m > 0.0, "preprocess.voxel_leaf_m must be > 0");
  check(pre.normal_k >= 3, "preprocess.normal_k must be >= 3");
  check(pre.max_planes >= 0, "preprocess.max_planes must be >= 0");
  check(pre.min_cluster_points >= 1 && pre.max_cluster_points >= pre.min_cluster_points,
        "preprocess: need 1 <= min_cluster_points <= max_cluster_points");
  check(seg.k > 0.0 && seg.sigma >= 0.0 && seg.min_size >= 1,
        "segmenter: k > 0, sigma >= 0, "
        "min_size >= 1");
  check(seg.region_size >= 4, "segmenter.region_size must be >= 4");
  for (double k : seg.hierarchy_k) check(k > 0.0, "segmenter.hierarchy_k: every k must be > 0");
  check(seg.max_masks >= 1 && seg.max_masks <= 255, "segmenter.max_masks must be in [1, 255]");
  check(sc.point_range_top >= 0.0 && sc.point_range_top < sc.point_range_bottom &&
            sc.point_range_bottom <= 1.0,
        "score: need 0 <= point_range_top < point_range_bottom <= 1");
  check(sc.coverage_exponent >= 0.0 && sc.coverage_tolerance > 0.0 && sc.coverage_tolerance <= 1.0,
        "score: coverage_exponent must be >= 0 and coverage_tolerance in (0, 1]");
  check(se.coarse_half_steps >= 1, "search.coarse_half_steps must be >= 1");
  check(se.fine_step > 0.0 && se.fine_half_width >= 0.0, "search: fine_step must be > 0");
  check(se.random_samples >= 0 && se.rounds_samples >= 1, "search: sample counts must be >= 0");
  check(se.rotation_range_deg >= 0.0 && se.translation_range_m >= 0.0,
        "search: ranges must be >= 0");
  check(se.random_translation_m > 0.0 && se.random_min_translation_m > 0.0,
        "search: random_translation_m and random_min_translation_m must be > 0");
  check(se.rounds_rotation_shrink > 1.0 && se.rounds_translation_shrink > 1.0 &&
            se.rounds_stop_rotation_deg > 0.0,
        "search: rounds shrink factors must be > 1 and the stop rotation > 0");
  check(se.pyramid_stride >= 1 && se.pyramid_keep >= 1,
        "search: pyramid_stride and "
        "pyramid_keep must be >= 1");
  check(se.threads >= 0, "search.threads must be >= 0");
  check(se.c2f_rotation_range_deg > 0.0 && se.c2f_rotation_step_deg > 0.0 &&
            se.c2f_translation_step_m > 0.0,
        "search: c2f ranges and steps must be > 0");
  check(se.c2f_polish_step_m >= 0.0 && se.c2f_polish_half_steps >= 1,
        "search: c2f_polish_step_m must be >= 0 and c2f_polish_half_steps >= 1");
  check(se.c2f_stride >= 1 && se.c2f_keep >= 1 && se.c2f_rounds >= 0 && se.c2f_samples >= 1,
        "search: c2f_stride, c2f_keep, c2f_samples must be >= 1 and c2f_rounds >= 0");
  check(se.min_improvement >= 0.0, "search.min_improvement must be >= 0");
  const auto& er = s.edge_refine;
  check(er.blur_px >= 0.0 && er.sigma_px > 0.0, "edge_refine: blur_px must be >= 0, sigma_px > 0");
  check(er.canny_low >= 0.0 && er.canny_high >= er.canny_low,
        "edge_refine: need 0 <= canny_low <= canny_high");
  check(er.jump_m > 0.0 && er.jump_rel >= 0.0, "edge_refine: jump_m must be > 0, jump_rel >= 0");
  check(er.firings_per_revolution > 0.0, "edge_refine.firings_per_revolution must be > 0");
  check(er.min_smooth_run >= 0, "edge_refine.min_smooth_run must be >= 0");
  check(er.sample_stride >= 1 && er.rounds >= 0 && er.samples >= 1 && er.min_edge_points >= 1,
        "edge_refine: sample_stride, samples, min_edge_points must be >= 1 and rounds >= 0");
  check(er.rotation_range_deg >= 0.0 && er.translation_range_m >= 0.0 &&
            er.min_improvement >= 0.0,
        "edge_refine: ranges and min_improvement must be >= 0");
}

}  // namespace

CalibAnythingSettings paper_settings() {
  CalibAnythingSettings s;
  s.profile = Profile::kPaper;
  s.score.segment_term = SegmentTerm::kPaper;
  s.score.coverage_exponent = 0.0;
  s.search.schedule = Schedule::kPaper;
  return s;
}

CalibAnythingSettings settings_from_yaml(const YAML::Node& node) {
  CalibAnythingSettings s;
  // The profile first: it sets the defaults that the other keys override, in any key order.
  if (node && node.IsMap() && node["profile"]) {
    set_enum(s.profile, kProfiles)(node["profile"], "profile");
    if (s.profile == Profile::kPaper) s = paper_settings();
  }
  apply(node, "",
        {{"profile", set_enum(s.profile, kProfiles)},
         {"masks", set_enum(s.masks, kMaskSources)},
         {"sam_dir", set(s.sam_dir)},
         {"sam_edge_band", set(s.sam_edge_band)}},
        {{"segmenter", [&](const YAML::Node& n) { read_segmenter(s.segmenter, n); }},
         {"preprocess", [&](const YAML::Node& n) { read_preprocess(s.preprocess, n); }},
         {"score", [&](const YAML::Node& n) { read_score(s.score, n); }},
         {"search", [&](const YAML::Node& n) { read_search(s.search, n); }},
         {"edge_refine", [&](const YAML::Node& n) { read_edge_refine(s.edge_refine, n); }}});
  check_settings(s);
  return s;
}

YAML::Node settings_to_yaml(const CalibAnythingSettings& s) {
  YAML::Node n;
  n["profile"] = to_string(s.profile);
  n["masks"] = to_string(s.masks);
  if (!s.sam_dir.empty()) n["sam_dir"] = s.sam_dir;
  n["sam_edge_band"] = s.sam_edge_band;
  YAML::Node seg;
  seg["algorithm"] = to_string(s.segmenter.algorithm);
  seg["region_size"] = s.segmenter.region_size;
  seg["hierarchy_k"] = YAML::Node(YAML::NodeType::Sequence);
  for (double k : s.segmenter.hierarchy_k) seg["hierarchy_k"].push_back(k);
  seg["sigma"] = s.segmenter.sigma;
  seg["k"] = s.segmenter.k;
  seg["min_size"] = s.segmenter.min_size;
  seg["min_area_fraction"] = s.segmenter.min_area_fraction;
  seg["merge_color_distance"] = s.segmenter.merge_color_distance;
  seg["max_masks"] = s.segmenter.max_masks;
  seg["edge_band"] = s.segmenter.edge_band;
  n["segmenter"] = seg;
  const auto& p = s.preprocess;
  YAML::Node pre;
  pre["voxel_leaf_m"] = p.voxel_leaf_m;
  pre["normal_k"] = p.normal_k;
  pre["crop_margin_px"] = p.crop_margin_px;
  pre["min_depth_m"] = p.min_depth_m;
  pre["plane_distance_m"] = p.plane_distance_m;
  pre["plane_normal_weight"] = p.plane_normal_weight;
  pre["plane_max_iterations"] = p.plane_max_iterations;
  pre["min_plane_points"] = p.min_plane_points;
  pre["max_planes"] = p.max_planes;
  pre["cluster_tolerance_m"] = p.cluster_tolerance_m;
  pre["min_cluster_points"] = p.min_cluster_points;
  pre["max_cluster_points"] = p.max_cluster_points;
  pre["min_points"] = p.min_points;
  n["preprocess"] = pre;
  const auto& c = s.score;
  YAML::Node sc;
  sc["form"] = to_string(c.form);
  sc["normal_term"] = to_string(c.normal_term);
  sc["paper_weights"] = weights_yaml(c.paper_weights);
  sc["code_weights"] = weights_yaml(c.code_weights);
  sc["balanced_weights"] = weights_yaml(c.balanced_weights);
  sc["mask_weight"] = to_string(c.mask_weight);
  sc["segment_term"] = to_string(c.segment_term);
  sc["min_mask_pixels_divisor"] = c.min_mask_pixels_divisor;
  sc["min_mask_pixels_cap"] = c.min_mask_pixels_cap;
  sc["min_points_per_mask"] = c.min_points_per_mask;
  sc["min_mask_fill"] = c.min_mask_fill;
  sc["point_range_top"] = c.point_range_top;
  sc["point_range_bottom"] = c.point_range_bottom;
  sc["bottom_band_min_ratio"] = c.bottom_band_min_ratio;
  sc["min_projected_ratio"] = c.min_projected_ratio;
  sc["min_scored_ratio"] = c.min_scored_ratio;
  sc["coverage_exponent"] = c.coverage_exponent;
  sc["coverage_tolerance"] = c.coverage_tolerance;
  n["score"] = sc;
  const auto& e = s.search;
  YAML::Node se;
  se["schedule"] = to_string(e.schedule);
  se["rotation_range_deg"] = e.rotation_range_deg;
  se["translation_range_m"] = e.translation_range_m;
  se["coarse_half_steps"] = e.coarse_half_steps;
  se["fine_half_width"] = e.fine_half_width;
  se["fine_step"] = e.fine_step;
  se["random_samples"] = e.random_samples;
  se["random_rotation"] = e.random_rotation;
  se["random_translation_m"] = e.random_translation_m;
  se["random_min_translation_m"] = e.random_min_translation_m;
  se["final_rotation_grid"] = e.final_rotation_grid;
  se["rounds_samples"] = e.rounds_samples;
  se["rounds_rotation_shrink"] = e.rounds_rotation_shrink;
  se["rounds_translation_shrink"] = e.rounds_translation_shrink;
  se["rounds_stop_rotation_deg"] = e.rounds_stop_rotation_deg;
  se["pyramid_stride"] = e.pyramid_stride;
  se["pyramid_keep"] = e.pyramid_keep;
  se["min_improvement"] = e.min_improvement;
  se["c2f_rotation_range_deg"] = e.c2f_rotation_range_deg;
  se["c2f_rotation_step_deg"] = e.c2f_rotation_step_deg;
  se["c2f_stride"] = e.c2f_stride;
  se["c2f_keep"] = e.c2f_keep;
  se["c2f_min_separation_deg"] = e.c2f_min_separation_deg;
  se["c2f_translation_step_m"] = e.c2f_translation_step_m;
  se["c2f_rounds"] = e.c2f_rounds;
  se["c2f_samples"] = e.c2f_samples;
  se["c2f_polish_step_m"] = e.c2f_polish_step_m;
  se["c2f_polish_half_steps"] = e.c2f_polish_half_steps;
  se["threads"] = e.threads;
  n["search"] = se;
  const auto& r = s.edge_refine;
  YAML::Node er;
  er["enabled"] = r.enabled;
  er["blur_px"] = r.blur_px;
  er["canny_low"] = r.canny_low;
  er["canny_high"] = r.canny_high;
  er["sigma_px"] = r.sigma_px;
  er["jump_m"] = r.jump_m;
  er["jump_rel"] = r.jump_rel;
  er["ring_elevations_deg"] = YAML::Node(YAML::NodeType::Sequence);
  for (double el : r.ring_elevations_deg) er["ring_elevations_deg"].push_back(el);
  er["firings_per_revolution"] = r.firings_per_revolution;
  er["min_smooth_run"] = r.min_smooth_run;
  er["sample_stride"] = r.sample_stride;
  er["rotation_range_deg"] = r.rotation_range_deg;
  er["translation_range_m"] = r.translation_range_m;
  er["hold_optical_axis"] = r.hold_optical_axis;
  er["rounds"] = r.rounds;
  er["samples"] = r.samples;
  er["min_edge_points"] = r.min_edge_points;
  er["min_improvement"] = r.min_improvement;
  n["edge_refine"] = er;
  return n;
}

std::string to_string(MaskSource source) {
  return name_of(kMaskSources, source);
}
std::string to_string(ScoreForm form) {
  return name_of(kForms, form);
}
std::string to_string(SegmenterAlgorithm algorithm) {
  return name_of(kSegmenterAlgorithms, algorithm);
}
std::string to_string(MaskWeight weight) {
  return name_of(kMaskWeights, weight);
}
std::string to_string(Profile profile) {
  return name_of(kProfiles, profile);
}
std::string to_string(SegmentTerm term) {
  return name_of(kSegmentTerms, term);
}
std::string to_string(NormalTerm term) {
  return name_of(kNormalTerms, term);
}
std::string to_string(Schedule schedule) {
  return name_of(kSchedules, schedule);
}

}  // namespace calibench::calib_anything
