// The LiDAR sensor simulation. Rays are traced as rtcIntersect16 packets of 16 consecutive
// firings of one laser with Embree's COHERENT flag: on a 2-core machine that layout beat
// 16 lasers at one azimuth by 1.6x and rtcIntersect1 by about 3x (see raycast/README.md).
//
// Determinism: the packets are fixed (laser l, firings 16b .. 16b + 15); each draws its random
// numbers from Rng(mix_seed(seed, l, 16b)) lane by lane and writes to its rays' own slots;
// points are then gathered in (laser, firing) order. The output is therefore byte-identical
// for any thread count and any schedule. (Seeding one Rng per ray cost more than the noise.)
#include <omp.h>

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/random.hpp"
#include "calibench/raycast/lidar.hpp"
#include "gaussian.hpp"

namespace calibench::raycast {

namespace {

constexpr std::size_t kPacket = 16;

enum Status : std::uint8_t { kPoint, kMiss, kGrazing, kRandom, kLowIntensity };

struct Slot {  // 28 bytes: the time is read back from the model's table
  float x, y, z, intensity;
  float range_true;
  std::uint32_t instance;
  std::uint16_t label;
  std::uint8_t status;
};

struct SurfaceInfo {
  float reflectivity;
  bool retro;
  std::uint16_t label;
  std::uint32_t instance;
};

struct PacketCounts {
  std::uint32_t status[5];
};

}  // namespace

struct LidarSimulator::Tables {
  std::size_t lasers = 0, firings = 0, blocks = 0;
  // Per ray (index laser * firings + firing), in the sensor frame.
  std::vector<float> dx, dy, dz, ox, oy, oz, time;
  bool has_origins = false;  // any beam origin off the sensor centre (else ox.. are all 0)
  double period_s = 0.1;
  double reference_offset_s = 0.05;
  float min_range = 0.0f, max_range = 120.0f, resolution = 0.002f;
  float tan_half_divergence = 0.0f;
  std::vector<SurfaceInfo> surfaces;  // per scene object
};

LidarSimulator::LidarSimulator(const World& world, const LidarModel& model,
                               const scenes::Trajectory& trajectory, const SE3& T_vehicle_lidar,
                               LidarSimSettings settings)
    : world_(world),
      model_(model),
      trajectory_(trajectory),
      T_vehicle_lidar_(T_vehicle_lidar),
      settings_(settings) {
  if (settings_.range_noise_sigma_m < 0.0)
    throw ConfigError("lidar: range_noise_sigma_m must be >= 0");
  if (settings_.drop_random_probability < 0.0 || settings_.drop_random_probability > 1.0)
    throw ConfigError("lidar: drop_random_probability must lie in [0, 1]");
  if (settings_.drop_low_intensity_zero < 0.0 || settings_.drop_low_intensity_zero > 1.0 ||
      settings_.drop_low_intensity_limit <= 0.0)
    throw ConfigError(
        "lidar: need drop_low_intensity_zero in [0, 1] and drop_low_intensity_limit > 0");
  if (settings_.sub_rays < 1 || settings_.sub_rays > 64)
    throw ConfigError("lidar: sub_rays must lie in [1, 64]");
  if (settings_.threads < 0) throw ConfigError("lidar: threads must be >= 0");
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
    t.surfaces.push_back({std::clamp(m.reflectivity, 0.0f, 1.0f), m.retro_reflective,
                          static_cast<std::uint16_t>(info.semantic), info.instance});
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
  result.rays = result.hits = result.dropped_random = result.dropped_low_intensity = 0;
  result.dropped_grazing = result.beyond_range = 0;
  result.start_time_s = start_time_s;
  result.reference_time_s = start_time_s + tb.reference_offset_s;
  result.T_world_lidar_reference = trajectory_.pose_at(result.reference_time_s) * T_vehicle_lidar_;

  // Sensor poses at the start of each packet of firings (times of laser 0) and at the end of
  // the sweep; each ray's pose is linear in time between its packet's two knots.
  struct Knot {
    Eigen::Matrix3f R;
    Eigen::Vector3f t;
  };
  std::vector<Knot> knots(tb.blocks + 1);
  std::vector<float> knot_times(tb.blocks + 1);
  for (std::size_t k = 0; k <= tb.blocks; ++k) {
    knot_times[k] = k < tb.blocks ? tb.time[k * kPacket] : static_cast<float>(tb.period_s);
    const SE3 T = s.motion_distortion
                      ? trajectory_.pose_at(start_time_s + knot_times[k]) * T_vehicle_lidar_
                      : result.T_world_lidar_reference;
    knots[k] = {T.linear().cast<float>(), T.translation().cast<float>()};
  }
  const Eigen::Matrix3f R_ref_T = result.T_world_lidar_reference.linear().transpose().cast<float>();
  const Eigen::Vector3f t_ref = result.T_world_lidar_reference.translation().cast<float>();

  const std::size_t rays = tb.lasers * tb.firings;
  const std::size_t packets = tb.lasers * tb.blocks;
  thread_local std::vector<Slot> slots;
  thread_local std::vector<PacketCounts> counts;
  thread_local std::vector<std::size_t> offsets;
  slots.resize(rays);
  counts.resize(packets);
  offsets.resize(packets + 1);
  Slot* slot_data = slots.data();
  PacketCounts* count_data = counts.data();
  std::size_t* offset_data = offsets.data();

  const RTCScene rtc = world_.rtc_scene();
  const float cos_grazing = static_cast<float>(std::cos(s.max_incidence_rad));
  const float inv_resolution = 1.0f / tb.resolution;
  const float sigma = static_cast<float>(s.range_noise_sigma_m);
  const float alpha = static_cast<float>(s.intensity_attenuation_per_m);
  const float k_exp = static_cast<float>(s.intensity_cos_exponent);
  const float retro_gain = static_cast<float>(s.retro_gain);
  const double low_l = s.drop_low_intensity_limit, low_z = s.drop_low_intensity_zero;
  const float tfar =
      s.drop_beyond_max_range ? tb.max_range : std::numeric_limits<float>::infinity();
  const detail::Ziggurat& gauss = detail::Ziggurat::instance();
  const int threads = s.threads > 0 ? s.threads : omp_get_num_procs();

  auto trace_packet = [&](std::size_t packet) {
    const std::size_t laser = packet / tb.blocks;
    const std::size_t f0 = (packet % tb.blocks) * kPacket;
    const std::size_t n = std::min(kPacket, tb.firings - f0);
    const std::size_t base = laser * tb.firings + f0;
    alignas(64) RTCRayHit16 rh;
    alignas(64) int valid[kPacket];
    alignas(64) float org[3][kPacket], dir[3][kPacket];
    // The packet's rays in the sensor frame (the last ray repeated into unused lanes).
    alignas(64) float lx[kPacket], ly[kPacket], lz[kPacket], lt[kPacket];
    alignas(64) float lox[kPacket], loy[kPacket], loz[kPacket];
    for (std::size_t k = 0; k < kPacket; ++k) {
      const std::size_t i = base + std::min(k, n - 1);
      valid[k] = k < n ? -1 : 0;
      lx[k] = tb.dx[i];
      ly[k] = tb.dy[i];
      lz[k] = tb.dz[i];
      lt[k] = tb.time[i];
    }
    if (tb.has_origins) {
      for (std::size_t k = 0; k < kPacket; ++k) {
        const std::size_t i = base + std::min(k, n - 1);
        lox[k] = tb.ox[i];
        loy[k] = tb.oy[i];
        loz[k] = tb.oz[i];
      }
    } else {
      std::fill(lox, lox + kPacket, 0.0f);
      std::fill(loy, loy + kPacket, 0.0f);
      std::fill(loz, loz + kPacket, 0.0f);
    }
    // Sensor pose per ray, linear between the knots at this packet's start and the next one.
    const std::size_t block = packet % tb.blocks;
    const Knot& a = knots[block];
    const Knot& b = knots[block + 1];
    const float t0 = knot_times[block];
    const float inv_dt = 1.0f / std::max(knot_times[block + 1] - t0, 1e-9f);
    float Ra[9], dR[9];
    for (int c = 0; c < 9; ++c) {
      Ra[c] = a.R(c / 3, c % 3);
      dR[c] = b.R(c / 3, c % 3) - Ra[c];
    }
    const float pa[3] = {a.t.x(), a.t.y(), a.t.z()};
    const float dp[3] = {b.t.x() - pa[0], b.t.y() - pa[1], b.t.z() - pa[2]};
    for (std::size_t k = 0; k < kPacket; ++k) {  // vectorised by the compiler
      const float w = (lt[k] - t0) * inv_dt;
      float R[9];
      for (int c = 0; c < 9; ++c) R[c] = Ra[c] + w * dR[c];
      dir[0][k] = R[0] * lx[k] + R[1] * ly[k] + R[2] * lz[k];
      dir[1][k] = R[3] * lx[k] + R[4] * ly[k] + R[5] * lz[k];
      dir[2][k] = R[6] * lx[k] + R[7] * ly[k] + R[8] * lz[k];
      org[0][k] = pa[0] + w * dp[0] + R[0] * lox[k] + R[1] * loy[k] + R[2] * loz[k];
      org[1][k] = pa[1] + w * dp[1] + R[3] * lox[k] + R[4] * loy[k] + R[5] * loz[k];
      org[2][k] = pa[2] + w * dp[2] + R[6] * lox[k] + R[7] * loy[k] + R[8] * loz[k];
    }
    for (std::size_t k = 0; k < kPacket; ++k) {
      rh.ray.org_x[k] = org[0][k];
      rh.ray.org_y[k] = org[1][k];
      rh.ray.org_z[k] = org[2][k];
      rh.ray.dir_x[k] = dir[0][k];
      rh.ray.dir_y[k] = dir[1][k];
      rh.ray.dir_z[k] = dir[2][k];
      rh.ray.tnear[k] = tb.min_range;
      rh.ray.tfar[k] = tfar;
      rh.ray.time[k] = 0.0f;
      rh.ray.mask[k] = 0xFFFFFFFFu;
      rh.ray.id[k] = static_cast<unsigned>(k);
      rh.ray.flags[k] = 0;
      rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    }
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    rtcIntersect16(valid, rtc, &context, &rh);

    // Beam divergence: sub-rays on the edge of the footprint; the nearest hit is the return.
    for (int sub = 1; sub < s.sub_rays; ++sub) {
      alignas(64) RTCRayHit16 sr;
      const float angle =
          6.28318530718f * static_cast<float>(sub - 1) / static_cast<float>(s.sub_rays - 1);
      const float ca = std::cos(angle) * tb.tan_half_divergence;
      const float sa = std::sin(angle) * tb.tan_half_divergence;
      for (std::size_t k = 0; k < kPacket; ++k) {
        const Eigen::Vector3f d(dir[0][k], dir[1][k], dir[2][k]);
        const Eigen::Vector3f helper =
            std::abs(d.z()) < 0.9f ? Eigen::Vector3f::UnitZ() : Eigen::Vector3f::UnitX();
        const Eigen::Vector3f e1 = d.cross(helper).normalized();
        const Eigen::Vector3f e2 = d.cross(e1);
        const Eigen::Vector3f ds = (d + ca * e1 + sa * e2).normalized();
        sr.ray.org_x[k] = org[0][k];
        sr.ray.org_y[k] = org[1][k];
        sr.ray.org_z[k] = org[2][k];
        sr.ray.dir_x[k] = ds.x();
        sr.ray.dir_y[k] = ds.y();
        sr.ray.dir_z[k] = ds.z();
        sr.ray.tnear[k] = tb.min_range;
        sr.ray.tfar[k] = tfar;
        sr.ray.time[k] = 0.0f;
        sr.ray.mask[k] = 0xFFFFFFFFu;
        sr.ray.id[k] = static_cast<unsigned>(k);
        sr.ray.flags[k] = 0;
        sr.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
        sr.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect16(valid, rtc, &context, &sr);
      for (std::size_t k = 0; k < n; ++k) {
        if (sr.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) continue;
        if (rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID && sr.ray.tfar[k] >= rh.ray.tfar[k])
          continue;
        // The range is the sub-ray's, measured along the central beam direction.
        rh.ray.tfar[k] = sr.ray.tfar[k];
        rh.hit.geomID[k] = sr.hit.geomID[k];
        rh.hit.primID[k] = sr.hit.primID[k];
        rh.hit.Ng_x[k] = sr.hit.Ng_x[k];
        rh.hit.Ng_y[k] = sr.hit.Ng_y[k];
        rh.hit.Ng_z[k] = sr.hit.Ng_z[k];
      }
    }

    // Incidence and intensity for all 16 lanes at once (branch-free, so it vectorises).
    alignas(64) float refl[kPacket], retro[kPacket], cos_t[kPacket], inten[kPacket];
    for (std::size_t k = 0; k < kPacket; ++k) {
      const bool hit = rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
      const SurfaceInfo& surface = tb.surfaces[hit ? rh.hit.geomID[k] : 0];
      refl[k] = surface.reflectivity;
      retro[k] = surface.retro ? 1.0f : 0.0f;
    }
    for (std::size_t k = 0; k < kPacket; ++k) {
      const float ngx = rh.hit.Ng_x[k], ngy = rh.hit.Ng_y[k], ngz = rh.hit.Ng_z[k];
      const float ng2 = ngx * ngx + ngy * ngy + ngz * ngz;
      const float dot = ngx * dir[0][k] + ngy * dir[1][k] + ngz * dir[2][k];
      const float c = std::abs(dot) / std::sqrt(ng2 > 0.0f ? ng2 : 1.0f);
      cos_t[k] = ng2 > 0.0f ? c : 1.0f;
      // exp(-alpha r) for alpha r <= ~0.5 by a degree-5 Taylor polynomial (error < 3e-5,
      // far below the 1/255 intensity step), since libm's expf does not vectorise.
      const float x = std::min(alpha * rh.ray.tfar[k], 0.5f);
      const float attenuation =
          1.0f - x * (1.0f - x * (0.5f - x * (1.0f / 6 - x * (1.0f / 24 - x * (1.0f / 120)))));
      inten[k] = attenuation;
    }
    if (s.intensity_model == IntensityModel::kPhysical) {
      const bool lambert = k_exp == 1.0f;
      for (std::size_t k = 0; k < kPacket; ++k) {
        const float shading = lambert ? cos_t[k] : std::pow(cos_t[k], k_exp);
        const float diffuse = refl[k] * shading;
        const float retro_return = retro_gain + (1.0f - retro_gain) * refl[k];
        inten[k] *= retro[k] > 0.0f ? retro_return : diffuse;
      }
    }
    for (std::size_t k = 0; k < kPacket; ++k) {
      float v = std::clamp(inten[k], 0.0f, 1.0f);
      // Round half up by truncation (v >= 0): std::nearbyint and std::floor are library calls
      // without SSE4.1 and cost more than the rest of the sensor model.
      if (s.intensity_quantisation)
        v = static_cast<float>(static_cast<int>(v * 255.0f + 0.5f)) * (1.0f / 255.0f);
      inten[k] = v;
    }

    PacketCounts pc{};
    // One random stream per packet (laser, first firing); lanes draw in order.
    Rng rng(mix_seed(seed, laser, f0));
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t i = base + k;
      Slot& out = slot_data[i];
      if (rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) {
        out.status = kMiss;
        ++pc.status[kMiss];
        continue;
      }
      const float r_true = rh.ray.tfar[k];
      const SurfaceInfo& surface = tb.surfaces[rh.hit.geomID[k]];
      if (s.drop_grazing && cos_t[k] < cos_grazing) {
        out.status = kGrazing;
        ++pc.status[kGrazing];
        continue;
      }
      const float intensity = inten[k];

      // Draw order is fixed: noise, random drop, low-intensity drop.
      const float noise = s.range_noise ? sigma * static_cast<float>(gauss(rng)) : 0.0f;
      if (s.drop_random_probability > 0.0 && rng.uniform() < s.drop_random_probability) {
        out.status = kRandom;
        ++pc.status[kRandom];
        continue;
      }
      if (s.drop_low_intensity && intensity < low_l) {
        const double keep = (low_z / low_l) * intensity + (1.0 - low_z);
        if (rng.uniform() >= keep) {
          out.status = kLowIntensity;
          ++pc.status[kLowIntensity];
          continue;
        }
      }
      float range = r_true + noise;
      if (s.range_quantisation && range > 0.0f)
        range = static_cast<float>(static_cast<std::int32_t>(range * inv_resolution + 0.5f)) *
                tb.resolution;
      if (s.deskew) {
        const Eigen::Vector3f pw(org[0][k] + dir[0][k] * range, org[1][k] + dir[1][k] * range,
                                 org[2][k] + dir[2][k] * range);
        const Eigen::Vector3f p = R_ref_T * (pw - t_ref);
        out.x = p.x();
        out.y = p.y();
        out.z = p.z();
      } else {
        out.x = lox[k] + lx[k] * range;
        out.y = loy[k] + ly[k] * range;
        out.z = loz[k] + lz[k] * range;
      }
      out.intensity = intensity;
      out.range_true = r_true;
      out.instance = surface.instance;
      out.label = surface.label;
      out.status = kPoint;
      ++pc.status[kPoint];
    }
    count_data[packet] = pc;
  };

  PointCloud& cloud = result.cloud;
  std::size_t total = 0;
#pragma omp parallel num_threads(threads)
  {
    const TracingThreadScope ftz;
#pragma omp for schedule(dynamic, 8)
    for (std::size_t p = 0; p < packets; ++p) trace_packet(p);
#pragma omp single
    {
      offset_data[0] = 0;
      for (std::size_t p = 0; p < packets; ++p) {
        const PacketCounts& c = count_data[p];
        offset_data[p + 1] = offset_data[p] + c.status[kPoint];
        result.beyond_range += c.status[kMiss];
        result.dropped_grazing += c.status[kGrazing];
        result.dropped_random += c.status[kRandom];
        result.dropped_low_intensity += c.status[kLowIntensity];
      }
      total = offset_data[packets];
      cloud.points.resize(total);
      result.laser.resize(total);
      cloud.time.resize(s.timestamps ? total : 0);
      cloud.label.resize(s.ground_truth ? total : 0);
      cloud.instance.resize(s.ground_truth ? total : 0);
      cloud.range_true.resize(s.ground_truth ? total : 0);
    }
#pragma omp for schedule(static)
    for (std::size_t p = 0; p < packets; ++p) {
      const std::size_t laser = p / tb.blocks;
      const std::size_t f0 = (p % tb.blocks) * kPacket;
      const std::size_t n = std::min(kPacket, tb.firings - f0);
      std::size_t o = offset_data[p];
      for (std::size_t k = 0; k < n; ++k) {
        const Slot& in = slot_data[laser * tb.firings + f0 + k];
        if (in.status != kPoint) continue;
        cloud.points[o] = {in.x, in.y, in.z, in.intensity};
        result.laser[o] = static_cast<std::uint16_t>(laser);
        if (s.timestamps) cloud.time[o] = tb.time[laser * tb.firings + f0 + k];
        if (s.ground_truth) {
          cloud.label[o] = in.label;
          cloud.instance[o] = in.instance;
          cloud.range_true[o] = in.range_true;
        }
        ++o;
      }
    }
  }
  result.rays = rays;
  result.hits = rays - result.beyond_range;
}

}  // namespace calibench::raycast
