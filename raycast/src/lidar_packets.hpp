// Part of the LiDAR simulator (lidar_sim.cpp, its only includer): one packet of rays from the sweep
// tables to points: its world-frame rays at each ray's own time, Embree's native-width stream, the
// hits' sensor model, and the group tracers. Everything here has internal linkage, as it had in the
// one file, so the compiler sees and inlines the same code; the split is for the reader.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "calibench/core/simd.hpp"
#include "calibench/raycast/world.hpp"
#include "lidar_compaction.hpp"
#include "lidar_draws.hpp"
#include "lidar_keys.hpp"
#include "lidar_sweep_state.hpp"

namespace calibench::raycast {
namespace {

/// A packet's rays: in the sensor frame (l*: pointers into the sweep tables for a whole packet,
/// else into `own`, with the last ray repeated into the lanes past n) and in the world frame
/// at each ray's own time (org, dir), and which lanes are real.
struct PacketLanes {
  const float *lx, *ly, *lz, *lt, *lox, *loy, *loz;
  alignas(64) float own[7][kPacket];
  alignas(64) float org[3][kPacket], dir[3][kPacket];
  alignas(64) int valid[kPacket];
  std::size_t laser = 0, f0 = 0, n = 0;
};

/// The beam origins of a sensor whose beams all start at its centre.
alignas(64) constexpr float kZeroOrigins[kPacket] = {};

/// What each lane of a packet hit (geom RTC_INVALID_GEOMETRY_ID: nothing), as Embree left it.
struct PacketHits {
  alignas(64) float tfar[kPacket], ngx[kPacket], ngy[kPacket], ngz[kPacket];
  alignas(64) std::uint32_t geom[kPacket];
};

/// The world-frame rays of a packet: the sensor pose linear in time between knots a and b (b
/// null: the pose is a's throughout), applied to the sensor-frame rays. The restrict
/// qualifiers tell the compiler that the outputs overlap no input, so that the loops vectorise.
__attribute__((always_inline)) inline void pose_lanes(
    const Knot& a, const Knot* b, bool origins, const float* __restrict lx,
    const float* __restrict ly, const float* __restrict lz, const float* __restrict lt,
    const float* __restrict lox, const float* __restrict loy, const float* __restrict loz,
    float* __restrict ox, float* __restrict oy, float* __restrict oz, float* __restrict dx,
    float* __restrict dy, float* __restrict dz) {
  if (b == nullptr) {
    const float* R = a.R;
    for (std::size_t k = 0; k < kPacket; ++k) {
      dx[k] = R[0] * lx[k] + R[1] * ly[k] + R[2] * lz[k];
      dy[k] = R[3] * lx[k] + R[4] * ly[k] + R[5] * lz[k];
      dz[k] = R[6] * lx[k] + R[7] * ly[k] + R[8] * lz[k];
      ox[k] = a.p[0] + R[0] * lox[k] + R[1] * loy[k] + R[2] * loz[k];
      oy[k] = a.p[1] + R[3] * lox[k] + R[4] * loy[k] + R[5] * loz[k];
      oz[k] = a.p[2] + R[6] * lox[k] + R[7] * loy[k] + R[8] * loz[k];
    }
    return;
  }
  const float t0 = a.time;
  const float inv_dt = 1.0f / std::max(b->time - t0, 1e-9f);
  float dR[9];
  for (int i = 0; i < 9; ++i) dR[i] = b->R[i] - a.R[i];
  const float dp[3] = {b->p[0] - a.p[0], b->p[1] - a.p[1], b->p[2] - a.p[2]};
  for (std::size_t k = 0; k < kPacket; ++k) {
    const float w = (lt[k] - t0) * inv_dt;
    float R[9];
    for (int i = 0; i < 9; ++i) R[i] = a.R[i] + w * dR[i];
    dx[k] = R[0] * lx[k] + R[1] * ly[k] + R[2] * lz[k];
    dy[k] = R[3] * lx[k] + R[4] * ly[k] + R[5] * lz[k];
    dz[k] = R[6] * lx[k] + R[7] * ly[k] + R[8] * lz[k];
  }
  if (!origins) {  // every beam starts at the sensor centre: the products with 0 drop out
    for (std::size_t k = 0; k < kPacket; ++k) {
      const float w = (lt[k] - t0) * inv_dt;
      ox[k] = a.p[0] + w * dp[0];
      oy[k] = a.p[1] + w * dp[1];
      oz[k] = a.p[2] + w * dp[2];
    }
    return;
  }
  for (std::size_t k = 0; k < kPacket; ++k) {
    const float w = (lt[k] - t0) * inv_dt;
    float R[9];
    for (int i = 0; i < 9; ++i) R[i] = a.R[i] + w * dR[i];
    ox[k] = a.p[0] + w * dp[0] + R[0] * lox[k] + R[1] * loy[k] + R[2] * loz[k];
    oy[k] = a.p[1] + w * dp[1] + R[3] * lox[k] + R[4] * loy[k] + R[5] * loz[k];
    oz[k] = a.p[2] + w * dp[2] + R[6] * lox[k] + R[7] * loy[k] + R[8] * loz[k];
  }
}

/// Sets packet (laser, block) up: its rays from the tables, posed along the trajectory.
CALIBENCH_CLONES
void setup_lanes(const PacketContext& c, std::size_t laser, std::size_t block, PacketLanes& L) {
  const SweepTables& tb = *c.tb;
  const std::size_t f0 = block * kPacket;
  const std::size_t n = std::min(kPacket, tb.firings - f0);
  const std::size_t base = laser * tb.firings + f0;
  L.laser = laser;
  L.f0 = f0;
  L.n = n;
  if (n == kPacket) {
    L.lx = &tb.dx[base];
    L.ly = &tb.dy[base];
    L.lz = &tb.dz[base];
    L.lt = &tb.time[base];
    L.lox = tb.has_origins ? &tb.ox[base] : kZeroOrigins;
    L.loy = tb.has_origins ? &tb.oy[base] : kZeroOrigins;
    L.loz = tb.has_origins ? &tb.oz[base] : kZeroOrigins;
  } else {
    const std::vector<float>* columns[7] = {&tb.dx, &tb.dy, &tb.dz, &tb.time,
                                            &tb.ox, &tb.oy, &tb.oz};
    for (int col = 0; col < 7; ++col)
      for (std::size_t k = 0; k < kPacket; ++k)
        L.own[col][k] = (*columns[col])[base + std::min(k, n - 1)];
    L.lx = L.own[0];
    L.ly = L.own[1];
    L.lz = L.own[2];
    L.lt = L.own[3];
    L.lox = L.own[4];
    L.loy = L.own[5];
    L.loz = L.own[6];
  }
  if (n == kPacket)
    std::fill_n(L.valid, kPacket, -1);
  else
    for (std::size_t k = 0; k < kPacket; ++k) L.valid[k] = k < n ? -1 : 0;
  // Sensor pose per ray, linear between the knots at this packet's start and the next one;
  // constant where the two are equal.
  const Knot& a = c.knots[block];
  pose_lanes(a, a.moving ? &c.knots[block + 1] : nullptr, tb.has_origins, L.lx, L.ly, L.lz, L.lt,
             L.lox, L.loy, L.loz, L.org[0], L.org[1], L.org[2], L.dir[0], L.dir[1], L.dir[2]);
}

/// Writes packet L's 16 rays into 16 / K native packets of K lanes each. A lane past the
/// packet's end gets an empty segment (tfar below tnear), which Embree skips even where it
/// takes no lane mask (rtcIntersectNM).
template <int K, class RayHitK>
inline void write_native(const PacketLanes& L, float tnear, float tfar, RayHitK* parts) {
  const float none = -std::numeric_limits<float>::infinity();
  for (std::size_t h = 0; h < kPacket / K; ++h) {
    RayHitK& r = parts[h];
    for (std::size_t j = 0; j < K; ++j) {
      const std::size_t k = h * K + j;
      set_rayhit_lane(r, static_cast<int>(j), L.org[0][k], L.org[1][k], L.org[2][k], L.dir[0][k],
                      L.dir[1][k], L.dir[2][k], tnear, L.valid[k] ? tfar : none,
                      static_cast<unsigned>(k));
    }
  }
}

/// Reads what the 16 lanes of a packet hit back from its native packets.
template <int K, class RayHitK>
inline void read_native(const RayHitK* parts, PacketHits& H) {
  for (std::size_t h = 0; h < kPacket / K; ++h)
    for (std::size_t j = 0; j < K; ++j) {
      const std::size_t k = h * K + j;
      H.tfar[k] = parts[h].ray.tfar[j];
      H.ngx[k] = parts[h].hit.Ng_x[j];
      H.ngy[k] = parts[h].hit.Ng_y[j];
      H.ngz[k] = parts[h].hit.Ng_z[j];
      H.geom[k] = parts[h].hit.geomID[j];
    }
}

/// The points at `range` along a packet's sensor-frame rays (restrict, as for pose_lanes).
__attribute__((always_inline)) inline void sensor_points(
    const float* __restrict lx, const float* __restrict ly, const float* __restrict lz,
    const float* __restrict lox, const float* __restrict loy, const float* __restrict loz,
    const float* __restrict range, float* __restrict px, float* __restrict py,
    float* __restrict pz) {
  for (std::size_t k = 0; k < kPacket; ++k) {
    px[k] = lox[k] + lx[k] * range[k];
    py[k] = loy[k] + ly[k] * range[k];
    pz[k] = loz[k] + lz[k] * range[k];
  }
}

/// Finishes packet L, whose hits are H: beam divergence, the sensor model, and its points
/// written to `out` from index `next` on, advancing `next` past them. Lanes are processed in
/// arrays of 16 with branch-free code wherever no random number is drawn, so the compiler
/// vectorises it; the draws go eight lanes at a time (AVX2) or lane by lane, in a fixed order.
CALIBENCH_CLONES
void finish_lanes(const PacketContext& c, const PacketLanes& L, PacketHits& H, Staging& out,
                  std::size_t& next, PacketCounts& counts) {
  const SweepTables& tb = *c.tb;
  const LidarSimSettings& s = *c.s;
  const std::size_t laser = L.laser, f0 = L.f0, n = L.n;
  const float* const lt = L.lt;
  const float(&org)[3][kPacket] = L.org;
  const float(&dir)[3][kPacket] = L.dir;

  // Beam divergence: sub-rays on the edge of the footprint; the nearest hit is the return.
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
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
      set_rayhit_lane(sr, static_cast<int>(k), org[0][k], org[1][k], org[2][k], ds.x(), ds.y(),
                      ds.z(), tb.min_range, c.tfar, static_cast<unsigned>(k));
    }
    intersect16(L.valid, c.rtc, &context, sr, c.packet_width);
    for (std::size_t k = 0; k < n; ++k) {
      if (sr.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) continue;
      if (H.geom[k] != RTC_INVALID_GEOMETRY_ID && sr.ray.tfar[k] >= H.tfar[k]) continue;
      // The range is the sub-ray's, measured along the central beam direction.
      H.tfar[k] = sr.ray.tfar[k];
      H.geom[k] = sr.hit.geomID[k];
      H.ngx[k] = sr.hit.Ng_x[k];
      H.ngy[k] = sr.hit.Ng_y[k];
      H.ngz[k] = sr.hit.Ng_z[k];
    }
  }

