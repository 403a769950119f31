#pragma once
// Synthetic dataset generation: camera images and LiDAR sweeps of one Embree world, written
// as a KITTI odometry sequence with exact extrinsics and full ground truth.
//
// Layout of a generated sequence (every file written atomically):
//   image_2/NNNNNN.png       8-bit BGR camera image (rectified camera 2, P2 in calib.txt)
//   velodyne/NNNNNN.bin      KITTI float32 (x, y, z, reflectance) records, LiDAR frame
//   calib.txt                P0..P3 and Tr = the ground-truth T_cam_lidar
//   times.txt, poses.txt     image times (s) and camera-0 poses relative to frame 0
//   depth_2/NNNNNN.exr       float32 metres along the optical axis (channel Y), 0 = none
//   normals_2/NNNNNN.exr     float32 camera-frame unit normals (channels R, G, B = x, y, z)
//   instance_2/NNNNNN.png    16-bit instance ids (0 = background / stuff)
//   semantic_2/NNNNNN.png    16-bit semantic classes (SemanticKITTI numbering)
//   velodyne_labels/NNNNNN.bin  per point, 16 bytes: uint16 semantic, uint16 pad,
//                            uint32 instance, float32 noise-free range (m), float32 time (s)
//   manifest.json            generator version, seed and every setting (see regenerate_frame)
//
// Timing (as KITTI): frame k's sweep starts at trajectory start + k * frame_interval_s; the
// image is taken when the spinning head faces forward (SweepResult::reference_time_s). The
// image pose and each LiDAR point's pose come from the trajectory at their own times.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/core/point_cloud.hpp"
#include "calibench/core/progress.hpp"
#include "calibench/core/transform.hpp"
#include "calibench/raycast/lidar.hpp"
#include "calibench/render/exr.hpp"
#include "calibench/render/renderer.hpp"
#include "calibench/render/settings.hpp"

namespace calibench::render {

namespace fs = std::filesystem;

/// How often the scene is re-drawn from its generator (the street's seed and the sun).
enum class SceneVariation {
  kNone,         ///< the scene file's own seed and sun, every frame
  kPerSequence,  ///< one seeded variation for the whole sequence
  kPerFrame,     ///< a new seeded variation every frame (diverse training sets, no continuity)
};
std::string to_string(SceneVariation v);
/// "none", "sequence", "frame". Throws ConfigError otherwise.
SceneVariation parse_scene_variation(const std::string& name);

/// Domain randomisation for training data (issue #27): what is drawn, from which ranges, per
/// sequence or per frame. Every draw comes from the generator's seed (stream kStreamDomain, the
/// sequence or frame index), so a sequence is a pure function of its manifest. A range [lo, hi]
/// with lo == hi is fixed at that value; the scale factors multiply the preset's own value.
struct DomainRandomization {
  bool enabled = false;
  /// Per frame needs a new world every frame (as scene_variation "frame"); per sequence draws
  /// once and shares the world.
  bool per_frame = false;
  // Lighting (the sun's direction is drawn by scene_variation's sun elevation range).
  double sun_intensity_scale_min = 0.6, sun_intensity_scale_max = 1.4;
  double sky_intensity_scale_min = 0.7, sky_intensity_scale_max = 1.4;
  // Camera.
  double exposure_ev_delta_min = -0.7, exposure_ev_delta_max = 0.5;  ///< stops added
  double noise_scale_min = 0.5, noise_scale_max = 2.0;  ///< shot and read noise sigma factor
  double defocus_sigma_px_min = 0.0, defocus_sigma_px_max = 1.0;  ///< PSF sigma (0 = sharp)
  // Materials: each material's albedo channels and LiDAR reflectivity get their own factor.
  double albedo_scale_min = 0.75, albedo_scale_max = 1.25;
  double reflectivity_scale_min = 0.7, reflectivity_scale_max = 1.4;
  double texture_scale_min = 0.8, texture_scale_max = 1.25;  ///< RenderSettings::texture_scale
  /// Factors on RenderSettings::texture_contrast and texture_detail (drawn after the others, so
  /// that adding them left the other draws of a seed as they were).
  double texture_contrast_scale_min = 0.7, texture_contrast_scale_max = 1.4;
  double texture_detail_scale_min = 0.5, texture_detail_scale_max = 1.5;
  // Scene.
  double density_min = 0.5, density_max = 2.5;  ///< street density (0..3)
  // Sensor mounting, per sequence: the rig (LiDAR and camera together) on the vehicle.
  double mount_height_delta_m = 0.15;  ///< uniform in +- (m), on T_vehicle_lidar's z
  double mount_tilt_deg = 1.5;         ///< roll and pitch, each uniform in +- (degrees)

