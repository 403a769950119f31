#pragma once
// LiDAR models and the sensor simulation.
//
// A model says where each beam points and when it fires; the simulator traces those rays in a
// World along the ego trajectory and applies the sensor effects of LidarSimSettings. Presets
// live in data files (raycast/data/lidars/*.yaml); a user-defined beam table is the same format.
//
// Sensor frame: x forward, y left, z up. Azimuth is measured counter-clockwise from +x. The
// head spins clockwise seen from above (as Velodynes do), starting and ending behind the car,
// so it faces forward in the middle of the sweep, when the camera is triggered (as in KITTI).
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "calibench/core/point_cloud.hpp"
#include "calibench/core/progress.hpp"
#include "calibench/core/transform.hpp"
#include "calibench/raycast/world.hpp"

namespace calibench::raycast {

namespace fs = std::filesystem;

/// One laser of a spinning sensor.
struct Beam {
  double elevation_rad = 0.0;         ///< above the horizontal plane
  double azimuth_offset_rad = 0.0;    ///< added to the head's azimuth
  Vec3 origin_offset = Vec3::Zero();  ///< beam origin in the sensor frame (m)
};

/// Where one ray starts and goes, in the sensor frame, and when it fires.
struct BeamRay {
  Vec3 origin = Vec3::Zero();
  Vec3 direction = Vec3::UnitX();  ///< unit
  double time_s = 0.0;             ///< since the start of the sweep
};

/// The interface every LiDAR model implements. Rays are indexed by (laser, firing); firings
/// are evenly spaced in time over one sweep.
class LidarModel {
 public:
  virtual ~LidarModel() = default;
  virtual std::string name() const = 0;
  virtual std::size_t laser_count() const = 0;
  virtual std::size_t firings_per_sweep() const = 0;
  virtual double sweep_period_s() const = 0;
  virtual double min_range_m() const = 0;
  virtual double max_range_m() const = 0;
  virtual double range_resolution_m() const = 0;
  virtual double beam_divergence_rad() const = 0;
  /// The ray of `laser` at `firing` (0 <= firing < firings_per_sweep()).
  virtual BeamRay ray(std::size_t laser, std::size_t firing) const = 0;
  /// Nominal elevation of a laser (rad), for ring-wise analysis.
  virtual double elevation_rad(std::size_t laser) const = 0;
  std::size_t rays_per_sweep() const { return laser_count() * firings_per_sweep(); }
};

/// A spinning multi-beam sensor defined by a beam table (Velodyne, Ouster-style).
struct SpinningLidarSpec {
  std::string name;
  double rotation_hz = 10.0;
  std::size_t firings_per_revolution = 2083;
  double min_range_m = 0.9;
  double max_range_m = 120.0;
  double range_resolution_m = 0.002;
  double beam_divergence_rad = 0.7e-3;
  double start_azimuth_rad = 3.14159265358979323846;  ///< head azimuth at t = 0 (behind)
  std::vector<Beam> beams;
};

class SpinningLidar final : public LidarModel {
 public:
  explicit SpinningLidar(SpinningLidarSpec spec);
  std::string name() const override { return spec_.name; }
  std::size_t laser_count() const override { return spec_.beams.size(); }
  std::size_t firings_per_sweep() const override { return spec_.firings_per_revolution; }
  double sweep_period_s() const override { return 1.0 / spec_.rotation_hz; }
  double min_range_m() const override { return spec_.min_range_m; }
  double max_range_m() const override { return spec_.max_range_m; }
  double range_resolution_m() const override { return spec_.range_resolution_m; }
  double beam_divergence_rad() const override { return spec_.beam_divergence_rad; }
  BeamRay ray(std::size_t laser, std::size_t firing) const override;
  double elevation_rad(std::size_t laser) const override {
    return spec_.beams[laser].elevation_rad;
  }
  /// Head azimuth (rad) at a firing, before the per-laser offset.
  double head_azimuth_rad(std::size_t firing) const;
  const SpinningLidarSpec& spec() const { return spec_; }

 private:
  SpinningLidarSpec spec_;
  std::vector<Vec3> unit_directions_;  // per laser at head azimuth 0 (elevation + offset)
};

/// Read a beam-table YAML file (format: raycast/data/lidars/hdl64e.yaml). Throws DataError
/// naming the file, line and key.
SpinningLidarSpec load_lidar_spec(const fs::path& path);
/// Names of the shipped presets: "hdl64e", "vlp16", "hdl32e", "os128".
std::vector<std::string> lidar_preset_names();
/// A preset by name, or a beam-table file by path. Throws ConfigError listing the presets.
std::unique_ptr<LidarModel> make_lidar(const std::string& name_or_path);

/// Intensity models.
enum class IntensityModel {
  /// I = rho * cos(theta)^k * exp(-alpha * r); retro-reflectors return
  /// I = (retro_gain + (1 - retro_gain) * rho) * exp(-alpha * r), nearly independent of angle.
  kPhysical,
  /// CARLA's: I = exp(-alpha * r), whatever the surface.
  kRangeOnly,
};

/// Every sensor effect, switchable and parameterised. The defaults give a KITTI-like sweep.
struct LidarSimSettings {
  // Range noise and quantisation.
  bool range_noise = true;
  double range_noise_sigma_m = 0.02;  ///< Gaussian sigma (m)
  bool range_quantisation = true;     ///< round to the model's range resolution (2 mm)