  // What each lane hit, its incidence and intensity, for all 16 lanes at once (branch-free).
  alignas(64) float refl[kPacket], retro[kPacket], cos_t[kPacket], inten[kPacket];
  alignas(64) float r_true[kPacket];
  alignas(64) std::uint32_t instance[kPacket];
  alignas(64) std::uint16_t label[kPacket];
  alignas(64) std::uint8_t hit[kPacket];
  // Table look-ups without branches (a miss reads object 0's entries, unused), in loops of one
  // kind each: the index and range loop and the label and hit loops vectorise; GCC keeps the
  // three float/uint32 look-ups scalar (it does not use AVX2 gathers under generic tuning).
  const float* const surface_reflectivity = tb.surface_reflectivity.data();
  const float* const surface_retro = tb.surface_retro.data();
  const std::uint32_t* const surface_label = tb.surface_label.data();
  const std::uint32_t* const surface_instance = tb.surface_instance.data();
  alignas(64) std::uint32_t object[kPacket];
  for (std::size_t k = 0; k < kPacket; ++k) {
    const std::uint32_t g = H.geom[k];
    const bool h = g != RTC_INVALID_GEOMETRY_ID;
    object[k] = h ? g : 0u;
    r_true[k] = h ? H.tfar[k] : 0.0f;
  }
  for (std::size_t k = 0; k < kPacket; ++k) {
    refl[k] = surface_reflectivity[object[k]];
    retro[k] = surface_retro[object[k]];
    instance[k] = surface_instance[object[k]];
  }
  for (std::size_t k = 0; k < kPacket; ++k)
    label[k] = static_cast<std::uint16_t>(surface_label[object[k]]);
  for (std::size_t k = 0; k < kPacket; ++k) hit[k] = H.geom[k] != RTC_INVALID_GEOMETRY_ID ? 1 : 0;
  const float alpha = c.alpha, retro_gain = c.retro_gain;
  for (std::size_t k = 0; k < kPacket; ++k) {
    const float ngx = H.ngx[k], ngy = H.ngy[k], ngz = H.ngz[k];
    const float ng2 = ngx * ngx + ngy * ngy + ngz * ngz;
    const float dot = ngx * dir[0][k] + ngy * dir[1][k] + ngz * dir[2][k];
    const float cosine = std::abs(dot) / std::sqrt(ng2 > 0.0f ? ng2 : 1.0f);
    cos_t[k] = ng2 > 0.0f ? cosine : 1.0f;
    // exp(-alpha r) for alpha r <= ~0.5 by a degree-5 Taylor polynomial (error < 3e-5,
    // far below the 1/255 intensity step), since libm's expf does not vectorise.
    const float x = std::min(alpha * r_true[k], 0.5f);
    const float attenuation =
        1.0f - x * (1.0f - x * (0.5f - x * (1.0f / 6 - x * (1.0f / 24 - x * (1.0f / 120)))));
    inten[k] = attenuation;
  }
  if (s.intensity_model == IntensityModel::kPhysical) {
    alignas(64) float shading[kPacket];
    if (c.k_exp == 1.0f)
      std::copy_n(cos_t, kPacket, shading);
    else
      for (std::size_t k = 0; k < kPacket; ++k) shading[k] = std::pow(cos_t[k], c.k_exp);
    for (std::size_t k = 0; k < kPacket; ++k) {
      const float diffuse = refl[k] * shading[k];
      const float retro_return = retro_gain + (1.0f - retro_gain) * refl[k];
      inten[k] *= retro[k] > 0.0f ? retro_return : diffuse;
    }
  }
  if (s.intensity_quantisation)
    for (std::size_t k = 0; k < kPacket; ++k) {
      // Round half up by truncation (v >= 0): std::nearbyint and std::floor are library
      // calls without SSE4.1 and cost more than the rest of the sensor model.
      const float v = std::clamp(inten[k], 0.0f, 1.0f);
      inten[k] = static_cast<float>(static_cast<int>(v * 255.0f + 0.5f)) * (1.0f / 255.0f);
    }
  else
    for (std::size_t k = 0; k < kPacket; ++k) inten[k] = std::clamp(inten[k], 0.0f, 1.0f);

