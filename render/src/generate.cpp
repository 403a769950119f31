#include "calibench/render/generate.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <exception>
#include <mutex>
#include <sstream>

#include <fmt/format.h>

#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/parallel.hpp"
#include "calibench/core/random.hpp"
#include "calibench/core/version.hpp"
#include "calibench/render/png.hpp"
#include "calibench/scenes/scene_file.hpp"
#include "json_fields.hpp"

namespace calibench::render {

namespace {

// Independent random streams of one seed (mix_seed(seed, stream, index)).
constexpr std::uint64_t kStreamScene = 0x5C3E;
constexpr std::uint64_t kStreamSun = 0x5E11;
constexpr std::uint64_t kStreamExtrinsic = 0xE871;
constexpr std::uint64_t kStreamLidar = 0x11DA;
constexpr std::uint64_t kStreamNoise = 0x9015;
constexpr std::uint64_t kStreamDomain = 0xD0DA;
constexpr std::uint64_t kStreamMount = 0x3A07;

constexpr const char* kManifest = "manifest.json";
constexpr const char* kGenerator = "calibench generate";
// Bumped whenever the files a given manifest produces change.
constexpr int kFormatVersion = 1;

const char* const kFrameDirs[] = {"image_2",    "velodyne",   "depth_2",        "normals_2",
                                  "instance_2", "semantic_2", "velodyne_labels"};
const char* const kFrameExt[] = {".png", ".bin", ".exr", ".exr", ".png", ".png", ".bin"};

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

/// FNV-1a 64 of a file's bytes, as hex: detects a scene file edited since generation.
std::string digest(const std::string& bytes) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return fmt::format("{:016x}", h);
}

nlohmann::json matrix_json(const SE3& T) {
  nlohmann::json a = nlohmann::json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.push_back(T.matrix()(r, c));
  return a;
}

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
  f("density_min", s.density_min);
  f("density_max", s.density_max);
  f("mount_height_delta_m", s.mount_height_delta_m);
  f("mount_tilt_deg", s.mount_tilt_deg);
}

kitti::Calibration make_calibration(const CameraModel& cam, const SE3& T_cam_lidar) {
  // P2 is the camera rendered; P0..P3 follow KITTI's rig (0.54 m stereo baseline) so that
  // tools that read every P find plausible values.
  kitti::Calibration c;
  const Eigen::Matrix3d K = cam.K();
  auto P_with = [&](const Eigen::Vector3d& b) {
    Eigen::Matrix<double, 3, 4> P;
    P.leftCols<3>() = K;
    P.col(3) = K * b;
    return P;
  };
  const Eigen::Vector3d baseline(-0.5371657, 0.0, 0.0);
  c.P[0] = P_with(Eigen::Vector3d::Zero());
  c.P[1] = P_with(baseline);
  c.P[2] = cam.P();
  c.P[3] = P_with(cam.offset + baseline);
  c.T_cam_lidar = T_cam_lidar;
  return c;
}

std::string frame_file(const fs::path& dir, int which, std::size_t k) {
  return (dir / kFrameDirs[which] / (OdometryWriter::frame_name(k) + kFrameExt[which])).string();
}

void check_labels(const PointCloud& cloud) {
  const std::size_t n = cloud.size();
  if (cloud.label.size() != n || cloud.instance.size() != n || cloud.range_true.size() != n ||
      cloud.time.size() != n)
    throw Error("generate: the sweep lacks per-point ground truth (label, instance, range, time)");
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
          {"material_seed", d.material_seed}};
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
    s.render.gamma = 1.4;
    s.render.filmic = false;
    s.render.shot_noise = 0.008;
    s.render.read_noise = 0.003;
    s.render.defocus_blur = true;
    s.render.defocus_sigma_px = 0.5;
    s.render.vignetting_strength = 0.15;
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

// ---------------------------------------------------------------------------------------------