  /// Throws ConfigError naming the field (a range with min > max, or out of bounds).
  void validate() const;
};

/// One draw of the randomisation (what a sequence or frame got), for the manifest.
struct DomainDraw {
  double sun_intensity_scale = 1, sky_intensity_scale = 1, exposure_ev_delta = 0;
  double noise_scale = 1, defocus_sigma_px = 0, texture_scale = 1, density = -1;
  std::uint64_t material_seed = 0;  ///< seeds the per-material albedo and reflectivity factors
  double texture_contrast_scale = 1, texture_detail_scale = 1;
};
nlohmann::json to_json(const DomainDraw& d);

struct GenerateSettings {
  std::string scene = "street";  ///< scene file path or shipped preset name
  std::size_t frames = 10;
  fs::path out_dir;
  std::uint64_t seed = 1;
  std::string lidar;      ///< LiDAR preset or beam-table file; empty = the scene rig's
  int lidar_firings = 0;  ///< firings per revolution override (0 = the model's), for fixtures
  std::string camera;     ///< camera preset or "W,H,fx,fy,cx,cy"; empty = the scene rig's
  double frame_interval_s = 0.1;  ///< time between frames (s); KITTI: one sweep, 10 Hz
  SceneVariation scene_variation = SceneVariation::kNone;
  /// Sun elevation range when the scene varies (degrees above the horizon).
  double sun_elevation_min_deg = 20.0, sun_elevation_max_deg = 70.0;
  /// Per-sequence extrinsic variation around the rig's T_cam_lidar (KITTI's by default):
  /// T_cam_lidar = T_delta * T_rig, each Euler angle of T_delta uniform in +-rotation and each
  /// translation axis uniform in +-translation (camera frame). Zero: the rig as it is.
  double extrinsic_rotation_deg = 0.0;
  double extrinsic_translation_m = 0.0;
  /// Camera-LiDAR synchronisation error (s): the image (and its depth, normal and mask ground
  /// truth) is taken this long after the moment the spinning head faces forward, while
  /// times.txt, poses.txt and calib.txt record the nominal values, as a rig with an unknown
  /// trigger offset would. With ego motion the scan then no longer lines up with the image.
  double camera_time_offset_s = 0.0;
  /// Density of the procedural street (0..3: cars, poles, trees, signs), replacing the scene
  /// file's `street.density`; negative keeps the file's own.
  double scene_density = -1.0;
  bool resume = false;  ///< continue an interrupted run in out_dir (settings must match)
  bool force = false;   ///< overwrite an existing sequence in out_dir
  int threads = 0;      ///< 0 = all hardware threads; files do not depend on it
  std::string exr_compression = "zip";  ///< none, zip, piz, rle
  std::string preset = "default";       ///< the preset these settings started from (provenance)
  RenderSettings render;
  raycast::LidarSimSettings lidar_sim;
  DomainRandomization randomization;

  /// Throws ConfigError naming the field (resume/force are checked by generate_sequence).
  void validate() const;
};

/// Settings of a named preset: "default" (KITTI-like: kitti-p2 camera, HDL-64E, 10 frames) or
/// "fixture" (tiny deterministic sequences for committed test fixtures: the "fixture" camera,
/// a 16-beam LiDAR at 900 firings, 3 frames, well under 5 MB with full ground truth) or
/// "kitti" (the default calibrated to KITTI's sensor and scene statistics, issue #27: the
/// street-kitti scene, camera response, noise, blur and the LiDAR intensity response).
/// Throws ConfigError listing the presets.
GenerateSettings generate_preset(const std::string& name);

/// Everything a written sequence's manifest stores about the settings (all of them, except
/// out_dir, resume, force and threads, which do not change the files).
nlohmann::json settings_to_json(const GenerateSettings& s);
/// Inverse of settings_to_json; unknown keys are errors. `where` names the source in errors.
GenerateSettings settings_from_json(const nlohmann::json& j, const std::string& where);

/// `s` with a JSON merge patch (RFC 7386) applied to its settings_to_json() form, e.g.
/// {"render": {"exposure_ev": -1.2}, "lidar_sim": {"intensity_gain": 1.8}}; out_dir, resume,
/// force and threads are kept. Unknown keys are errors naming `where`.
GenerateSettings apply_settings_patch(const GenerateSettings& s, const nlohmann::json& patch,
                                      const std::string& where);

/// Where the time of a frame (or of a whole run, summed) went, seconds.
struct FrameTimings {
  double scene_s = 0;    ///< scene variation and Embree build (per-frame variation only)
  double lidar_s = 0;    ///< the sweep
  double trace_s = 0;    ///< camera primary + shadow rays
  double shade_s = 0;    ///< textures, lighting, ground-truth buffers
  double develop_s = 0;  ///< exposure, noise, tone curve
  double encode_s = 0;   ///< EXR, 16-bit PNG and label encoding (in memory)
  double write_s = 0;    ///< side files to disk, and image_2 + velodyne through OdometryWriter
  double total() const {
    return scene_s + lidar_s + trace_s + shade_s + develop_s + encode_s + write_s;
  }
  FrameTimings& operator+=(const FrameTimings& o);
};

/// One generated frame, in memory.
struct GeneratedFrame {
  std::size_t index = 0;
  double image_time_s = 0;  ///< when the image was taken (head facing forward)
  double sweep_start_s = 0;
  SE3 T_world_cam = SE3::Identity();  ///< rectified camera 0 at the image time
  cv::Mat image;                      ///< CV_8UC3 BGR
  PointCloud cloud;                   ///< LiDAR frame, with time/label/instance/range_true
  RenderOutput render;                ///< depth, normals, masks
  FrameTimings timings;
};

/// The resolved state of a generation run: scene(s), world(s), LiDAR, camera and extrinsic.
/// frame() is a pure function of (settings, k) and safe to call from several threads.
class SequenceGenerator {
 public:
  explicit SequenceGenerator(GenerateSettings settings);
  ~SequenceGenerator();
  SequenceGenerator(const SequenceGenerator&) = delete;
  SequenceGenerator& operator=(const SequenceGenerator&) = delete;