  // The random draws (see draw_lanes), eight lanes at a time where the CPU has AVX2.
  alignas(64) float noise[kPacket];
  alignas(64) std::int32_t status[kPacket];
  {
    const std::uint64_t key = packet_key(c.laser_key[laser], f0);  // = mix_seed(seed, laser, f0)
    std::size_t n_status[5] = {};
#if CALIBENCH_AVX2_DISPATCH
    if (c.avx2 && c.draws.p_random <= 0.0)
      draw_lanes_avx2(c.draws, key, n, hit, cos_t, inten, status, noise, n_status);
    else
#endif
      draw_lanes(c.draws, key, n, hit, cos_t, inten, status, noise, n_status);
    for (int i = 1; i < 5; ++i) counts.status[i] += n_status[i];
  }
  // The receiver's response, after detection (LidarSimSettings::intensity_gain).
  if (c.response) {
    const float gain = c.gain, offset = c.offset;
    for (std::size_t k = 0; k < kPacket; ++k) {
      const float v = std::clamp(gain * inten[k] - offset, 0.0f, 1.0f);
      inten[k] = s.intensity_quantisation
                     ? static_cast<float>(static_cast<int>(v * 255.0f + 0.5f)) * (1.0f / 255.0f)
                     : v;
    }
  }

  // Measured range and the point in the sensor frame, for all lanes (branch-free).
  alignas(64) float range[kPacket], px[kPacket], py[kPacket], pz[kPacket];
  const float inv_resolution = c.inv_resolution, resolution = tb.resolution;
  for (std::size_t k = 0; k < kPacket; ++k) range[k] = r_true[k] + noise[k];
  if (s.range_quantisation)
    for (std::size_t k = 0; k < kPacket; ++k) {
      // Positive ranges only (a miss stays 0), blended by bit mask: GCC's AVX2 vectoriser
      // does not if-convert the plain select here.
      const float q =
          static_cast<float>(static_cast<std::int32_t>(range[k] * inv_resolution + 0.5f)) *
          resolution;
      std::uint32_t qb, rb;
      std::memcpy(&qb, &q, 4);
      std::memcpy(&rb, &range[k], 4);
      const std::uint32_t positive = 0u - static_cast<std::uint32_t>(range[k] > 0.0f);
      const std::uint32_t blended = (qb & positive) | (rb & ~positive);
      std::memcpy(&range[k], &blended, 4);
    }
  if (!s.deskew) {
    sensor_points(L.lx, L.ly, L.lz, L.lox, L.loy, L.loz, range, px, py, pz);
  } else {
    // In the sensor frame at the reference time, through the world frame.
    float M[9], t[3];
    std::copy_n(c.R_ref_T, 9, M);
    std::copy_n(c.t_ref, 3, t);
    for (std::size_t k = 0; k < kPacket; ++k) {
      const float qx = org[0][k] + dir[0][k] * range[k] - t[0];
      const float qy = org[1][k] + dir[1][k] * range[k] - t[1];
      const float qz = org[2][k] + dir[2][k] * range[k] - t[2];
      px[k] = M[0] * qx + M[1] * qy + M[2] * qz;
      py[k] = M[3] * qx + M[4] * qy + M[5] * qz;
      pz[k] = M[6] * qx + M[7] * qy + M[8] * qz;
    }
  }

