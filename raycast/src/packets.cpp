// Packets through Embree: 16-ray packets traced at the device's native width (one 16-wide call,
// or 8- or 4-wide parts), streams of packets, and shadow rays toward one point.
#include "calibench/raycast/world.hpp"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>

#include <fmt/format.h>

#include "calibench/core/error.hpp"
#include "calibench/core/simd.hpp"

namespace calibench::raycast {

namespace {

// Embree's SOA packets are arrays of 4-byte fields, one array of K lanes per field: the ray
// has 12 (org, tnear, dir, time, tfar, mask, id, flags), the hit 8 with one instance level.
constexpr int kRayFields = 12, kHitFields = 8, kTfarField = 8;
static_assert(sizeof(RTCRay16) == kRayFields * 16 * 4 && sizeof(RTCRay8) == kRayFields * 8 * 4 &&
                  sizeof(RTCRay4) == kRayFields * 4 * 4,
              "unexpected Embree ray packet layout");
static_assert(sizeof(RTCHit16) == kHitFields * 16 * 4 && sizeof(RTCHit8) == kHitFields * 8 * 4,
              "unexpected Embree hit packet layout (RTC_MAX_INSTANCE_LEVEL_COUNT != 1?)");
static_assert(offsetof(RTCRay16, tfar) == kTfarField * 16 * 4, "unexpected RTCRay16 layout");

/// Copies lanes [first, first + K) of each of `Fields` fields of a 16-lane SOA block to a
/// K-lane one (Fields a constant, so that the copies unroll into vector moves).
template <int K, int Fields>
inline void gather_lanes(const void* wide, void* narrow, int first) {
  const auto* src = static_cast<const unsigned char*>(wide);
  auto* dst = static_cast<unsigned char*>(narrow);
  for (int f = 0; f < Fields; ++f) std::memcpy(dst + f * K * 4, src + (f * 16 + first) * 4, K * 4);
}
template <int K, int Fields>
inline void scatter_lanes(const void* narrow, void* wide, int first) {
  const auto* src = static_cast<const unsigned char*>(narrow);
  auto* dst = static_cast<unsigned char*>(wide);
  for (int f = 0; f < Fields; ++f) std::memcpy(dst + (f * 16 + first) * 4, src + f * K * 4, K * 4);
}

template <int K>
inline bool any_valid(const int* valid, int first) {
  int any = 0;
  for (int k = 0; k < K; ++k) any |= valid[first + k];
  return any != 0;
}

template <int K>
void intersect_parts(const int* valid, RTCScene scene, RTCIntersectContext* context,
                     RTCRayHit16& packet) {
  for (int first = 0; first < 16; first += K) {
    if (!any_valid<K>(valid, first)) continue;
    alignas(64) typename NativePacket<K>::RayHit part;
    gather_lanes<K, kRayFields>(&packet.ray, &part.ray, first);
    gather_lanes<K, kHitFields>(&packet.hit, &part.hit, first);
    NativePacket<K>::intersect(valid + first, scene, context, part);
    std::memcpy(&packet.ray.tfar[first], &part.ray.tfar[0], K * 4);
    scatter_lanes<K, kHitFields>(&part.hit, &packet.hit, first);
  }
}

template <int K>
void occluded_parts(const int* valid, RTCScene scene, RTCIntersectContext* context,
                    RTCRay16& packet) {
  for (int first = 0; first < 16; first += K) {
    if (!any_valid<K>(valid, first)) continue;
    alignas(64) typename NativePacket<K>::Ray part;
    gather_lanes<K, kRayFields>(&packet, &part, first);
    NativePacket<K>::occluded(valid + first, scene, context, part);
    std::memcpy(&packet.tfar[first], &part.tfar[0], K * 4);
  }
}

#if CALIBENCH_AVX2_DISPATCH
// The two-halves path with 32-byte lane copies, unrolled: the generic copies above cost about
// 30 instructions per ray (callgrind), more than the rest of the split. Embree reports native
// 8-ray packets only on AVX hosts, so width 8 can always take it (AVX instructions only).
template <int Fields>
__attribute__((target("avx"))) inline void gather8(const float* wide, float* narrow, int first) {
#pragma GCC unroll 32
  for (int f = 0; f < Fields; ++f)
    _mm256_store_ps(narrow + f * 8, _mm256_loadu_ps(wide + f * 16 + first));
}
template <int Fields>
__attribute__((target("avx"))) inline void scatter8(const float* narrow, float* wide, int first) {
#pragma GCC unroll 32
  for (int f = 0; f < Fields; ++f)
    _mm256_storeu_ps(wide + f * 16 + first, _mm256_load_ps(narrow + f * 8));
}
__attribute__((target("avx"))) inline bool any8(const int* valid) {
  return !_mm256_testz_si256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(valid)),
                             _mm256_set1_epi32(-1));
}

