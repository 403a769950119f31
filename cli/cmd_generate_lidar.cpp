// calibench generate-lidar --scene S --frames N --out DIR: simulated LiDAR sweeps of a scene
// in KITTI odometry layout, with per-point ground truth in velodyne_labels/.
#include <memory>

#include <unistd.h>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/raycast/sequence.hpp"
#include "calibench/scenes/scene_file.hpp"
#include "command.hpp"

namespace calibench::cli {
namespace {

struct GenerateLidarOptions {
  std::string scene = "street";
  std::size_t frames = raycast::LidarSequenceSettings{}.frames;
  std::string out;
  std::uint64_t seed = 0;
  std::string lidar;
  int threads = 0;
  bool deskew = false;
  bool no_noise = false;
  bool no_motion = false;
  int sub_rays = raycast::LidarSimSettings{}.sub_rays;
  double drop_random = raycast::LidarSimSettings{}.drop_random_probability;
  bool birds_eye = false;
};

int run_generate_lidar(const GenerateLidarOptions& o) {
  if (o.frames == 0) throw ConfigError("--frames must be >= 1");
  if (o.sub_rays < 1) throw ConfigError("--sub-rays must be >= 1");
  if (o.drop_random < 0.0 || o.drop_random > 1.0)
    throw ConfigError("--drop-random must lie in [0, 1]");
  const std::filesystem::path scene_path = scenes::resolve_scene_path(o.scene);
  const scenes::Scene scene = scenes::load_scene(scene_path, o.seed);

  raycast::LidarSequenceSettings settings;
  settings.frames = o.frames;
  settings.lidar = o.lidar;
  settings.seed = o.seed;
  settings.birds_eye = o.birds_eye;
  settings.sim.threads = o.threads;
  settings.sim.deskew = o.deskew;
  settings.sim.range_noise = !o.no_noise;
  settings.sim.motion_distortion = !o.no_motion;
  settings.sim.sub_rays = o.sub_rays;
  settings.sim.drop_random_probability = o.drop_random;

  ProgressBar bar("generate-lidar", ::isatty(::fileno(stderr)) != 0);
  const raycast::LidarSequenceResult r =
      raycast::generate_lidar_sequence(scene, settings, o.out, bar.callback());
  bar.finish();
  fmt::print("scene     {} ({}, seed {}, {} triangles, world built in {:.2f} s)\n", scene.name,
             scene_path.string(), scene.seed, r.triangles, r.build_seconds);
  fmt::print("wrote     {} sweeps, {} points ({:.0f} per sweep) to {}\n", r.frames, r.points,
             static_cast<double>(r.points) / static_cast<double>(r.frames), r.dir.string());
  fmt::print("simulated {:.1f} sweeps/s\n", static_cast<double>(r.frames) / r.simulate_seconds);
  return 0;
}

CALIBENCH_COMMAND(
    "generate-lidar",
    "Simulate LiDAR sweeps of a scene into a KITTI odometry sequence (velodyne/, "
    "velodyne_labels/, calib.txt, times.txt, poses.txt, manifest.json)",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<GenerateLidarOptions>();
      sub.add_option("--scene", o->scene,
                     "Scene file, or a preset: street, canyon, suburban, street-1m")
          ->capture_default_str();
      sub.add_option("--frames", o->frames, "Number of sweeps")->capture_default_str();
      sub.add_option("--out", o->out, "Output sequence folder")->required();
      sub.add_option("--seed", o->seed, "Seed (0 = the scene file's)")->capture_default_str();
      sub.add_option("--lidar", o->lidar,
                     "LiDAR preset (hdl64e, vlp16, hdl32e, os128) or beam-table "
                     "file; default: the scene rig's");
      sub.add_option("--threads", o->threads, "Tracing threads (0 = all)")->capture_default_str();
      sub.add_flag("--deskew", o->deskew,
                   "Write motion-compensated sweeps (in the sensor frame at the "
                   "camera trigger) instead of raw ones");
      sub.add_flag("--no-noise", o->no_noise, "No range noise");
      sub.add_flag("--no-motion", o->no_motion,
                   "Trace every ray from the pose at the camera trigger");
      sub.add_option("--sub-rays", o->sub_rays, "Rays per beam for beam divergence (1 = off)")
          ->capture_default_str();
      sub.add_option("--drop-random", o->drop_random, "Probability of dropping a return at random")
          ->capture_default_str();
      sub.add_flag("--birds-eye", o->birds_eye,
                   "Also write birds_eye/NNNNNN.png top views for inspection");
      return [o] { return run_generate_lidar(*o); };
    });

}  // namespace
}  // namespace calibench::cli
