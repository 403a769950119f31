// The LiDAR sensor simulation. Rays are set up as packets of 16 consecutive firings of one
// laser, and four such packets (64 consecutive firings) are traced together as one coherent
// stream, rtcIntersectNM over native-width packets (8 x 8 lanes with AVX2, 4 x 16 with
// AVX-512), written in place by setup_lanes / write_native: Embree then traverses the 64 rays
// together. On the AVX2 host of the eighth session that cut Embree's instructions per ray by
// 17% and the simulator's time per sweep by about 10% against the same packets traced one by
// one (CALIBENCH_PACKETS=1 selects that: raycast::use_streams; the same bytes, tested). On the
// AVX-512 host of the earlier sessions 16 azimuths of one laser beat 16 lasers at one azimuth
// by 1.6x and rtcIntersect1 by about 3x. raycast/README.md has the figures.
//
// Determinism: the packets are fixed (laser l, firings 16b .. 16b + 15); lane k of a packet
// draws its random numbers from SplitMix64(key + 2k phi) (and + (2k + 1) phi for the random
// drop), key = mix_seed(seed, l, 16b): counter-based, so no lane depends on another's draws.
// Work items of 32 packets are traced into a small per-thread buffer and copied to their
// place in (laser, firing) order as soon as the point counts before them are known (else they
// wait in a staging buffer). The output is therefore byte-identical for any thread count and
// any schedule (tested with 1, 2 and 3 threads).
//
// Speed: the per-lane work is written as branch-free loops over the 16 lanes, compiled with
// -fno-math-errno -fno-trapping-math (raycast/CMakeLists.txt) so that they vectorise. Removed
// on the way (see raycast/README.md): a per-ray slot array and a per-ray gather into the
// output, an xoshiro stream per packet drawn lane by lane with branches, and the product
// with a pose that does not change over the packet. An OpenMP `ordered` hand-over cost more in
// futex waits than it saved. Where the CPU has AVX2, setup_lanes and finish_lanes run their
// x86-64-v3 clones and the random draws and the compaction run as hand-written AVX2
// (draw_lanes_avx2, compact_lanes_avx2), bit-identical to the scalar loops (CALIBENCH_NO_AVX2=1
// selects those; tested): 227 -> 123 instructions per ray outside Embree (callgrind, seventh
// session).
//
// The parts, each included by this file only: lidar_sweep_state.hpp (sizes, tables, knots,
// settings, output and staging buffers), lidar_draws.hpp (the random draws, scalar and AVX2),
// lidar_compaction.hpp (AVX2 left-packing of points), lidar_packets.hpp (a packet from rays to
// points, and the group tracers). This file: the simulator's tables and the sweep itself, an
// OpenMP team that makes the trajectory knots, marks the moving blocks and traces the work
// items, handing each to its place in order.
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>

#include <fmt/format.h>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/random.hpp"
#include "calibench/core/simd.hpp"
#include "calibench/raycast/lidar.hpp"
#include "gaussian.hpp"
#include "lidar_packets.hpp"

