#include "calibench/render/settings.hpp"

#include <cmath>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "calibench/core/error.hpp"
#include "json_fields.hpp"

namespace calibench::render {

namespace {

// One list of fields for writing, reading and validation messages.
template <typename S, typename F>
void visit_fields(S& s, F&& f) {
  f("supersampling", s.supersampling);
  f("textures", s.textures);
  f("texture_scale", s.texture_scale);
  f("texture_contrast", s.texture_contrast);
  f("texture_detail", s.texture_detail);
  f("road_wear", s.road_wear);
  f("shading", s.shading);
  f("shadows", s.shadows);
  f("sky", s.sky);
  f("haze", s.haze);
  f("sun_irradiance", s.sun_irradiance);
  f("sky_irradiance", s.sky_irradiance);
  f("ground_bounce", s.ground_bounce);
  f("haze_distance_m", s.haze_distance_m);
  f("exposure_ev", s.exposure_ev);
  f("auto_exposure", s.auto_exposure);
  f("auto_exposure_target", s.auto_exposure_target);
  f("auto_exposure_range_ev", s.auto_exposure_range_ev);
  f("exposure_compensation_ev", s.exposure_compensation_ev);
  f("gamma", s.gamma);
  f("filmic", s.filmic);
  f("sensor_noise", s.sensor_noise);
  f("shot_noise", s.shot_noise);
  f("read_noise", s.read_noise);
  f("vignetting", s.vignetting);
  f("vignetting_strength", s.vignetting_strength);
  f("defocus_blur", s.defocus_blur);
  f("defocus_sigma_px", s.defocus_sigma_px);
  f("motion_blur", s.motion_blur);
  f("exposure_time_s", s.exposure_time_s);
  f("motion_samples", s.motion_samples);
  f("max_distance_m", s.max_distance_m);
  f("shadow_bias_m", s.shadow_bias_m);
}

void require(bool ok, const char* field, const std::string& expected) {
  if (!ok) throw ConfigError(fmt::format("render settings: '{}' must be {}", field, expected));
}

}  // namespace

void RenderSettings::validate() const {
  require(supersampling >= 1 && supersampling <= 16, "supersampling", "in [1, 16]");
  require(texture_scale > 0 && texture_scale <= 100, "texture_scale", "in (0, 100]");
  require(std::isfinite(texture_contrast) && texture_contrast >= 0 && texture_contrast <= 10,
          "texture_contrast", "in [0, 10]");
  require(std::isfinite(texture_detail) && texture_detail >= 0 && texture_detail <= 4,
          "texture_detail", "in [0, 4]");
  require(std::isfinite(road_wear) && road_wear >= 0 && road_wear <= 4, "road_wear", "in [0, 4]");
  require(sun_irradiance >= 0, "sun_irradiance", ">= 0");
  require(sky_irradiance >= 0, "sky_irradiance", ">= 0");
  require(ground_bounce >= 0 && ground_bounce <= 1, "ground_bounce", "in [0, 1]");
  require(haze_distance_m > 0, "haze_distance_m", "> 0");
  require(std::isfinite(exposure_ev) && std::abs(exposure_ev) <= 20, "exposure_ev",
          "in [-20, 20] stops");
  require(std::isfinite(auto_exposure_target) && auto_exposure_target > 0 &&
              auto_exposure_target < 255,
          "auto_exposure_target", "a grey level in (0, 255)");
  require(std::isfinite(auto_exposure_range_ev) && auto_exposure_range_ev >= 0 &&
              auto_exposure_range_ev <= 10,
          "auto_exposure_range_ev", "in [0, 10] stops");
  require(std::isfinite(exposure_compensation_ev) && std::abs(exposure_compensation_ev) <= 10,
          "exposure_compensation_ev", "in [-10, 10] stops");
  require(gamma > 0 && gamma < 10, "gamma", "in (0, 10)");
  require(shot_noise >= 0, "shot_noise", ">= 0");
  require(read_noise >= 0, "read_noise", ">= 0");
  require(vignetting_strength >= 0 && vignetting_strength <= 1, "vignetting_strength", "in [0, 1]");
  require(std::isfinite(defocus_sigma_px) && defocus_sigma_px >= 0 && defocus_sigma_px <= 20,
          "defocus_sigma_px", "in [0, 20] pixels");
  require(exposure_time_s >= 0, "exposure_time_s", ">= 0");
  require(motion_samples >= 1 && motion_samples <= 64, "motion_samples", "in [1, 64]");
  require(max_distance_m > 0, "max_distance_m", "> 0");
  require(shadow_bias_m >= 0, "shadow_bias_m", ">= 0");
}

nlohmann::json to_json(const RenderSettings& s) {
  nlohmann::json j = nlohmann::json::object();
  visit_fields(s, [&](const char* key, const auto& v) { j[key] = v; });
  return j;
}

RenderSettings render_settings_from_json(const nlohmann::json& j, const std::string& where) {
  RenderSettings s;
  detail::read_fields(j, where, [&](auto&& f) { visit_fields(s, f); });
  s.validate();
  return s;
}

}  // namespace calibench::render
