// The SequenceGenerator (generate.hpp): the worlds of a sequence, each frame's scene, domain
// draw, image, sweep and ground truth, and writing a frame's files. Settings are
// generate_settings.cpp's; the sequence on disk (manifest, resume) generate_sequence.cpp's.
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
#include "generate_internal.hpp"

namespace calibench::render {

using namespace detail;

namespace detail {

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

}  // namespace detail

namespace {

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
  d.texture_contrast_scale =
      rng.uniform(r.texture_contrast_scale_min, r.texture_contrast_scale_max);
  d.texture_detail_scale = rng.uniform(r.texture_detail_scale_min, r.texture_detail_scale_max);
  return d;
}

RenderSettings render_for(const GenerateSettings& s, std::size_t k) {
  RenderSettings r = s.render;
  if (!s.randomization.enabled) return r;
  const DomainDraw d = draw_domain(s, k);
  // With auto-exposure the drawn stops are a compensation after metering (metering would undo
  // a shift of its range's centre); without it they move the fixed exposure, as before.
  (r.auto_exposure ? r.exposure_compensation_ev : r.exposure_ev) += d.exposure_ev_delta;
  r.shot_noise *= d.noise_scale;
  r.read_noise *= d.noise_scale;
  r.texture_scale *= d.texture_scale;
  r.texture_contrast *= d.texture_contrast_scale;
  r.texture_detail *= d.texture_detail_scale;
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

RenderSettings SequenceGenerator::render_settings(std::size_t k) const {
  return render_for(settings_, k);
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


}  // namespace calibench::render