  /// Generate frame k. `threads` for the sweep and the render inside (0 = all).
  GeneratedFrame frame(std::size_t k, int threads = 0) const;
  /// The same into `frame`, reusing its point buffers: a loop over frames then allocates no
  /// fresh pages for the sweep (each costs a page fault, and more on a VM).
  void frame(std::size_t k, int threads, GeneratedFrame& frame) const;
  /// Write frame k's files into a sequence folder (creating the subfolders). Side files
  /// first, image_2 and velodyne last, each file atomically.
  void write_frame(GeneratedFrame& frame, const fs::path& dir) const;
  /// True when every file of frame k exists in dir.
  static bool frame_complete(const fs::path& dir, std::size_t k);

  const GenerateSettings& settings() const { return settings_; }
  const CameraModel& camera() const { return camera_; }
  const SE3& T_cam_lidar() const { return T_cam_lidar_; }
  const SE3& T_vehicle_lidar() const { return T_vehicle_lidar_; }
  std::size_t scene_triangles() const;
  /// Image time and camera-0 pose of frame k (without generating it).
  double image_time(std::size_t k) const;
  SE3 T_world_cam(std::size_t k) const;
  const fs::path& scene_path() const { return scene_path_; }
  const std::string& scene_digest() const { return scene_digest_; }
  /// The randomisation drawn for frame k (the sequence's draw unless per_frame); default
  /// values when randomisation is off.
  DomainDraw domain_draw(std::size_t k) const;
  /// The render settings frame k is developed with: the preset's, with the draw applied.
  RenderSettings render_settings(std::size_t k) const;

 private:
  struct World;
  std::shared_ptr<const World> world_for(std::size_t k) const;
  double trajectory_start(std::size_t k) const;

  GenerateSettings settings_;
  fs::path scene_path_;
  std::string scene_digest_;
  CameraModel camera_;
  SE3 T_cam_lidar_ = SE3::Identity();
  SE3 T_vehicle_lidar_ = SE3::Identity();
  std::unique_ptr<raycast::LidarModel> lidar_;
  std::shared_ptr<const World> shared_world_;  // unless the scene varies per frame
  ExrCompression exr_compression_{};
};

struct GenerateResult {
  fs::path dir;
  std::size_t frames = 0;          ///< frames in the sequence
  std::size_t frames_written = 0;  ///< generated in this run
  std::size_t frames_resumed = 0;  ///< found complete and kept (--resume)
  std::size_t points = 0;          ///< LiDAR points written in this run
  std::size_t scene_triangles = 0;
  CameraModel camera;
  SE3 T_cam_lidar = SE3::Identity();
  double seconds = 0;  ///< wall time of the run
  int threads = 1;
  FrameTimings timings;  ///< summed over the frames written (thread seconds)
};

/// Generate a sequence into settings.out_dir. An existing non-empty folder is an error unless
/// resume (continue; the manifest's settings must match) or force (remove what a previous
/// generation wrote, then start over). Frames are spread over `threads` workers.
GenerateResult generate_sequence(const GenerateSettings& settings,
                                 const ProgressCallback& progress = {});

/// Read a sequence's manifest.json (the file, or the sequence folder holding it).
nlohmann::json read_manifest(const fs::path& sequence_dir_or_manifest);
/// Regenerate frame k alone from a manifest, identical to the original files. Throws
/// ConfigError when the scene file changed since (its digest differs) or k is out of range.
GeneratedFrame regenerate_frame(const nlohmann::json& manifest, std::size_t k, int threads = 0);
/// regenerate_frame + write into `out_dir` with the sequence's layout (frame files only).
void regenerate_frame_to(const fs::path& sequence_dir, std::size_t k, const fs::path& out_dir,
                         int threads = 0);

/// A camera from a preset name ("kitti-p2", "kitti" = kitti-p2, "fixture", ...) or an explicit
/// "W,H,fx,fy,cx,cy" specification. Throws ConfigError explaining the accepted forms.
CameraModel parse_camera_spec(const std::string& spec);

}  // namespace calibench::render