  // Intensity, mapped into [0, 1].
  IntensityModel intensity_model = IntensityModel::kPhysical;
  double intensity_cos_exponent = 1.0;         ///< k: Lambertian = 1
  double intensity_attenuation_per_m = 0.004;  ///< alpha (1/m), CARLA's value
  double retro_gain = 0.6;                     ///< floor of a retro-reflector's return, in [0, 1]
  bool intensity_quantisation = true;          ///< 8 bits, as KITTI's reflectance (k / 255)
  /// The receiver's response: the reported value is clamp(gain * I - offset, 0, 1), applied
  /// after detection (the ray drops below see the physical I), so that a weak return that was
  /// detected can read 0, as KITTI's 8-20% zero-reflectance returns do. 1 and 0: I itself.
  double intensity_gain = 1.0;
  double intensity_offset = 0.0;

  // Ray drop. Each kind is switched on by its own setting.
  double drop_random_probability = 0.0;    ///< dropped uniformly at random (CARLA: 0.45)
  bool drop_low_intensity = true;          ///< CARLA's rule, see the next two values
  double drop_low_intensity_limit = 0.05;  ///< l: points at or above it are always kept
  double drop_low_intensity_zero = 0.5;    ///< z: below l, keep with probability (z/l) I + 1 - z
  bool drop_grazing = true;
  double max_incidence_rad = 1.5359;  ///< 88 deg: drop hits at a steeper incidence
  bool drop_beyond_max_range = true;  ///< hits beyond the model's max range return nothing

  // Beam divergence: sub-rays across the footprint; the nearest hit wins (first return).
  int sub_rays = 1;  ///< 1 = off; otherwise 1 centre ray + (sub_rays - 1) on the footprint edge

  // Time and motion.
  bool timestamps = true;         ///< fill PointCloud::time (s since the sweep start)
  bool motion_distortion = true;  ///< trace each ray from the sensor pose at its firing time
  bool deskew = false;            ///< express every point in the sensor frame at the reference time

  // Ground truth channels.
  bool ground_truth = true;  ///< fill label, instance and range_true

  /// 0 = OpenMP's default (OMP_NUM_THREADS, else all cores). The output does not depend on it.
  int threads = 0;
};

/// One simulated sweep.
struct SweepResult {
  PointCloud cloud;  ///< in the sensor frame at the reference time (see LidarSimulator)
  std::vector<std::uint16_t> laser;  ///< ring (laser id) of each point
  double start_time_s = 0.0;         ///< absolute time of the first firing
  double reference_time_s = 0.0;     ///< absolute time the head faces forward (camera trigger)
  SE3 T_world_lidar_reference = SE3::Identity();  ///< sensor pose at reference_time_s
  std::size_t rays = 0;                           ///< primary rays cast (sub-rays not counted)
  std::size_t hits = 0;                           ///< rays that hit something within max range
  std::size_t dropped_random = 0;
  std::size_t dropped_low_intensity = 0;
  std::size_t dropped_grazing = 0;
  std::size_t beyond_range = 0;  ///< hits beyond max range, or misses
};

/// Simulates sweeps of one model in one world, with the vehicle on a trajectory.
class LidarSimulator {
 public:
  /// `world`, `model` and `trajectory` must outlive the simulator.
  LidarSimulator(const World& world, const LidarModel& model, const scenes::Trajectory& trajectory,
                 const SE3& T_vehicle_lidar, LidarSimSettings settings = {});
  /// The same world, model, trajectory and mounting as `base` with other settings, sharing
  /// base's per-ray tables (their 133k directions for an HDL-64E cost more to compute than a
  /// sweep takes to trace). `base` must outlive it.
  LidarSimulator(const LidarSimulator& base, LidarSimSettings settings);

  /// The sweep whose first firing is at `start_time_s`. Rays are traced in packets of 16
  /// consecutive firings of one laser; the ray of lane k in packet (laser l, firings
  /// 16b..16b+15) draws its random numbers from a counter-based SplitMix64 stream keyed by
  /// mix_seed(seed, l, 16b) and k, so the result is byte-identical for any thread count. Without
  /// motion distortion every ray is traced from the reference pose. Points are in the sensor frame
  /// of their firing time (a raw, distorted scan) unless deskew is set, in which case they are in
  /// the sensor frame at the reference time.
  SweepResult simulate(double start_time_s, std::uint64_t seed) const;
  /// The same into `out`, reusing its buffers: for many sweeps in a row this saves the page
  /// faults of fresh allocations, which cost as much as the tracing on some machines.
  void simulate_into(double start_time_s, std::uint64_t seed, SweepResult& out) const;

  const LidarSimSettings& settings() const { return settings_; }
  const LidarModel& model() const { return model_; }

 private:
  struct Tables;  // per-ray directions, origins and times, computed once from the model

  const World& world_;
  const LidarModel& model_;
  const scenes::Trajectory& trajectory_;
  SE3 T_vehicle_lidar_;
  LidarSimSettings settings_;
  std::shared_ptr<const Tables> tables_;
};

}  // namespace calibench::raycast
