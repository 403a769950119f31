// calibench generate --scene scenes/presets/street.yaml --frames N --out DIR [--seed S]
//   [--lidar hdl64e] [--camera kitti-p2] [--preset fixture] [--resume|--force]
//   [--sequences M [--shard K/N]]   (a set: sequence i in DIR/NN with seed S + i)
// Built only when the render module is (it needs the scenes and raycast modules).
#if __has_include("calibench/render/generate.hpp")
#include <memory>
#include <optional>

#include <fmt/format.h>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/progress.hpp"
#include "calibench/core/transform.hpp"
#include "calibench/render/generate.hpp"
#include "calibench/render/sequence_set.hpp"
#include "calibench/validate/sweep.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

struct GenerateOptions {
  std::string preset = "default";
  std::string scene, out, lidar, camera, vary_scene, vary_extrinsic, exr_compression, shard;
  std::string settings_file;
  std::size_t frames = 0, sequences = 0;
  std::uint64_t seed = 0;
  int lidar_firings = -1, supersampling = 0, threads = 0;
  bool seed_given = false, resume = false, force = false, quiet = false;
  bool no_noise = false, no_shadows = false, motion_blur = false;
  bool randomize = false, randomize_per_frame = false;
  std::optional<double> time_offset_s, density, defocus_sigma_px, frame_interval_s;
};

// Generates (or resumes) one sequence and prints what it wrote.
void generate_one(const render::GenerateSettings& s, bool quiet, const std::string& label) {
  ProgressBar bar(label, !quiet);
  const render::GenerateResult r = render::generate_sequence(s, bar.callback());
  bar.finish();
  const double written = static_cast<double>(std::max<std::size_t>(1, r.frames_written));
  fmt::print("sequence {} ({} frames: {} written, {} kept from before)\n", r.dir.string(), r.frames,
             r.frames_written, r.frames_resumed);
  fmt::print("camera   {}x{} fx {:.2f} cx {:.2f} cy {:.2f}; scene {} triangles\n", r.camera.width,
             r.camera.height, r.camera.fx, r.camera.cx, r.camera.cy, r.scene_triangles);
  const Vec3 t = r.T_cam_lidar.translation();
  const Vec3 e = euler_from_rotation(r.T_cam_lidar.linear()) * 180.0 / M_PI;
  fmt::print("Tr       roll {:.3f} pitch {:.3f} yaw {:.3f} deg, t ({:.3f}, {:.3f}, {:.3f}) m\n",
             e.x(), e.y(), e.z(), t.x(), t.y(), t.z());
  if (r.frames_written > 0) {
    const render::FrameTimings& ft = r.timings;
    fmt::print("time     {:.2f} s on {} threads, {:.1f} frames/s, {:.0f} points/frame\n", r.seconds,
               r.threads, static_cast<double>(r.frames_written) / std::max(1e-9, r.seconds),
               static_cast<double>(r.points) / written);
    fmt::print(
        "per frame (thread ms): scene {:.1f}, lidar {:.1f}, trace {:.1f}, shade {:.1f}, "
        "develop {:.1f}, encode {:.1f}, write {:.1f}\n",
        1e3 * ft.scene_s / written, 1e3 * ft.lidar_s / written, 1e3 * ft.trace_s / written,
        1e3 * ft.shade_s / written, 1e3 * ft.develop_s / written, 1e3 * ft.encode_s / written,
        1e3 * ft.write_s / written);
  }
}