namespace calibench::raycast {

struct LidarSimulator::Tables : SweepTables {};

namespace {
void validate(const LidarSimSettings& s) {
  if (s.range_noise_sigma_m < 0.0) throw ConfigError("lidar: range_noise_sigma_m must be >= 0");
  if (!(s.intensity_gain > 0.0 && s.intensity_gain <= 100.0) ||
      !(s.intensity_offset >= 0.0 && s.intensity_offset < 1.0))
    throw ConfigError("lidar: need intensity_gain in (0, 100] and intensity_offset in [0, 1)");
  if (s.drop_random_probability < 0.0 || s.drop_random_probability > 1.0)
    throw ConfigError("lidar: drop_random_probability must lie in [0, 1]");
  if (s.drop_low_intensity_zero < 0.0 || s.drop_low_intensity_zero > 1.0 ||
      s.drop_low_intensity_limit <= 0.0)
    throw ConfigError(
        "lidar: need drop_low_intensity_zero in [0, 1] and drop_low_intensity_limit > 0");
  if (s.sub_rays < 1 || s.sub_rays > 64) throw ConfigError("lidar: sub_rays must lie in [1, 64]");
  if (s.threads < 0) throw ConfigError("lidar: threads must be >= 0");
}

/// What every packet of one sweep shares: tables, settings, knots, Embree scene, per-laser
/// keys, the sensor model's constants and the deskew pose (set once per sweep, before the
/// OpenMP team).
PacketContext packet_context(const SweepTables& tb, const LidarSimSettings& s, const World& world,
                             const Knot* knots, const std::uint64_t* laser_keys,
                             const SE3& T_world_lidar_reference) {
  PacketContext ctx;
  ctx.tb = &tb;
  ctx.s = &s;
  ctx.knots = knots;
  ctx.rtc = world.rtc_scene();
  ctx.packet_width = world.packet_width();
  ctx.avx2 = use_avx2();
  ctx.streams = use_streams();  // else packet by packet (CALIBENCH_PACKETS=1), to compare
  ctx.laser_key = laser_keys;
  ctx.inv_resolution = 1.0f / tb.resolution;
  ctx.draws = draw_settings(s);
  ctx.alpha = static_cast<float>(s.intensity_attenuation_per_m);
  ctx.k_exp = static_cast<float>(s.intensity_cos_exponent);
  ctx.retro_gain = static_cast<float>(s.retro_gain);
  ctx.response = s.intensity_gain != 1.0 || s.intensity_offset != 0.0;
  ctx.gain = static_cast<float>(s.intensity_gain);
  ctx.offset = static_cast<float>(s.intensity_offset);
  ctx.tfar = s.drop_beyond_max_range ? tb.max_range : std::numeric_limits<float>::infinity();
  const Eigen::Matrix3f R_ref_T = T_world_lidar_reference.linear().transpose().cast<float>();
  const Eigen::Vector3f t_ref = T_world_lidar_reference.translation().cast<float>();
  for (int c = 0; c < 9; ++c) ctx.R_ref_T[c] = R_ref_T(c / 3, c % 3);
  for (int c = 0; c < 3; ++c) ctx.t_ref[c] = t_ref(c);
  return ctx;
}

/// Sizes the sweep's point channels for `n` points (the channels that are off stay empty).
void resize_channels(SweepResult& result, std::size_t n, const LidarSimSettings& s) {
  PointCloud& cloud = result.cloud;
  cloud.points.resize(n);
  result.laser.resize(n);
  cloud.time.resize(s.timestamps ? n : 0);
  cloud.label.resize(s.ground_truth ? n : 0);
  cloud.instance.resize(s.ground_truth ? n : 0);
  cloud.range_true.resize(s.ground_truth ? n : 0);
}

/// Where the points go: the sweep's channels, sized by resize_channels (null where one is off).
Output channels(SweepResult& result, const LidarSimSettings& s) {
  PointCloud& cloud = result.cloud;
  return {cloud.points.data(),
          result.laser.data(),
          s.timestamps ? cloud.time.data() : nullptr,
          s.ground_truth ? cloud.label.data() : nullptr,
          s.ground_truth ? cloud.instance.data() : nullptr,
          s.ground_truth ? cloud.range_true.data() : nullptr};
}

/// The knot of sensor pose T at `time` since the sweep start (rotation row by row).
Knot knot_of(float time, const SE3& T) {
  Knot knot{};
  knot.time = time;
  for (int c = 0; c < 9; ++c) knot.R[c] = static_cast<float>(T.linear()(c / 3, c % 3));
  for (int c = 0; c < 3; ++c) knot.p[c] = static_cast<float>(T.translation()(c));
  return knot;
}

/// A work item's state: traced (its points are in a buffer), placed (its offset is known).
constexpr std::uint8_t kTraced = 1, kPlaced = 2;

/// Fresh states of `tasks` work items: the first one placed (at offset 0), none traced.
std::unique_ptr<std::atomic<std::uint8_t>[]> fresh_task_states(std::size_t tasks) {
  std::unique_ptr<std::atomic<std::uint8_t>[]> state(new std::atomic<std::uint8_t>[tasks]);
  for (std::size_t t = 0; t < tasks; ++t) state[t].store(0, std::memory_order_relaxed);
  state[0].store(kPlaced, std::memory_order_relaxed);
  return state;
}

/// A sweep's counters from the rays that returned no point, by reason.
void set_counts(SweepResult& result, std::size_t rays, std::size_t miss, std::size_t grazing,
                std::size_t random, std::size_t low) {
  result.beyond_range = miss;
  result.dropped_grazing = grazing;
  result.dropped_random = random;
  result.dropped_low_intensity = low;
  result.rays = rays;
  result.hits = rays - result.beyond_range;
}

/// Whether knot k's pose differs from the next knot's (else the packet's pose is constant).
bool knot_moving(const Knot& k, const Knot& next) {
  bool moving = false;
  for (int c = 0; c < 9; ++c) moving |= k.R[c] != next.R[c];
  for (int c = 0; c < 3; ++c) moving |= k.p[c] != next.p[c];
  return moving;
}
}  // namespace

LidarSimulator::LidarSimulator(const LidarSimulator& base, LidarSimSettings settings)
    : world_(base.world_),
      model_(base.model_),
      trajectory_(base.trajectory_),
      T_vehicle_lidar_(base.T_vehicle_lidar_),
      settings_(settings),
      tables_(base.tables_) {
  validate(settings_);
}

LidarSimulator::LidarSimulator(const World& world, const LidarModel& model,
                               const scenes::Trajectory& trajectory, const SE3& T_vehicle_lidar,
                               LidarSimSettings settings)
    : world_(world),
      model_(model),
      trajectory_(trajectory),
      T_vehicle_lidar_(T_vehicle_lidar),
      settings_(settings) {
  validate(settings_);
  auto tables = std::make_shared<Tables>();
  Tables& t = *tables;
  t.lasers = model.laser_count();
  t.firings = model.firings_per_sweep();
  t.blocks = (t.firings + kPacket - 1) / kPacket;
  const std::size_t n = t.lasers * t.firings;
  for (auto* v : {&t.dx, &t.dy, &t.dz, &t.ox, &t.oy, &t.oz, &t.time}) v->resize(n);
  for (std::size_t l = 0; l < t.lasers; ++l)
    for (std::size_t f = 0; f < t.firings; ++f) {
      const BeamRay r = model.ray(l, f);
      const std::size_t i = l * t.firings + f;
      t.dx[i] = static_cast<float>(r.direction.x());
      t.dy[i] = static_cast<float>(r.direction.y());
      t.dz[i] = static_cast<float>(r.direction.z());
      t.ox[i] = static_cast<float>(r.origin.x());
      t.oy[i] = static_cast<float>(r.origin.y());
      t.oz[i] = static_cast<float>(r.origin.z());
      t.time[i] = static_cast<float>(r.time_s);
      t.has_origins = t.has_origins || r.origin.squaredNorm() > 0.0;
    }
  t.period_s = model.sweep_period_s();
  // The reference time is when the head faces forward (the camera trigger in KITTI).
  if (const auto* spinning = dynamic_cast<const SpinningLidar*>(&model)) {
    const double two_pi = 2.0 * 3.14159265358979323846;
    double a = std::fmod(spinning->spec().start_azimuth_rad, two_pi);
    if (a < 0.0) a += two_pi;
    t.reference_offset_s = a / two_pi * t.period_s;
  } else {
    t.reference_offset_s = 0.5 * t.period_s;
  }
  t.min_range = static_cast<float>(model.min_range_m());
  t.max_range = static_cast<float>(model.max_range_m());
  t.resolution = static_cast<float>(model.range_resolution_m());
  t.tan_half_divergence = static_cast<float>(std::tan(0.5 * model.beam_divergence_rad()));
  const scenes::Scene& scene = world.scene();
  for (std::size_t o = 0; o < world.object_count(); ++o) {
    const ObjectInfo& info = world.object(static_cast<std::uint32_t>(o));
    const scenes::Material& m = scene.materials[static_cast<std::size_t>(info.material)];
    t.surface_reflectivity.push_back(std::clamp(m.reflectivity, 0.0f, 1.0f));
    t.surface_retro.push_back(m.retro_reflective ? 1.0f : 0.0f);
    t.surface_label.push_back(static_cast<std::uint16_t>(info.semantic));
    t.surface_instance.push_back(info.instance);
  }
  if (t.surface_reflectivity.empty()) {  // an empty scene: misses still read entry 0
    t.surface_reflectivity.push_back(0.0f);
    t.surface_retro.push_back(0.0f);
    t.surface_label.push_back(0);
    t.surface_instance.push_back(0);
  }
  tables_ = std::move(tables);
}

SweepResult LidarSimulator::simulate(double start_time_s, std::uint64_t seed) const {
  SweepResult result;
  simulate_into(start_time_s, seed, result);
  return result;
}

void LidarSimulator::simulate_into(double start_time_s, std::uint64_t seed,
                                   SweepResult& result) const {
  const Tables& tb = *tables_;
  const LidarSimSettings& s = settings_;
  set_counts(result, 0, 0, 0, 0, 0);
  result.start_time_s = start_time_s;
  result.reference_time_s = start_time_s + tb.reference_offset_s;
  result.T_world_lidar_reference = trajectory_.pose_at(result.reference_time_s) * T_vehicle_lidar_;

  // Sensor poses at the start of each packet of firings (times of laser 0) and at the end of
  // the sweep; each ray's pose is linear in time between its packet's two knots. Where the
  // knots of a packet are equal (no motion distortion, or the vehicle stands still) the pose is
  // applied as a constant.
  // They are computed by the tracing threads (the trajectory's poses cost about 1% of a sweep,
  // and a thread that waits spins on its core), before the packets.
  std::vector<Knot> knots(tb.blocks + 1);
  const auto make_knot = [&](std::size_t k) {
    const float time = k < tb.blocks ? tb.time[k * kPacket] : static_cast<float>(tb.period_s);
    knots[k] = knot_of(time, s.motion_distortion
                                 ? trajectory_.pose_at(start_time_s + time) * T_vehicle_lidar_
                                 : result.T_world_lidar_reference);
  };
  std::vector<std::uint64_t> laser_keys(tb.lasers);
  for (std::size_t l = 0; l < tb.lasers; ++l) laser_keys[l] = laser_key(seed, l);
  const PacketContext ctx = packet_context(tb, s, world_, knots.data(), laser_keys.data(),
                                           result.T_world_lidar_reference);
  const GroupFn trace_group = group_tracer(ctx.packet_width);

  // Work items: runs of up to kTaskPackets packets of one laser, in (laser, firing) order.
  // Each is traced into the staging buffer, compacted within its own range of ray indices.
  // An item's place in the output is the sum of the point counts of the items before it:
  // once an item is traced and its place is known, its run is copied there and the next
  // item's place follows. Whichever of the two events comes second does the copy (an atomic
  // flag per item decides), so no thread ever waits, the run is usually copied while it is
  // still in the cache, and the points land in (laser, firing) order whatever the thread
  // count or schedule.
  const std::size_t tasks_per_laser = (tb.blocks + kTaskPackets - 1) / kTaskPackets;
  const std::size_t tasks = tb.lasers * tasks_per_laser;
  const std::size_t rays = tb.lasers * tb.firings;
  thread_local Staging staging;  // of the calling thread, shared by its OpenMP team
  thread_local std::vector<std::size_t> task_points, task_offsets;
  staging.reserve(rays);
  task_points.resize(tasks);
  task_offsets.resize(tasks);
  const std::unique_ptr<std::atomic<std::uint8_t>[]> task_state = fresh_task_states(tasks);
  task_offsets[0] = 0;

  // Sized for every ray to return and cut to the real count at the end (the buffers are
  // reused from sweep to sweep, so this initialises only the margin).
  resize_channels(result, rays, s);
  const Output output = channels(result, s);
  const Staging& stage = staging;
  std::size_t* points_of = task_points.data();
  std::size_t* offset_of = task_offsets.data();
  auto first_ray = [&](std::size_t task) {
    return (task / tasks_per_laser) * tb.firings +
           (task % tasks_per_laser) * kTaskPackets * kPacket;
  };
  // Copies item `task` (traced, place known) from `source` at `from`, then every later item
  // that is ready in turn, from the staging buffer.
  auto place_from = [&](std::size_t task, const Staging& source, std::size_t from) {
    source.copy_to(output, from, points_of[task], offset_of[task],
                   static_cast<std::uint16_t>(task / tasks_per_laser));
    for (;;) {
      if (task + 1 == tasks) return;
      offset_of[task + 1] = offset_of[task] + points_of[task];
      ++task;
      if (!(task_state[task].fetch_or(kPlaced, std::memory_order_acq_rel) & kTraced)) return;
      stage.copy_to(output, first_ray(task), points_of[task], offset_of[task],
                    static_cast<std::uint16_t>(task / tasks_per_laser));
    }
  };

  std::size_t miss = 0, grazing = 0, random = 0, low = 0;
#if defined(__SANITIZE_THREAD__)
  // ThreadSanitizer cannot see the barriers of GCC's (uninstrumented) OpenMP runtime between
  // this team's loops and would report every hand-over as a race: one thread under TSan.
  const int threads = 1;
#else
  const int threads = s.threads > 0 ? s.threads : omp_get_max_threads();
#endif
  Staging& trace_stage = staging;
#pragma omp parallel num_threads(threads) reduction(+ : miss, grazing, random, low)
  {
    const TracingThreadScope ftz;
    PacketCounts counts{};
    // Each item is traced into this thread's small buffer (in L1/L2). If its place is known by
    // then (the usual case) it goes straight to the output; if not, it waits in the staging
    // buffer for whoever learns its place.
    thread_local Staging local;
    local.reserve(kTaskPackets * kPacket + kPacket);  // + room for the AVX2 compaction
    const auto blocks = static_cast<std::ptrdiff_t>(tb.blocks);
#pragma omp for schedule(static)
    for (std::ptrdiff_t k = 0; k <= blocks; ++k) make_knot(static_cast<std::size_t>(k));
#pragma omp for schedule(static)
    for (std::ptrdiff_t k = 0; k < blocks; ++k) {
      const auto i = static_cast<std::size_t>(k);
      knots[i].moving = knot_moving(knots[i], knots[i + 1]);
    }
#pragma omp for schedule(dynamic, 1)
    for (std::size_t task = 0; task < tasks; ++task) {
      const std::size_t laser = task / tasks_per_laser;
      const std::size_t b0 = (task % tasks_per_laser) * kTaskPackets;
      const std::size_t b1 = std::min(b0 + kTaskPackets, tb.blocks);
      std::size_t o = 0;
      for (std::size_t b = b0; b < b1; b += kGroup)
        trace_group(ctx, laser, b, std::min(kGroup, b1 - b), local, o, counts);
      points_of[task] = o;
      if (task_state[task].load(std::memory_order_acquire) & kPlaced) {
        place_from(task, local, 0);  // no one else places it: its kTraced is not set
        continue;
      }
      local.copy_within(trace_stage, 0, o, first_ray(task));
      if (task_state[task].fetch_or(kTraced, std::memory_order_acq_rel) & kPlaced)
        place_from(task, local, 0);
    }
    miss += counts.status[kMiss];
    grazing += counts.status[kGrazing];
    random += counts.status[kRandom];
    low += counts.status[kLowIntensity];
  }
  resize_channels(result, offset_of[tasks - 1] + points_of[tasks - 1], s);
  set_counts(result, rays, miss, grazing, random, low);
}

}  // namespace calibench::raycast