/// One built scene: the Scene, its Embree world, a renderer and a LiDAR simulator whose
/// per-ray tables each frame's simulator shares (the world refers to the scene, the others to
/// both, so they live together and never move).
struct SequenceGenerator::World {
  World(scenes::Scene s, const RenderSettings& render, const raycast::LidarModel& model,
        const SE3& T_vehicle_lidar, const raycast::LidarSimSettings& lidar_settings)
      : scene(std::move(s)),
        world(scene),
        renderer(world, render),
        lidar(world, model, scene.trajectory, T_vehicle_lidar, lidar_settings) {}
  scenes::Scene scene;
  raycast::World world;
  Renderer renderer;
  raycast::LidarSimulator lidar;
};

namespace {

std::uint64_t scene_seed(const GenerateSettings& s, std::size_t k) {
  switch (s.scene_variation) {
    case SceneVariation::kNone:
      return 0;  // the file's own seed
    case SceneVariation::kPerSequence:
      return mix_seed(s.seed, kStreamScene, 0) | 1u;
    case SceneVariation::kPerFrame:
      return mix_seed(s.seed, kStreamScene, k + 1) | 1u;
  }
  return 0;
}

/// A new world every frame: the scene or the randomisation varies per frame.
bool world_per_frame(const GenerateSettings& s) {
  return s.scene_variation == SceneVariation::kPerFrame ||
         (s.randomization.enabled && s.randomization.per_frame);
}

/// The randomisation's index for frame k: 0 for the whole sequence, k + 1 per frame.
std::size_t domain_index(const GenerateSettings& s, std::size_t k) {
  return world_per_frame(s) ? k + 1 : 0;
}

DomainDraw draw_domain(const GenerateSettings& s, std::size_t k) {
  DomainDraw d;
  const DomainRandomization& r = s.randomization;
  if (!r.enabled) return d;
  // A fixed order of draws from one stream per index; a range with min == max draws too, so
  // that fixing one range leaves the others' values as they were.
  Rng rng(mix_seed(s.seed, kStreamDomain, domain_index(s, k)));
  d.sun_intensity_scale = rng.uniform(r.sun_intensity_scale_min, r.sun_intensity_scale_max);
  d.sky_intensity_scale = rng.uniform(r.sky_intensity_scale_min, r.sky_intensity_scale_max);
  d.exposure_ev_delta = rng.uniform(r.exposure_ev_delta_min, r.exposure_ev_delta_max);
  d.noise_scale = rng.uniform(r.noise_scale_min, r.noise_scale_max);
  d.defocus_sigma_px = rng.uniform(r.defocus_sigma_px_min, r.defocus_sigma_px_max);
  d.texture_scale = rng.uniform(r.texture_scale_min, r.texture_scale_max);
  d.density = rng.uniform(r.density_min, r.density_max);
  d.material_seed = rng.next() | 1u;
  return d;
}

RenderSettings render_for(const GenerateSettings& s, std::size_t k) {
  RenderSettings r = s.render;
  if (!s.randomization.enabled) return r;
  const DomainDraw d = draw_domain(s, k);
  r.exposure_ev += d.exposure_ev_delta;
  r.shot_noise *= d.noise_scale;
  r.read_noise *= d.noise_scale;
  r.texture_scale *= d.texture_scale;
  if (s.randomization.defocus_sigma_px_max > 0) {
    // Below a tenth of a pixel the PSF changes nothing that 8 bits can show: blur off.
    r.defocus_blur = d.defocus_sigma_px >= 0.1;
    if (r.defocus_blur) r.defocus_sigma_px = d.defocus_sigma_px;
  }
  return r;
}

scenes::Scene load_varied_scene(const GenerateSettings& s, const fs::path& path, std::size_t k) {
  scenes::SceneOverrides overrides;
  overrides.seed = scene_seed(s, k);
  if (s.scene_density >= 0) overrides.street_density = s.scene_density;
  const DomainDraw draw = draw_domain(s, k);
  if (s.randomization.enabled) overrides.street_density = draw.density;
  scenes::Scene scene = scenes::load_scene(path, overrides);
  if (s.randomization.enabled) {
    scene.sun.intensity *= static_cast<float>(draw.sun_intensity_scale);
    scene.sky.intensity *= static_cast<float>(draw.sky_intensity_scale);
    // Each material (the street's own included) its own albedo and reflectivity factors.
    Rng rng(draw.material_seed);
    const DomainRandomization& r = s.randomization;
    for (scenes::Material& m : scene.materials) {
      for (int c = 0; c < 3; ++c)
        m.albedo[c] = std::clamp(
            m.albedo[c] * static_cast<float>(rng.uniform(r.albedo_scale_min, r.albedo_scale_max)),
            0.0f, 1.0f);
      m.reflectivity = std::clamp(
          m.reflectivity *
              static_cast<float>(rng.uniform(r.reflectivity_scale_min, r.reflectivity_scale_max)),
          0.0f, 1.0f);
    }
  }
  if (s.scene_variation != SceneVariation::kNone || s.randomization.enabled) {
    const std::size_t idx = s.scene_variation == SceneVariation::kNone
                                ? domain_index(s, k)
                                : (s.scene_variation == SceneVariation::kPerFrame ? k + 1 : 0);
    Rng rng(mix_seed(s.seed, kStreamSun, idx));
    const double az = rng.uniform(0.0, 2.0 * M_PI);
    const double el = rng.uniform(s.sun_elevation_min_deg, s.sun_elevation_max_deg) * M_PI / 180.0;
    scene.sun.direction =
        Vec3(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  }
  return scene;
}

}  // namespace

SequenceGenerator::SequenceGenerator(GenerateSettings settings) : settings_(std::move(settings)) {
  settings_.validate();
  exr_compression_ = parse_exr_compression(settings_.exr_compression);
  scene_path_ = scenes::resolve_scene_path(settings_.scene);
  scene_digest_ = digest(read_file(scene_path_));

  scenes::Scene first = load_varied_scene(settings_, scene_path_, 0);
  camera_ = parse_camera_spec(settings_.camera.empty() ? first.rig.camera : settings_.camera);
  if (camera_.has_distortion())
    throw ConfigError("generate: calib.txt cannot hold lens distortion; use a rectified camera");

  const std::string lidar = settings_.lidar.empty() ? first.rig.lidar : settings_.lidar;
  lidar_ = raycast::make_lidar(lidar);
  if (settings_.lidar_firings > 0) {
    const auto* spinning = dynamic_cast<const raycast::SpinningLidar*>(lidar_.get());
    if (!spinning)
      throw ConfigError(
          fmt::format("generate: lidar_firings needs a spinning LiDAR ('{}')", lidar));
    raycast::SpinningLidarSpec spec = spinning->spec();
    spec.firings_per_revolution = static_cast<std::size_t>(settings_.lidar_firings);
    lidar_ = std::make_unique<raycast::SpinningLidar>(std::move(spec));
  }

  T_vehicle_lidar_ = first.rig.T_vehicle_lidar;
  if (settings_.randomization.enabled) {
    // The rig's mounting on the vehicle, per sequence: height, roll and pitch about the LiDAR.
    const DomainRandomization& r = settings_.randomization;
    Rng rng(mix_seed(settings_.seed, kStreamMount));
    const double dz = rng.uniform(-r.mount_height_delta_m, r.mount_height_delta_m);
    const double roll = rng.uniform(-r.mount_tilt_deg, r.mount_tilt_deg) * M_PI / 180.0;
    const double pitch = rng.uniform(-r.mount_tilt_deg, r.mount_tilt_deg) * M_PI / 180.0;
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
    T_vehicle_lidar_.linear() = T_vehicle_lidar_.linear() * R;
    T_vehicle_lidar_.translation().z() += dz;
  }
  T_cam_lidar_ = first.rig.T_cam_lidar;
  if (settings_.extrinsic_rotation_deg > 0 || settings_.extrinsic_translation_m > 0) {
    const DecalibRange range = DecalibRange::from_deg_m(settings_.extrinsic_rotation_deg,
                                                        settings_.extrinsic_translation_m);
    const DecalibrationSampler sampler(range, DecalibProtocol::kUniformPerAxis,
                                       mix_seed(settings_.seed, kStreamExtrinsic));
    T_cam_lidar_ = sampler.perturb(T_cam_lidar_, 0);
  }
  if (!world_per_frame(settings_))
    shared_world_ = std::make_shared<const World>(std::move(first), render_for(settings_, 0),
                                                  *lidar_, T_vehicle_lidar_, settings_.lidar_sim);
}

SequenceGenerator::~SequenceGenerator() = default;

std::shared_ptr<const SequenceGenerator::World> SequenceGenerator::world_for(std::size_t k) const {
  if (shared_world_) return shared_world_;
  return std::make_shared<const World>(load_varied_scene(settings_, scene_path_, k),
                                       render_for(settings_, k), *lidar_, T_vehicle_lidar_,
                                       settings_.lidar_sim);
}

DomainDraw SequenceGenerator::domain_draw(std::size_t k) const {
  return draw_domain(settings_, k);
}

std::size_t SequenceGenerator::scene_triangles() const {
  return shared_world_ ? shared_world_->world.triangle_count()
                       : world_for(0)->world.triangle_count();
}

double SequenceGenerator::image_time(std::size_t k) const {
  // The image is taken when the spinning head faces forward, in the middle of the sweep (see
  // raycast/lidar.hpp); the simulator reports the same time as SweepResult::reference_time_s.
  return trajectory_start(k) + static_cast<double>(k) * settings_.frame_interval_s +
         0.5 * lidar_->sweep_period_s();
}

double SequenceGenerator::trajectory_start(std::size_t k) const {
  if (shared_world_) return shared_world_->scene.trajectory.start_time();
  return load_varied_scene(settings_, scene_path_, k).trajectory.start_time();
}

SE3 SequenceGenerator::T_world_cam(std::size_t k) const {
  const SE3 T_lidar_cam = T_vehicle_lidar_ * T_cam_lidar_.inverse();
  if (shared_world_) return shared_world_->scene.trajectory.pose_at(image_time(k)) * T_lidar_cam;
  // Per-frame scenes: the trajectory alone, without building the Embree world.
  const scenes::Scene scene = load_varied_scene(settings_, scene_path_, k);
  const double t = scene.trajectory.start_time() +
                   static_cast<double>(k) * settings_.frame_interval_s +
                   0.5 * lidar_->sweep_period_s();
  return scene.trajectory.pose_at(t) * T_lidar_cam;
}

GeneratedFrame SequenceGenerator::frame(std::size_t k, int threads) const {
  GeneratedFrame f;
  frame(k, threads, f);
  return f;
}

void SequenceGenerator::frame(std::size_t k, int threads, GeneratedFrame& f) const {
  f.index = k;
  f.timings = {};
  f.image = cv::Mat();
  f.render = {};  // back to the renderer's pool before this frame takes a set
  auto t0 = Clock::now();
  const auto w = world_for(k);
  if (!shared_world_) f.timings.scene_s = seconds_since(t0);
  const int n = resolve_threads(threads);

  t0 = Clock::now();
  raycast::LidarSimSettings lidar_settings = settings_.lidar_sim;
  lidar_settings.threads = n;
  const scenes::Trajectory& trajectory = w->scene.trajectory;
  const raycast::LidarSimulator sim(w->lidar, lidar_settings);
  f.sweep_start_s = trajectory.start_time() + static_cast<double>(k) * settings_.frame_interval_s;
  // The sweep goes into the frame's own point buffers; the per-point laser indices, which the
  // frame does not keep, into this thread's.
  thread_local raycast::SweepResult sweep;
  sweep.cloud = std::move(f.cloud);
  sim.simulate_into(f.sweep_start_s, mix_seed(settings_.seed, kStreamLidar, k), sweep);
  f.cloud = std::move(sweep.cloud);
  f.image_time_s = sweep.reference_time_s;
  f.timings.lidar_s = seconds_since(t0);

  const SE3 T_lidar_cam = T_vehicle_lidar_ * T_cam_lidar_.inverse();
  const PoseAt pose_at = [&](double t) { return trajectory.pose_at(t) * T_lidar_cam; };
  f.T_world_cam = pose_at(f.image_time_s);
  f.render = w->renderer.render(camera_, pose_at, f.image_time_s + settings_.camera_time_offset_s,
                                mix_seed(settings_.seed, kStreamNoise, k), n);
  f.image = f.render.image;
  f.timings.trace_s = f.render.timings.trace_s;
  f.timings.shade_s = f.render.timings.shade_s;
  f.timings.develop_s = f.render.timings.develop_s;
}

bool SequenceGenerator::frame_complete(const fs::path& dir, std::size_t k) {
  for (int i = 0; i < 7; ++i)
    if (!fs::exists(frame_file(dir, i, k))) return false;
  return true;
}

void SequenceGenerator::write_frame(GeneratedFrame& f, const fs::path& dir) const {
  auto t0 = Clock::now();
  // Coders by content (bench_render BM_Encode, one 1242x375 frame): the depth is smooth, and
  // its repeats lie at many distances (libdeflate); the normals are the geometric normals of
  // faceted meshes, constant over each face, and the masks are constant over each object, so
  // string matching at the previous pixel and the row above finds what libdeflate finds
  // (normals 2x, masks 9x faster); the image, whose sensor noise leaves string matching few
  // matches, is Huffman coded alone (21 -> 4.7 ms against OpenCV, and 4% smaller).
  const std::string depth = encode_exr_fast(f.render.depth, exr_compression_);
  const std::string normals = encode_exr_fast(f.render.normals, exr_compression_, ZlibCoder::kRuns);
  const std::string instance = encode_png(f.render.instance, PngFilter::kUp, PngCoder::kRuns);
  const std::string semantic = encode_png(f.render.semantic, PngFilter::kUp, PngCoder::kRuns);
  const std::string image = encode_png(f.image, PngFilter::kUp, PngCoder::kHuffman);
  f.timings.encode_s += seconds_since(t0);

  t0 = Clock::now();
  for (const char* sub : kFrameDirs) fs::create_directories(dir / sub);
  // Side files first, then image_2, then velodyne and velodyne_labels through core's writer
  // (the cloud carries label, instance, range_true and time). A kill between files leaves a
  // frame that frame_complete() rejects, and --resume writes it again.
  write_file_atomic(frame_file(dir, 2, f.index), depth);
  write_file_atomic(frame_file(dir, 3, f.index), normals);
  write_file_atomic(frame_file(dir, 4, f.index), instance);
  write_file_atomic(frame_file(dir, 5, f.index), semantic);
  write_file_atomic(frame_file(dir, 0, f.index), image);
  check_labels(f.cloud);
  const OdometryWriter writer(dir, make_calibration(camera_, T_cam_lidar_));
  writer.write_frame(f.index, cv::Mat(), f.cloud);  // the sweep and its labels
  f.timings.write_s += seconds_since(t0);
}

// ---------------------------------------------------------------------------------------------

namespace {

nlohmann::json make_manifest(const SequenceGenerator& gen, const std::string& started,
                             bool complete) {
  const GenerateSettings& s = gen.settings();
  nlohmann::json m;
  m["generator"] = kGenerator;
  m["format_version"] = kFormatVersion;
  m["calibench_version"] = version();
  m["machine"] = machine_description();
  m["seed"] = s.seed;
  m["settings"] = settings_to_json(s);
  m["scene_path"] = gen.scene_path().string();
  m["scene_digest"] = gen.scene_digest();
  const CameraModel& c = gen.camera();
  m["camera"] = {{"width", c.width},
                 {"height", c.height},
                 {"fx", c.fx},
                 {"fy", c.fy},
                 {"cx", c.cx},
                 {"cy", c.cy},
                 {"offset", {c.offset.x(), c.offset.y(), c.offset.z()}}};
  m["T_cam_lidar"] = matrix_json(gen.T_cam_lidar());
  m["T_vehicle_lidar"] = matrix_json(gen.T_vehicle_lidar());
  m["frames"] = s.frames;
  if (s.randomization.enabled) {
    // What was drawn (a pure function of the seed, recorded for the reader).
    nlohmann::json draws = nlohmann::json::array();
    const std::size_t n = s.randomization.per_frame ? s.frames : 1;
    for (std::size_t k = 0; k < n; ++k) draws.push_back(to_json(gen.domain_draw(k)));
    m["randomization"] = {
        {"seed", s.seed}, {"per_frame", s.randomization.per_frame}, {"draws", draws}};
  }
  m["started_utc"] = started;
  m["finished_utc"] = complete ? nlohmann::json(utc_now()) : nlohmann::json(nullptr);
  m["complete"] = complete;
  return m;
}

/// The first key whose value differs between two JSON objects ("render.gamma"), or "".
std::string first_difference(const nlohmann::json& a, const nlohmann::json& b,
                             const std::string& prefix = "") {
  if (a.is_object() && b.is_object()) {
    for (auto it = a.begin(); it != a.end(); ++it) {
      const std::string key = prefix.empty() ? it.key() : prefix + "." + it.key();
      if (!b.contains(it.key())) return key;
      const std::string d = first_difference(*it, b.at(it.key()), key);
      if (!d.empty()) return d;
    }
    for (auto it = b.begin(); it != b.end(); ++it)
      if (!a.contains(it.key())) return prefix.empty() ? it.key() : prefix + "." + it.key();
    return "";
  }
  return a == b ? "" : (prefix.empty() ? "(root)" : prefix);
}

/// Remove what a previous generation wrote into dir (and nothing else).
void remove_previous(const fs::path& dir) {
  for (const char* sub : kFrameDirs) fs::remove_all(dir / sub);
  for (const char* file : {"calib.txt", "times.txt", "poses.txt", kManifest})
    fs::remove(dir / file);
}

bool non_empty_dir(const fs::path& dir) {
  return fs::is_directory(dir) && fs::directory_iterator(dir) != fs::directory_iterator();
}

}  // namespace

nlohmann::json read_manifest(const fs::path& path) {
  const fs::path file = fs::is_directory(path) ? path / kManifest : path;
  if (!fs::exists(file))
    throw DataError(file.string(), "no manifest.json (not a generated sequence?)");
  try {
    nlohmann::json m = nlohmann::json::parse(read_file(file));
    if (m.value("generator", "") != kGenerator)
      throw DataError(file.string(), "not a calibench generate manifest ('generator' field)");
    return m;
  } catch (const nlohmann::json::exception& e) {
    throw DataError(file.string(), fmt::format("invalid JSON: {}", e.what()));
  }
}

GenerateResult generate_sequence(const GenerateSettings& settings,
                                 const ProgressCallback& progress) {
  const auto t_start = Clock::now();
  settings.validate();
  if (settings.out_dir.empty()) throw ConfigError("generate: no output folder given");
  const fs::path dir = settings.out_dir;
  std::string started = utc_now();

  if (fs::exists(dir) && !fs::is_directory(dir))
    throw ConfigError(
        fmt::format("generate: output '{}' exists and is not a folder", dir.string()));
  const bool has_manifest = fs::exists(dir / kManifest);
  if (settings.resume && has_manifest) {
    const nlohmann::json old = read_manifest(dir);
    // The frame count may grow: frames do not depend on how many follow them.
    // The old settings read back and written again: keys added since take their defaults.
    nlohmann::json before = settings_to_json(settings_from_json(old.at("settings"), kManifest)),
                   now = settings_to_json(settings);
    before.erase("frames");
    now.erase("frames");
    const std::string diff = first_difference(before, now);
    if (!diff.empty())
      throw ConfigError(fmt::format(
          "generate --resume: settings differ from {} at '{}'; use the same options, or --force",
          (dir / kManifest).string(), diff));
    started = old.value("started_utc", started);
  } else if (settings.resume && non_empty_dir(dir)) {
    throw ConfigError(fmt::format(
        "generate --resume: '{}' has no manifest.json, so it is not a sequence to resume",
        dir.string()));
  } else if (!settings.force && non_empty_dir(dir)) {
    throw ConfigError(fmt::format(
        "generate: output folder '{}' exists and is not empty; pass --resume to continue it or "
        "--force to overwrite it",
        dir.string()));
  }
  // Everything is resolved (scene, camera, LiDAR) before the folder is touched, so bad
  // settings leave it as it was.
  const SequenceGenerator gen(settings);
  if (settings.force && !settings.resume) remove_previous(dir);
  fs::create_directories(dir);
  write_file_atomic(dir / kManifest, make_manifest(gen, started, false).dump(2) + "\n");

  GenerateResult result;
  result.dir = dir;
  result.frames = settings.frames;
  result.camera = gen.camera();
  result.T_cam_lidar = gen.T_cam_lidar();
  result.scene_triangles = gen.scene_triangles();

  std::vector<std::size_t> todo;
  for (std::size_t k = 0; k < settings.frames; ++k) {
    if (settings.resume && SequenceGenerator::frame_complete(dir, k))
      ++result.frames_resumed;
    else
      todo.push_back(k);
  }
  // Frames side by side, one per worker, and the threads left over inside each frame.
  const int threads = resolve_threads(settings.threads);
  const int workers = parallel_workers(todo.size(), threads);
  const int inner = std::max(1, threads / workers);
  result.threads = threads;

  std::vector<double> times(settings.frames);
  std::vector<SE3> poses(settings.frames);
  std::mutex mutex;
  std::size_t done = result.frames_resumed;
  if (progress) progress(done, settings.frames, "starting");
  std::vector<GeneratedFrame> buffers(static_cast<std::size_t>(workers));  // one per worker
  parallel_for(todo.size(), workers, [&](std::size_t i, int worker) {
    GeneratedFrame& f = buffers[static_cast<std::size_t>(worker)];
    gen.frame(todo[i], inner, f);
    gen.write_frame(f, dir);
    const std::lock_guard<std::mutex> lock(mutex);
    result.timings += f.timings;
    result.points += f.cloud.size();
    ++result.frames_written;
    ++done;
    if (progress) progress(done, settings.frames, fmt::format("frame {}", f.index));
  });

  // Metadata last: image times and camera-0 poses relative to frame 0 (KITTI's poses.txt).
  const SE3 T0_inv = gen.T_world_cam(0).inverse();
  for (std::size_t k = 0; k < settings.frames; ++k) {
    times[k] = gen.image_time(k);
    poses[k] = T0_inv * gen.T_world_cam(k);
  }
  const OdometryWriter writer(dir, make_calibration(gen.camera(), gen.T_cam_lidar()));
  writer.write_metadata(times, poses);
  write_file_atomic(dir / kManifest, make_manifest(gen, started, true).dump(2) + "\n");
  result.seconds = seconds_since(t_start);
  return result;
}

namespace {

std::unique_ptr<SequenceGenerator> generator_from_manifest(const nlohmann::json& manifest,
                                                           std::size_t k) {
  if (manifest.value("format_version", 0) != kFormatVersion)
    throw ConfigError(fmt::format("regenerate: manifest format {} is not this generator's ({})",
                                  manifest.value("format_version", 0), kFormatVersion));
  GenerateSettings s = settings_from_json(manifest.at("settings"), "manifest.settings");
  if (k >= s.frames)
    throw ConfigError(
        fmt::format("regenerate: frame {} is out of range (sequence has {} frames)", k, s.frames));
  auto gen = std::make_unique<SequenceGenerator>(s);
  if (gen->scene_digest() != manifest.value("scene_digest", ""))
    throw ConfigError(fmt::format(
        "regenerate: scene file {} changed since the sequence was generated (digest {} vs {})",
        gen->scene_path().string(), gen->scene_digest(), manifest.value("scene_digest", "")));
  return gen;
}

}  // namespace

GeneratedFrame regenerate_frame(const nlohmann::json& manifest, std::size_t k, int threads) {
  return generator_from_manifest(manifest, k)->frame(k, threads);
}

void regenerate_frame_to(const fs::path& sequence_dir, std::size_t k, const fs::path& out_dir,
                         int threads) {
  const nlohmann::json manifest = read_manifest(sequence_dir);
  const auto gen = generator_from_manifest(manifest, k);
  GeneratedFrame f = gen->frame(k, threads);
  gen->write_frame(f, out_dir);
}

}  // namespace calibench::render
