// The generator's settings: presets, validation, JSON in and out, camera specs
// (generate.hpp). The frames are generate.cpp's, the sequence on disk generate_sequence.cpp's.
#include "calibench/render/generate.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "json_fields.hpp"

namespace calibench::render {

namespace {

std::string to_string(raycast::IntensityModel m) {
  return m == raycast::IntensityModel::kPhysical ? "physical" : "range-only";
}

template <typename S, typename F>
void visit_lidar_fields(S& s, F&& f) {
  f("range_noise", s.range_noise);
  f("range_noise_sigma_m", s.range_noise_sigma_m);
  f("range_quantisation", s.range_quantisation);
  f("intensity_cos_exponent", s.intensity_cos_exponent);
  f("intensity_attenuation_per_m", s.intensity_attenuation_per_m);
  f("retro_gain", s.retro_gain);
  f("intensity_quantisation", s.intensity_quantisation);
  f("intensity_gain", s.intensity_gain);
  f("intensity_offset", s.intensity_offset);
  f("drop_random_probability", s.drop_random_probability);
  f("drop_low_intensity", s.drop_low_intensity);
  f("drop_low_intensity_limit", s.drop_low_intensity_limit);
  f("drop_low_intensity_zero", s.drop_low_intensity_zero);
  f("drop_grazing", s.drop_grazing);
  f("max_incidence_rad", s.max_incidence_rad);
  f("drop_beyond_max_range", s.drop_beyond_max_range);
  f("sub_rays", s.sub_rays);
  f("timestamps", s.timestamps);
  f("motion_distortion", s.motion_distortion);
  f("deskew", s.deskew);
  f("ground_truth", s.ground_truth);
}

/// Scalar fields of GenerateSettings that the manifest records (not out_dir, resume, force,
/// threads: they do not change the files).
template <typename S, typename F>
void visit_generate_fields(S& s, F&& f) {
  f("scene", s.scene);
  f("frames", s.frames);
  f("seed", s.seed);
  f("lidar", s.lidar);
  f("lidar_firings", s.lidar_firings);
  f("camera", s.camera);
  f("frame_interval_s", s.frame_interval_s);
  f("sun_elevation_min_deg", s.sun_elevation_min_deg);
  f("sun_elevation_max_deg", s.sun_elevation_max_deg);
  f("extrinsic_rotation_deg", s.extrinsic_rotation_deg);
  f("extrinsic_translation_m", s.extrinsic_translation_m);
  f("camera_time_offset_s", s.camera_time_offset_s);
  f("scene_density", s.scene_density);
  f("exr_compression", s.exr_compression);
  f("preset", s.preset);
}

template <typename S, typename F>
void visit_randomization_fields(S& s, F&& f) {
  f("enabled", s.enabled);
  f("per_frame", s.per_frame);
  f("sun_intensity_scale_min", s.sun_intensity_scale_min);
  f("sun_intensity_scale_max", s.sun_intensity_scale_max);
  f("sky_intensity_scale_min", s.sky_intensity_scale_min);
  f("sky_intensity_scale_max", s.sky_intensity_scale_max);
  f("exposure_ev_delta_min", s.exposure_ev_delta_min);
  f("exposure_ev_delta_max", s.exposure_ev_delta_max);
  f("noise_scale_min", s.noise_scale_min);
  f("noise_scale_max", s.noise_scale_max);
  f("defocus_sigma_px_min", s.defocus_sigma_px_min);
  f("defocus_sigma_px_max", s.defocus_sigma_px_max);
  f("albedo_scale_min", s.albedo_scale_min);
  f("albedo_scale_max", s.albedo_scale_max);
  f("reflectivity_scale_min", s.reflectivity_scale_min);
  f("reflectivity_scale_max", s.reflectivity_scale_max);
  f("texture_scale_min", s.texture_scale_min);
  f("texture_scale_max", s.texture_scale_max);
  f("texture_contrast_scale_min", s.texture_contrast_scale_min);
  f("texture_contrast_scale_max", s.texture_contrast_scale_max);
  f("texture_detail_scale_min", s.texture_detail_scale_min);
  f("texture_detail_scale_max", s.texture_detail_scale_max);
  f("density_min", s.density_min);
  f("density_max", s.density_max);
  f("mount_height_delta_m", s.mount_height_delta_m);
  f("mount_tilt_deg", s.mount_tilt_deg);
}

}  // namespace

// ---------------------------------------------------------------------------------------------

std::string to_string(SceneVariation v) {
  switch (v) {
    case SceneVariation::kNone:
      return "none";
    case SceneVariation::kPerSequence:
      return "sequence";
    case SceneVariation::kPerFrame:
      return "frame";
  }
  return "none";
}

SceneVariation parse_scene_variation(const std::string& name) {
  for (SceneVariation v :
       {SceneVariation::kNone, SceneVariation::kPerSequence, SceneVariation::kPerFrame})
    if (to_string(v) == name) return v;
  throw ConfigError(
      fmt::format("unknown scene variation '{}': expected none, sequence or frame", name));
}

FrameTimings& FrameTimings::operator+=(const FrameTimings& o) {
  scene_s += o.scene_s;
  lidar_s += o.lidar_s;
  trace_s += o.trace_s;
  shade_s += o.shade_s;
  develop_s += o.develop_s;
  encode_s += o.encode_s;
  write_s += o.write_s;
  return *this;
}

void GenerateSettings::validate() const {
  auto fail = [](const std::string& field, const std::string& expected) {
    throw ConfigError(fmt::format("generate settings: '{}' must be {}", field, expected));
  };
  if (scene.empty()) fail("scene", "a scene file or preset name");
  if (frames == 0 || frames > 1000000) fail("frames", "in [1, 1000000]");
  if (lidar_firings < 0) fail("lidar_firings", ">= 0 (0 = the model's)");
  if (!(frame_interval_s > 0)) fail("frame_interval_s", "> 0");
  if (!(sun_elevation_min_deg >= 0 && sun_elevation_min_deg <= sun_elevation_max_deg &&
        sun_elevation_max_deg <= 90))
    fail("sun_elevation_min_deg/max_deg", "0 <= min <= max <= 90");
  if (!(extrinsic_rotation_deg >= 0 && extrinsic_rotation_deg <= 45))
    fail("extrinsic_rotation_deg", "in [0, 45]");
  if (!(extrinsic_translation_m >= 0 && extrinsic_translation_m <= 2))
    fail("extrinsic_translation_m", "in [0, 2]");
  if (!(std::abs(camera_time_offset_s) <= 1.0)) fail("camera_time_offset_s", "in [-1, 1] s");
  if (!(std::isfinite(scene_density) && scene_density <= 3))
    fail("scene_density", "in [0, 3] (negative: the scene file's own)");
  if (resume && force) throw ConfigError("generate: --resume and --force exclude each other");
  if (threads < 0) fail("threads", ">= 0");
  if (!lidar_sim.ground_truth || !lidar_sim.timestamps)
    throw ConfigError(
        "generate settings: lidar ground_truth and timestamps must stay on (velodyne_labels "
        "needs them)");
  parse_exr_compression(exr_compression);
  render.validate();
  if (randomization.enabled) randomization.validate();
}

void DomainRandomization::validate() const {
  auto range = [](const char* name, double lo, double hi, double min, double max) {
    if (!(std::isfinite(lo) && std::isfinite(hi) && min <= lo && lo <= hi && hi <= max))
      throw ConfigError(fmt::format(
          "generate settings: randomization '{}_min/max' must satisfy {} <= min <= max <= {}", name,
          min, max));
  };
  range("sun_intensity_scale", sun_intensity_scale_min, sun_intensity_scale_max, 0.0, 10.0);
  range("sky_intensity_scale", sky_intensity_scale_min, sky_intensity_scale_max, 0.0, 10.0);
  range("exposure_ev_delta", exposure_ev_delta_min, exposure_ev_delta_max, -5.0, 5.0);
  range("noise_scale", noise_scale_min, noise_scale_max, 0.0, 10.0);
  range("defocus_sigma_px", defocus_sigma_px_min, defocus_sigma_px_max, 0.0, 5.0);
  range("albedo_scale", albedo_scale_min, albedo_scale_max, 0.0, 4.0);
  range("reflectivity_scale", reflectivity_scale_min, reflectivity_scale_max, 0.0, 4.0);
  range("texture_scale", texture_scale_min, texture_scale_max, 0.1, 10.0);
  range("texture_contrast_scale", texture_contrast_scale_min, texture_contrast_scale_max, 0.0, 3.0);
  range("texture_detail_scale", texture_detail_scale_min, texture_detail_scale_max, 0.0, 2.5);
  range("density", density_min, density_max, 0.0, 3.0);
  if (!(mount_height_delta_m >= 0 && mount_height_delta_m <= 1))
    throw ConfigError("generate settings: randomization 'mount_height_delta_m' must be in [0, 1]");
  if (!(mount_tilt_deg >= 0 && mount_tilt_deg <= 10))
    throw ConfigError("generate settings: randomization 'mount_tilt_deg' must be in [0, 10]");
}

nlohmann::json to_json(const DomainDraw& d) {
  return {{"sun_intensity_scale", d.sun_intensity_scale},
          {"sky_intensity_scale", d.sky_intensity_scale},
          {"exposure_ev_delta", d.exposure_ev_delta},
          {"noise_scale", d.noise_scale},
          {"defocus_sigma_px", d.defocus_sigma_px},
          {"texture_scale", d.texture_scale},
          {"density", d.density},
          {"material_seed", d.material_seed},
          {"texture_contrast_scale", d.texture_contrast_scale},
          {"texture_detail_scale", d.texture_detail_scale}};
}

GenerateSettings generate_preset(const std::string& name) {
  GenerateSettings s;
  s.preset = name;
  if (name == "default") return s;
  if (name == "fixture") {
    s.camera = "fixture";
    s.lidar = "vlp16";
    s.lidar_firings = 900;
    s.frames = 3;
    return s;
  }
  if (name == "kitti") {
    // The default street and sensors calibrated to KITTI with `calibench compare-domains`
    // against the shared KITTI object frames (issue #27; render/README.md has the measured
    // table): the street-kitti scene (longer street with open ends, set-back buildings, a
    // hazy bright horizon, sun-to-sky ratio of a clear day), a camera with a near-linear
    // response (gamma 1.4, hard clip) exposed for the road, less sensor noise, a slight optical
    // blur and mild vignetting; a LiDAR receiver response with gain and dark offset, so that
    // weak detected returns read 0 as in KITTI.
    s.scene = "street-kitti";
    s.render.exposure_ev = -1.75;
    // Metered per frame as KITTI's cameras do, for the mean grey level in the middle of the
    // real frames' 85-104 (render/README.md): at the fixed -1.75 a street whose sun leaves the
    // road and the near facades in shade came out at grey 70-77. -1.75 +- 2 stops is the range.
    s.render.auto_exposure = true;
    s.render.auto_exposure_target = 94.0;
    s.render.auto_exposure_range_ev = 2.0;
    s.render.gamma = 1.4;
    s.render.filmic = false;
    s.render.shot_noise = 0.008;
    s.render.read_noise = 0.003;
    s.render.defocus_blur = true;
    s.render.defocus_sigma_px = 0.55;
    s.render.vignetting_strength = 0.15;
    // Surfaces with KITTI's high-contrast fine structure (Canny edge density 0.058 against
    // 0.091-0.170 before): three times the designed albedo variation, and the worn chippings,
    // crack lines and single leaves of texture detail; the blur that keeps the Laplacian
    // variance inside KITTI's spread grew from 0.5 to 0.55 px with it.
    s.render.texture_contrast = 3.0;
    s.render.texture_detail = 1.5;
    // The road's grain, stones and chippings at 0.4 of that (contrast 1.2, detail 0.6; its
    // sealed cracks and patches keep theirs): at the full factors the near asphalt read as
    // coarse gravel, where KITTI's is smooth weathered grey. The street's geometry
    // (street-kitti.yaml: leaf clusters, hedges, railings, bollards, wires) puts edges where
    // KITTI has them. Much lower, the share of LiDAR points on image edges and then the edge
    // density leave KITTI's spread: its roads are not edge-free either (render/README.md).
    s.render.road_wear = 0.4;
    s.lidar_sim.intensity_gain = 2.6;
    s.lidar_sim.intensity_offset = 0.07;
    return s;
  }
  throw ConfigError(
      fmt::format("unknown generate preset '{}': expected default, kitti or fixture", name));
}

nlohmann::json settings_to_json(const GenerateSettings& s) {
  nlohmann::json j = nlohmann::json::object();
  visit_generate_fields(s, [&](const char* key, const auto& v) { j[key] = v; });
  j["scene_variation"] = to_string(s.scene_variation);
  j["render"] = to_json(s.render);
  nlohmann::json l = nlohmann::json::object();
  visit_lidar_fields(s.lidar_sim, [&](const char* key, const auto& v) { l[key] = v; });
  l["intensity_model"] = to_string(s.lidar_sim.intensity_model);
  j["lidar_sim"] = l;
  // Only when on, so that the manifests of sequences without it stay as they were.
  if (s.randomization.enabled) {
    nlohmann::json r = nlohmann::json::object();
    visit_randomization_fields(s.randomization,
                               [&](const char* key, const auto& v) { r[key] = v; });
    j["randomization"] = r;
  }
  return j;
}

GenerateSettings settings_from_json(const nlohmann::json& j, const std::string& where) {
  GenerateSettings s;
  if (!j.is_object()) throw ConfigError(fmt::format("{}: settings must be an object", where));
  nlohmann::json scalars = j;
  for (const char* k : {"scene_variation", "render", "lidar_sim", "randomization"})
    scalars.erase(k);
  detail::read_fields(scalars, where, [&](auto&& f) { visit_generate_fields(s, f); });
  if (j.contains("scene_variation")) {
    if (!j.at("scene_variation").is_string())
      throw ConfigError(fmt::format("{}: key 'scene_variation' must be a string (none, sequence "
                                    "or frame), not {}",
                                    where, j.at("scene_variation").dump()));
    s.scene_variation = parse_scene_variation(j.at("scene_variation").get<std::string>());
  }
  if (j.contains("render")) s.render = render_settings_from_json(j.at("render"), where + ".render");
  if (j.contains("randomization"))
    detail::read_fields(j.at("randomization"), where + ".randomization",
                        [&](auto&& f) { visit_randomization_fields(s.randomization, f); });
  if (j.contains("lidar_sim")) {
    nlohmann::json l = j.at("lidar_sim");
    if (l.contains("intensity_model")) {
      if (!l.at("intensity_model").is_string())
        throw ConfigError(fmt::format("{}.lidar_sim: intensity_model must be a string (physical "
                                      "or range-only), not {}",
                                      where, l.at("intensity_model").dump()));
      const std::string m = l.at("intensity_model").get<std::string>();
      if (m == "physical")
        s.lidar_sim.intensity_model = raycast::IntensityModel::kPhysical;
      else if (m == "range-only")
        s.lidar_sim.intensity_model = raycast::IntensityModel::kRangeOnly;
      else
        throw ConfigError(
            fmt::format("{}.lidar_sim: intensity_model '{}' must be physical or "
                        "range-only",
                        where, m));
      l.erase("intensity_model");
    }
    detail::read_fields(l, where + ".lidar_sim",
                        [&](auto&& f) { visit_lidar_fields(s.lidar_sim, f); });
  }
  return s;
}

GenerateSettings apply_settings_patch(const GenerateSettings& s, const nlohmann::json& patch,
                                      const std::string& where) {
  if (!patch.is_object()) throw ConfigError(fmt::format("{}: expected a JSON object", where));
  nlohmann::json j = settings_to_json(s);
  j.merge_patch(patch);
  GenerateSettings out = settings_from_json(j, where);
  out.out_dir = s.out_dir;
  out.resume = s.resume;
  out.force = s.force;
  out.threads = s.threads;
  return out;
}

CameraModel parse_camera_spec(const std::string& spec) {
  const std::string help =
      "expected a preset (kitti-p2, kitti-p0, half, fixture; 'kitti' = kitti-p2) or "
      "'W,H,fx,fy,cx,cy' with a positive size and focal lengths";
  if (spec.find(',') == std::string::npos) {
    try {
      return camera_preset(spec == "kitti" ? "kitti-p2" : spec);
    } catch (const ConfigError&) {
      throw ConfigError(fmt::format("invalid camera '{}': {}", spec, help));
    }
  }
  std::vector<double> v;
  std::stringstream ss(spec);
  std::string item;
  while (std::getline(ss, item, ',')) {
    std::size_t used = 0;
    double x = 0;
    try {
      x = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != item.size() || !std::isfinite(x))
      throw ConfigError(
          fmt::format("invalid camera '{}': '{}' is not a number; {}", spec, item, help));
    v.push_back(x);
  }
  if (v.size() != 6)
    throw ConfigError(
        fmt::format("invalid camera '{}': {} values given; {}", spec, v.size(), help));
  if (v[0] != std::floor(v[0]) || v[1] != std::floor(v[1]))
    throw ConfigError(fmt::format("invalid camera '{}': W and H must be integers; {}", spec, help));
  CameraModel c;
  c.width = static_cast<int>(v[0]);
  c.height = static_cast<int>(v[1]);
  c.fx = v[2];
  c.fy = v[3];
  c.cx = v[4];
  c.cy = v[5];
  try {
    c.validate();
  } catch (const ConfigError& e) {
    throw ConfigError(fmt::format("invalid camera '{}': {}; {}", spec, e.what(), help));
  }
  return c;
}

}  // namespace calibench::render