__attribute__((target("avx"))) void intersect_halves_avx(const int* valid, RTCScene scene,
                                                         RTCIntersectContext* context,
                                                         RTCRayHit16& packet) {
  auto* ray = reinterpret_cast<float*>(&packet.ray);
  auto* hit = reinterpret_cast<float*>(&packet.hit);
  for (int first = 0; first < 16; first += 8) {
    if (!any8(valid + first)) continue;
    alignas(64) RTCRayHit8 part;
    gather8<kRayFields>(ray, reinterpret_cast<float*>(&part.ray), first);
    gather8<kHitFields>(hit, reinterpret_cast<float*>(&part.hit), first);
    rtcIntersect8(valid + first, scene, context, &part);
    _mm256_storeu_ps(&packet.ray.tfar[first], _mm256_load_ps(part.ray.tfar));
    scatter8<kHitFields>(reinterpret_cast<const float*>(&part.hit), hit, first);
  }
}

__attribute__((target("avx"))) void occluded_halves_avx(const int* valid, RTCScene scene,
                                                        RTCIntersectContext* context,
                                                        RTCRay16& packet) {
  auto* ray = reinterpret_cast<float*>(&packet);
  for (int first = 0; first < 16; first += 8) {
    if (!any8(valid + first)) continue;
    alignas(64) RTCRay8 part;
    gather8<kRayFields>(ray, reinterpret_cast<float*>(&part), first);
    rtcOccluded8(valid + first, scene, context, &part);
    _mm256_storeu_ps(&packet.tfar[first], _mm256_load_ps(part.tfar));
  }
}

#endif

/// Embree's 16-wide kernels load the valid mask with aligned 64-byte loads: an unaligned mask
/// crashes on AVX-512 hosts only. Checked on every host, so the mistake shows everywhere.
void check_mask(const int* valid, const char* what) {
  if (reinterpret_cast<std::uintptr_t>(valid) % 64 != 0)
    throw Error(
        fmt::format("{}: the valid mask is not 64-byte aligned (Embree needs alignas(64))", what));
}

}  // namespace

void intersect16(const int* valid, RTCScene scene, RTCIntersectContext* context,
                 RTCRayHit16& packet, int width) {
  check_mask(valid, "intersect16");
  if (width >= 16) {
    rtcIntersect16(valid, scene, context, &packet);
  } else if (width == 8) {
#if CALIBENCH_AVX2_DISPATCH
    intersect_halves_avx(valid, scene, context, packet);
#else
    intersect_parts<8>(valid, scene, context, packet);
#endif
  } else {
    intersect_parts<4>(valid, scene, context, packet);
  }
}

namespace {
/// intersect16_stream through K-lane parts: each packet's lanes copied to 16 / K parts (a
/// masked-off lane gets an empty segment, tfar = -inf, which Embree skips), one rtcIntersectNM
/// over all the parts, and tfar (valid lanes only) and the hit fields copied back.
template <int K, class RayHitK>
void stream_parts(const int* valid, RTCScene scene, RTCIntersectContext* context,
                  RTCRayHit16* packets, int count) {
  constexpr int kParts = 16 / K;
  alignas(64) RayHitK parts[kStreamPackets * kParts];
  const float none = -std::numeric_limits<float>::infinity();
  for (int p = 0; p < count; ++p)
    for (int j = 0; j < kParts; ++j) {
      RayHitK& part = parts[p * kParts + j];
#if CALIBENCH_AVX2_DISPATCH
      if constexpr (K == 8) {
        gather8<kRayFields>(reinterpret_cast<const float*>(&packets[p].ray),
                            reinterpret_cast<float*>(&part.ray), j * K);
        gather8<kHitFields>(reinterpret_cast<const float*>(&packets[p].hit),
                            reinterpret_cast<float*>(&part.hit), j * K);
      } else
#endif
      {
        gather_lanes<K, kRayFields>(&packets[p].ray, &part.ray, j * K);
        gather_lanes<K, kHitFields>(&packets[p].hit, &part.hit, j * K);
      }
      for (int k = 0; k < K; ++k)
        if (!valid[16 * p + j * K + k]) part.ray.tfar[k] = none;
    }
  rtcIntersectNM(scene, context, reinterpret_cast<RTCRayHitN*>(parts), K,
                 static_cast<unsigned>(count * kParts), sizeof(RayHitK));
  for (int p = 0; p < count; ++p)
    for (int j = 0; j < kParts; ++j) {
      const RayHitK& part = parts[p * kParts + j];
      for (int k = 0; k < K; ++k)
        if (valid[16 * p + j * K + k]) packets[p].ray.tfar[j * K + k] = part.ray.tfar[k];
#if CALIBENCH_AVX2_DISPATCH
      if constexpr (K == 8) {
        scatter8<kHitFields>(reinterpret_cast<const float*>(&part.hit),
                             reinterpret_cast<float*>(&packets[p].hit), j * K);
        continue;
      }
#endif
      scatter_lanes<K, kHitFields>(&part.hit, &packets[p].hit, j * K);
    }
}
}  // namespace