int run_generate(const GenerateOptions& o) {
  // Validate everything before any work: preset first, explicit options override it.
  render::GenerateSettings s = render::generate_preset(o.preset);
  if (!o.settings_file.empty()) {
    nlohmann::json patch;
    try {
      patch = nlohmann::json::parse(read_file(o.settings_file));
    } catch (const nlohmann::json::exception& e) {
      throw ConfigError(fmt::format("{}: not valid JSON: {}", o.settings_file, e.what()));
    }
    s = render::apply_settings_patch(s, patch, o.settings_file);
  }
  if (o.out.empty()) throw ConfigError("--out DIR is required");
  s.out_dir = o.out;
  if (!o.scene.empty()) s.scene = o.scene;
  if (o.frames > 0) s.frames = o.frames;
  if (o.seed_given) s.seed = o.seed;
  if (!o.lidar.empty()) s.lidar = o.lidar;
  if (o.lidar_firings >= 0) s.lidar_firings = o.lidar_firings;
  if (!o.camera.empty()) s.camera = o.camera;
  if (!s.camera.empty()) render::parse_camera_spec(s.camera);  // a clear error now, not later
  if (!o.vary_scene.empty()) s.scene_variation = render::parse_scene_variation(o.vary_scene);
  if (!o.vary_extrinsic.empty()) {
    const DecalibRange r = DecalibRange::parse(o.vary_extrinsic);
    s.extrinsic_rotation_deg = r.max_rotation_rad * 180.0 / M_PI;
    s.extrinsic_translation_m = r.max_translation_m;
  }
  if (!o.exr_compression.empty()) s.exr_compression = o.exr_compression;
  if (o.supersampling > 0) s.render.supersampling = o.supersampling;
  if (o.randomize || o.randomize_per_frame) s.randomization.enabled = true;
  if (o.randomize_per_frame) s.randomization.per_frame = true;
  if (o.no_noise) s.render.sensor_noise = false;
  if (o.no_shadows) s.render.shadows = false;
  if (o.motion_blur) s.render.motion_blur = true;
  if (o.frame_interval_s) s.frame_interval_s = *o.frame_interval_s;
  if (o.time_offset_s) s.camera_time_offset_s = *o.time_offset_s;
  if (o.density) s.scene_density = *o.density;
  if (o.defocus_sigma_px) {
    s.render.defocus_blur = *o.defocus_sigma_px > 0;
    s.render.defocus_sigma_px = *o.defocus_sigma_px;
  }
  s.resume = o.resume;
  s.force = o.force;
  s.threads = o.threads;
  s.validate();
  if (!o.shard.empty() && o.sequences == 0)
    throw ConfigError("--shard K/N splits a set of sequences: it needs --sequences M");
  if (o.sequences > 0) {
    const validate::Shard shard =
        o.shard.empty() ? validate::Shard{} : validate::Shard::parse(o.shard);
    const auto set = render::sequence_set(s.out_dir, o.sequences, s.seed, shard.index, shard.count);
    fmt::print("{} of {} sequences in {}{}\n", set.size(), o.sequences, s.out_dir.string(),
               shard.whole() ? "" : " (shard " + shard.label() + ")");
    for (const render::SetSequence& seq : set) {
      render::GenerateSettings si = s;
      si.out_dir = seq.dir;
      si.seed = seq.seed;
      generate_one(si, o.quiet, "generate " + seq.name);
    }
    return 0;
  }
  generate_one(s, o.quiet, "generate");
  return 0;
}