  // Compaction: every lane is written at the next free place, which advances for points only.
  const std::size_t first = next;
  std::size_t o = first;
  LidarPoint* points = out.points.data();
  float* times = out.time.data();
  float* ranges = out.range_true.data();
  std::uint16_t* labels = out.label.data();
  std::uint32_t* instances = out.instance.data();
#if CALIBENCH_AVX2_DISPATCH
  if (c.avx2) {
    const PackedLanes lanes{px, py, pz, inten, lt, r_true, label, instance};
    o = compact_lanes_avx2(lanes, status, n, points, times, ranges, labels, instances, o);
    counts.status[kPoint] += o - first;
    next = o;
    return;
  }
#endif
  for (std::size_t k = 0; k < n; ++k) {
    points[o] = {px[k], py[k], pz[k], inten[k]};
    times[o] = lt[k];
    ranges[o] = r_true[k];
    labels[o] = label[k];
    instances[o] = instance[k];
    o += status[k] == kPoint ? 1 : 0;
  }
  counts.status[kPoint] += o - first;
  next = o;
}

/// Packets traced together, as one stream of 64 rays.
constexpr std::size_t kGroup = 4;

/// Traces packets (laser, b0) .. (laser, b0 + count - 1), count <= kGroup, in native packets
/// of K lanes: as one coherent rtcIntersectNM stream (Embree traverses the group's rays
/// together), or packet by packet with rtcIntersectK. Their points go to `out` in order.
template <int K>
CALIBENCH_CLONES void trace_group(const PacketContext& c, std::size_t laser, std::size_t b0,
                                  std::size_t count, Staging& out, std::size_t& next,
                                  PacketCounts& counts) {
  using RayHitK = typename NativePacket<K>::RayHit;
  constexpr std::size_t kParts = kPacket / K;
  alignas(64) RayHitK rays[kGroup * kParts];
  PacketLanes lanes[kGroup];
  for (std::size_t p = 0; p < count; ++p) {
    setup_lanes(c, laser, b0 + p, lanes[p]);
    write_native<K>(lanes[p], c.tb->min_range, c.tfar, &rays[p * kParts]);
  }
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  if (c.streams) {
    rtcIntersectNM(c.rtc, &context, reinterpret_cast<RTCRayHitN*>(rays), K,
                   static_cast<unsigned>(count * kParts), sizeof(RayHitK));
  } else {
    for (std::size_t p = 0; p < count; ++p)
      for (std::size_t h = 0; h < kParts; ++h) {
        const int* v = lanes[p].valid + h * K;
        if (std::any_of(v, v + K, [](int x) { return x != 0; }))
          NativePacket<K>::intersect(v, c.rtc, &context, rays[p * kParts + h]);
      }
  }
  for (std::size_t p = 0; p < count; ++p) {
    PacketHits hits;
    read_native<K>(&rays[p * kParts], hits);
    finish_lanes(c, lanes[p], hits, out, next, counts);
  }
}

using GroupFn = void (*)(const PacketContext&, std::size_t, std::size_t, std::size_t, Staging&,
                         std::size_t&, PacketCounts&);
GroupFn group_tracer(int packet_width) {
  if (packet_width >= 16) return &trace_group<16>;
  if (packet_width == 8) return &trace_group<8>;
  return &trace_group<4>;
}

}  // namespace
}  // namespace calibench::raycast
