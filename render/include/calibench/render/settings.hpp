#pragma once
// Settings of the camera renderer. The in-class defaults are the only defaults anywhere; the
// scene file, the generator's manifest and the CLI override them.
#include <cstdint>
#include <string>

#include <nlohmann/json_fwd.hpp>

namespace calibench::render {

/// How an image is formed: which effects run, and their parameters.
struct RenderSettings {
  // Sampling.
  int supersampling = 1;  ///< samples per pixel per axis (1: one ray through the pixel centre)

  // Switches.
  bool textures = true;  ///< procedural and image textures (off: flat material albedo)
  /// Multiplies the period of the procedural patterns that have one (facade floors and bays,
  /// concrete slabs, checker squares); the fbm grain of asphalt, foliage and bark is fixed.
  double texture_scale = 1.0;
  /// Albedo variation of the procedural patterns (Texture::contrast): the deviation of every
  /// grain, stain, stone, slab and brick factor from neutral is multiplied by it, and foliage's
  /// leaf-scale noise and gap-to-leaf step with it (1: the patterns as designed; 0: flat).
  double texture_contrast = 1.0;
  /// Weight of the fine wear structure of asphalt (worn chippings, crack lines) and foliage
  /// (single leaves) (Texture::detail; 0: none, the patterns as designed).
  double texture_detail = 0.0;
  /// How worn the road's surface reads against the other surfaces (Texture::wear): multiplies
  /// texture_contrast and texture_detail for the asphalt's grain, stones and worn chippings;
  /// its sealed cracks and repair patches keep theirs. 1: the road follows them like every
  /// pattern; below 1: smoother, evenly weathered asphalt, as on KITTI's streets, while
  /// foliage and facades keep theirs; 0: a flat road with its cracks and patches. [0, 4]
  double road_wear = 1.0;
  bool shading = true;  ///< Lambertian sun + sky shading (off: albedo only, unlit)
  bool shadows = true;  ///< hard shadow rays toward the sun
  bool sky = true;      ///< sky gradient and sun disc for rays that miss (off: black)
  bool haze = true;     ///< aerial perspective: distant surfaces fade toward the horizon colour

  // Light (linear radiometric units; sky values come from the scene when it has them).
  double sun_irradiance = 2.6;     ///< sun, relative to a white surface lit head-on
  double sky_irradiance = 0.9;     ///< hemispherical sky light on an up-facing surface
  double ground_bounce = 0.25;     ///< fraction of sky light reflected up from the ground
  double haze_distance_m = 450.0;  ///< distance at which haze reaches 63% (1/e)

  // Camera response.
  double exposure_ev = -0.6;  ///< exposure compensation, stops (2^ev multiplies radiance)
  /// Auto-exposure, as KITTI's cameras run it (issue #27): each frame's exposure is metered
  /// from its own radiance, the stops in [exposure_ev - auto_exposure_range_ev, exposure_ev +
  /// auto_exposure_range_ev] (the shutter and gain limits) whose noise-free image has the mean
  /// grey level auto_exposure_target; then exposure_compensation_ev is added. Off: exposure_ev.
  bool auto_exposure = false;
  double auto_exposure_target = 100.0;  ///< mean grey level (0-255, Rec. 601 luma) metered for
  double auto_exposure_range_ev = 2.0;
  /// Stops added after metering (domain randomisation draws its exposure here when
  /// auto-exposure is on); with auto-exposure off, exposure_ev + exposure_compensation_ev.
  double exposure_compensation_ev = 0.0;
  double gamma = 2.2;         ///< display gamma (1: linear output)
  bool filmic = true;         ///< filmic (ACES-like) tone curve; off: clamp

  // Sensor noise, applied to the linear signal before the tone curve.
  bool sensor_noise = true;
  double shot_noise = 0.012;  ///< photon noise: sigma = shot_noise * sqrt(signal)
  double read_noise = 0.004;  ///< additive Gaussian sigma (linear units)

  // Lens effects.
  bool vignetting = true;
  double vignetting_strength = 0.35;  ///< brightness lost at the image corner (0..1)
  /// Optical (defocus) blur: a Gaussian point-spread function on the linear radiance, before
  /// sensor noise, as a lens out of focus would give.
  bool defocus_blur = false;
  double defocus_sigma_px = 1.0;  ///< PSF standard deviation (pixels)
  bool motion_blur = false;
  double exposure_time_s = 0.004;  ///< shutter time for motion blur, centred on the image time
  int motion_samples = 4;          ///< time samples across the shutter (per pixel)

  double max_distance_m = 2000.0;  ///< rays beyond this count as sky / no depth
  double shadow_bias_m = 1e-3;     ///< shadow-ray start offset along the normal

  /// Throws ConfigError naming the field when a value is out of range.
  void validate() const;
};

nlohmann::json to_json(const RenderSettings& s);
/// Reads only the keys present (others keep their defaults); unknown keys are errors.
RenderSettings render_settings_from_json(const nlohmann::json& j, const std::string& where);

}  // namespace calibench::render