CALIBENCH_COMMAND(
    "generate",
    "Render camera images and simulate LiDAR sweeps of a scene into a KITTI odometry sequence "
    "with exact extrinsics and full ground truth",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<GenerateOptions>();
      // Help texts print the defaults of render::GenerateSettings and of the presets, the only
      // place they are written.
      const render::GenerateSettings defaults;
      sub.add_option("--preset", o->preset,
                     fmt::format("Starting settings: default (kitti-p2, hdl64e, {} frames), kitti "
                                 "(the default calibrated to KITTI's statistics, "
                                 "render/README.md) or fixture (tiny test fixture: small image, "
                                 "16-beam LiDAR, {} frames)",
                                 defaults.frames, render::generate_preset("fixture").frames));
      sub.add_option("--settings", o->settings_file,
                     "JSON merge patch on the preset's settings, keyed as the manifest's "
                     "'settings' (e.g. {\"render\": {\"exposure_ev\": -1}}); options override it")
          ->check(CLI::ExistingFile);
      sub.add_option(
          "--scene", o->scene,
          fmt::format("Scene file or shipped preset name (default: {})", defaults.scene));
      sub.add_option("--frames", o->frames, "Number of frames (default: the preset's)");
      sub.add_option("--out", o->out, "Output sequence folder")->required();
      sub.add_option("--seed", o->seed, fmt::format("Random seed (default {})", defaults.seed))
          ->each([o](const std::string&) { o->seed_given = true; });
      sub.add_option("--lidar", o->lidar,
                     "LiDAR preset (hdl64e, vlp16, hdl32e, os128) or beam-table file");
      sub.add_option("--lidar-firings", o->lidar_firings,
                     "Firings per revolution (0 = the model's)");
      sub.add_option("--camera", o->camera,
                     "Camera preset (kitti-p2, kitti-p0, half, fixture) or W,H,fx,fy,cx,cy");
      sub.add_option("--vary-scene", o->vary_scene,
                     "Scene variation: none, sequence or frame (new street and sun each frame)");
      sub.add_option("--vary-extrinsic", o->vary_extrinsic,
                     "Vary T_cam_lidar per sequence around the KITTI-like rig: DEG,M (each Euler "
                     "angle within +-DEG, each axis within +-M)");
      sub.add_option("--supersampling", o->supersampling, "Samples per pixel per axis");
      sub.add_option("--exr-compression", o->exr_compression, "none, zip, piz or rle");
      sub.add_flag("--randomize", o->randomize,
                   "Domain randomisation per sequence: sun and sky, exposure, noise, blur, "
                   "material colours and reflectivities, texture scale, street density and the "
                   "rig's mounting, drawn from the seed (ranges: --settings "
                   "{\"randomization\": {...}}, render/README.md)");
      sub.add_flag("--randomize-per-frame", o->randomize_per_frame,
                   "Domain randomisation drawn anew every frame (the mounting stays per "
                   "sequence)");
      sub.add_flag("--no-noise", o->no_noise, "No sensor noise in the images");
      sub.add_flag("--no-shadows", o->no_shadows, "No shadow rays");
      sub.add_flag("--motion-blur", o->motion_blur, "Motion blur over the shutter time");
      sub.add_option("--frame-interval", o->frame_interval_s,
                     fmt::format("Seconds between frames (default {}: every sweep at 10 Hz; larger "
                                 "values spread a sequence over more of the street)",
                                 defaults.frame_interval_s));
      sub.add_option("--camera-time-offset", o->time_offset_s,
                     "Camera-LiDAR sync error (s): the image is taken this long after the "
                     "head faces forward; calib, times and poses stay nominal");
      sub.add_option("--density", o->density,
                     "Street density 0..3 (cars, poles, trees, signs), replacing the scene's");
      sub.add_option("--defocus-blur", o->defocus_sigma_px,
                     "Optical blur: Gaussian PSF sigma in pixels (0 = sharp)");
      sub.add_option("--threads", o->threads, "Worker threads (0 = all cores)");
      sub.add_option("--sequences", o->sequences,
                     "Generate a set of M sequences: sequence i in OUT/NN with seed S + i");
      sub.add_option("--shard", o->shard,
                     "With --sequences: only the sequences i with i mod N = K - 1, e.g. 2/4 "
                     "(N such runs write what one unsharded run writes)");
      auto* resume = sub.add_flag("--resume", o->resume, "Continue an interrupted run");
      auto* force = sub.add_flag("--force", o->force, "Overwrite an existing sequence");
      resume->excludes(force);
      sub.add_flag("--quiet", o->quiet, "No progress bar");
      return [o] { return run_generate(*o); };
    });

}  // namespace
}  // namespace calibench::cli
#endif