void intersect16_stream(const int* valid, RTCScene scene, RTCIntersectContext* context,
                        RTCRayHit16* packets, int count, int width) {
  if (count < 1 || count > kStreamPackets)
    throw Error(
        fmt::format("intersect16_stream: {} packets, expected 1 to {}", count, kStreamPackets));
  check_mask(valid, "intersect16_stream");
  if (width >= 16) {
    // rtcIntersectNM has no lane mask: masked-off lanes become empty segments for the call.
    float saved[kStreamPackets * 16];
    for (int p = 0; p < count; ++p)
      for (int k = 0; k < 16; ++k) {
        saved[16 * p + k] = packets[p].ray.tfar[k];
        if (!valid[16 * p + k]) packets[p].ray.tfar[k] = -std::numeric_limits<float>::infinity();
      }
    rtcIntersectNM(scene, context, reinterpret_cast<RTCRayHitN*>(packets), 16,
                   static_cast<unsigned>(count), sizeof(RTCRayHit16));
    for (int p = 0; p < count; ++p)
      for (int k = 0; k < 16; ++k)
        if (!valid[16 * p + k]) packets[p].ray.tfar[k] = saved[16 * p + k];
  } else if (width == 8) {
    stream_parts<8, RTCRayHit8>(valid, scene, context, packets, count);
  } else {
    stream_parts<4, RTCRayHit4>(valid, scene, context, packets, count);
  }
}

bool use_streams() {
  return std::getenv("CALIBENCH_PACKETS") == nullptr;
}

namespace {
template <int K>
void occluded_toward_k(RTCScene scene, RTCIntersectContext* context, const Eigen::Vector3f* origins,
                       std::size_t count, const Eigen::Vector3f& d, float tnear, float tfar,
                       std::uint8_t* blocked) {
  using RayK = typename NativePacket<K>::Ray;
  constexpr std::size_t kStream = 64, kParts = kStream / K;
  const bool streams = use_streams();
  alignas(64) RayK rays[kParts];
  alignas(64) int valid[kStream];
  for (std::size_t start = 0; start < count; start += kStream) {
    const std::size_t m = std::min(kStream, count - start);
    const std::size_t parts = (m + K - 1) / K, full = m / K;
    // Full parts field by field, in loops the compiler vectorises; the last part lane by lane.
    for (std::size_t p = 0; p < full; ++p) {
      RayK& r = rays[p];
      const Eigen::Vector3f* o = origins + start + p * K;
      for (std::size_t j = 0; j < K; ++j) {
        r.org_x[j] = o[j].x();
        r.org_y[j] = o[j].y();
        r.org_z[j] = o[j].z();
      }
      for (std::size_t j = 0; j < K; ++j) {
        r.dir_x[j] = d.x();
        r.dir_y[j] = d.y();
        r.dir_z[j] = d.z();
        valid[p * K + j] = -1;
      }
      set_ray_lanes_common(r, 0, K, tnear, tfar, static_cast<unsigned>(p * K));
    }
    for (std::size_t p = full; p < parts; ++p)
      for (std::size_t j = 0; j < K; ++j) {
        const std::size_t i = p * K + j;
        const bool live = i < m;
        const Eigen::Vector3f& o = origins[start + (live ? i : 0)];
        // A lane past the end is an empty segment, which Embree skips without a lane mask.
        set_ray_lane(rays[p], static_cast<int>(j), o.x(), o.y(), o.z(), d.x(), d.y(), d.z(),
                     live ? tnear : 1.0f, live ? tfar : 0.0f, static_cast<unsigned>(i));
        valid[i] = live ? -1 : 0;
      }
    if (streams)
      rtcOccludedNM(scene, context, reinterpret_cast<RTCRayN*>(rays), K,
                    static_cast<unsigned>(parts), sizeof(RayK));
    else
      for (std::size_t p = 0; p < parts; ++p)
        NativePacket<K>::occluded(valid + p * K, scene, context, rays[p]);
    for (std::size_t i = 0; i < m; ++i)  // Embree sets tfar to -inf where blocked
      blocked[start + i] = rays[i / K].tfar[i % K] < tnear ? 1 : 0;
  }
}
}  // namespace

void occluded_toward(RTCScene scene, RTCIntersectContext* context, const Eigen::Vector3f* origins,
                     std::size_t count, const Eigen::Vector3f& direction, float tnear, float tfar,
                     std::uint8_t* blocked, int width) {
  if (width >= 16)
    occluded_toward_k<16>(scene, context, origins, count, direction, tnear, tfar, blocked);
  else if (width == 8)
    occluded_toward_k<8>(scene, context, origins, count, direction, tnear, tfar, blocked);
  else
    occluded_toward_k<4>(scene, context, origins, count, direction, tnear, tfar, blocked);
}

void occluded16(const int* valid, RTCScene scene, RTCIntersectContext* context, RTCRay16& packet,
                int width) {
  check_mask(valid, "occluded16");
  if (width >= 16) {
    rtcOccluded16(valid, scene, context, &packet);
  } else if (width == 8) {
#if CALIBENCH_AVX2_DISPATCH
    occluded_halves_avx(valid, scene, context, packet);
#else
    occluded_parts<8>(valid, scene, context, packet);
#endif
  } else {
    occluded_parts<4>(valid, scene, context, packet);
  }
}

}  // namespace calibench::raycast
