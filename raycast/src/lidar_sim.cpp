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

namespace calibench::raycast {

namespace {

constexpr std::size_t kPacket = 16;
// Packets per work item: 512 rays, so the ordered hand-over happens 5 times per laser and the
// staging buffer stays in L1/L2.
constexpr std::size_t kTaskPackets = 32;

enum Status : std::uint8_t { kPoint, kMiss, kGrazing, kRandom, kLowIntensity };

struct PacketCounts {
  std::size_t status[5];
};

/// The model's rays and the scene's surfaces, computed once per simulator.
struct SweepTables {
  std::size_t lasers = 0, firings = 0, blocks = 0;
  // Per ray (index laser * firings + firing), in the sensor frame.
  std::vector<float> dx, dy, dz, ox, oy, oz, time;
  bool has_origins = false;  // any beam origin off the sensor centre (else ox.. are all 0)
  double period_s = 0.1;
  double reference_offset_s = 0.05;
  float min_range = 0.0f, max_range = 120.0f, resolution = 0.002f;
  float tan_half_divergence = 0.0f;
  // Per scene object (at least one entry): reflectivity, 1 for retro-reflectors else 0,
  // semantic class and instance id, as separate arrays for gathers.
  std::vector<float> surface_reflectivity, surface_retro;
  std::vector<std::uint32_t> surface_label, surface_instance;
};

/// The sensor pose at the first firing of a packet (row-major R, then p).
struct Knot {
  float R[9];
  float p[3];
  float time;   ///< since the sweep start
  bool moving;  ///< differs from the next knot (else the packet's pose is constant)
};

/// The settings of a packet's random draws (see draw_lanes).
struct DrawSettings {
  bool range_noise, drop_grazing, drop_low;
  double p_random;  ///< the random drop's probability (0: off)
  float cos_grazing, low_l, low_slope, low_floor, sigma;
};

/// Everything a packet needs, set up once per sweep.
struct PacketContext {
  const SweepTables* tb = nullptr;
  const LidarSimSettings* s = nullptr;
  const Knot* knots = nullptr;
  RTCScene rtc = nullptr;
  int packet_width = 16;  ///< Embree's native packet width (World::packet_width)
  bool avx2 = false;      ///< use the AVX2 draws (use_avx2())
  bool streams = true;    ///< trace kGroup packets as one stream (else packet by packet)
  DrawSettings draws{};
  /// Per laser l: splitmix64(splitmix64(seed) ^ l phi), so that a packet's key
  /// mix_seed(seed, l, f0) is one splitmix64 away (splitmix64(laser_key[l] ^ f0)).
  const std::uint64_t* laser_key = nullptr;
  float inv_resolution = 0.0f, alpha = 0.0f, k_exp = 1.0f;
  float retro_gain = 0.0f, tfar = 0.0f;
  bool response = false;  // intensity_gain / intensity_offset other than 1 / 0
  float gain = 1.0f, offset = 0.0f;
  float R_ref_T[9] = {}, t_ref[3] = {};  // deskew: world -> sensor frame at the reference time
};

/// Where the sweep's points go (null for a channel that is off).
struct Output {
  LidarPoint* points;
  std::uint16_t* laser;
  float* time;
  std::uint16_t* label;
  std::uint32_t* instance;
  float* range_true;
};

/// The points of every work item, compacted within the item's own range of ray indices,
/// before they are copied to their place in the output.
struct Staging {
  std::vector<LidarPoint> points;
  std::vector<float> time, range_true;
  std::vector<std::uint16_t> label;
  std::vector<std::uint32_t> instance;

  void reserve(std::size_t capacity) {
    if (points.size() >= capacity) return;
    points.resize(capacity);
    time.resize(capacity);
    range_true.resize(capacity);
    label.resize(capacity);
    instance.resize(capacity);
  }
  void copy_within(Staging& dst, std::size_t from, std::size_t n, std::size_t to) const {
    std::copy_n(&points[from], n, &dst.points[to]);
    std::copy_n(&time[from], n, &dst.time[to]);
    std::copy_n(&label[from], n, &dst.label[to]);
    std::copy_n(&instance[from], n, &dst.instance[to]);
    std::copy_n(&range_true[from], n, &dst.range_true[to]);
  }
  void copy_to(const Output& out, std::size_t from, std::size_t n, std::size_t to,
               std::uint16_t laser) const {
    std::copy_n(&points[from], n, out.points + to);
    std::fill_n(out.laser + to, n, laser);
    if (out.time) std::copy_n(&time[from], n, out.time + to);
    if (out.label) std::copy_n(&label[from], n, out.label + to);
    if (out.instance) std::copy_n(&instance[from], n, out.instance + to);
    if (out.range_true) std::copy_n(&range_true[from], n, out.range_true + to);
  }
};

DrawSettings draw_settings(const LidarSimSettings& s) {
  DrawSettings d;
  d.range_noise = s.range_noise;
  d.drop_grazing = s.drop_grazing;
  d.drop_low = s.drop_low_intensity;
  d.p_random = s.drop_random_probability;
  d.cos_grazing = static_cast<float>(std::cos(s.max_incidence_rad));
  d.low_l = static_cast<float>(s.drop_low_intensity_limit);
  d.low_slope = static_cast<float>(s.drop_low_intensity_zero / s.drop_low_intensity_limit);
  d.low_floor = static_cast<float>(1.0 - s.drop_low_intensity_zero);
  d.sigma = static_cast<float>(s.range_noise_sigma_m);
  return d;
}

constexpr std::uint64_t kPhi = kSplitMix64Increment;

/// The ziggurat beyond its rectangle test (1.2% of the draws): the wedge or the tail, from an
/// Rng of the lane's own.
float gaussian_slow_path(std::uint32_t bits, std::uint64_t key, std::size_t lane, float sigma) {
  Rng rng(mix_seed(key, 0x5E11u, lane));
  return sigma * static_cast<float>(detail::Ziggurat::instance().sample(bits, rng));
}

/// The random draws of lanes [0, n) of a packet whose key is `key`: each lane's status
/// (point, miss or which drop), its range noise, and the status counts. Counter-based: one
/// SplitMix64 value per lane, splitmix64(key + 2k phi). Its high 32 bits are the ziggurat's
/// candidate (whose rectangle test accepts 98.8% at once; the rest finish from an Rng of their
/// own), the low 32 bits the low-intensity drop's uniform; the random drop, off by default,
/// draws a second value, splitmix64(key + (2k + 1) phi).
void draw_lanes(const DrawSettings& d, std::uint64_t key, std::size_t n, const std::uint8_t* hit,
                const float* cos_t, const float* inten, std::int32_t* status, float* noise,
                std::size_t* n_status) {
  const detail::Ziggurat& gauss = detail::Ziggurat::instance();
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint64_t v = splitmix64(key + 2 * k * kPhi);
    const float u_low = static_cast<float>(static_cast<std::uint32_t>(v) >> 8) * 0x1.0p-24f;
    const bool grazing = d.drop_grazing && cos_t[k] < d.cos_grazing;
    const bool low =
        d.drop_low && inten[k] < d.low_l && u_low >= d.low_slope * inten[k] + d.low_floor;
    bool random = false;
    if (d.p_random > 0.0) {
      const std::uint64_t w = splitmix64(key + (2 * k + 1) * kPhi);
      random = static_cast<double>(w >> 11) * 0x1.0p-53 < d.p_random;
    }
    const std::int32_t st = !hit[k]   ? kMiss
                            : grazing ? kGrazing
                            : random  ? kRandom
                            : low     ? kLowIntensity
                                      : kPoint;
    status[k] = st;
    ++n_status[st];
    noise[k] = 0.0f;
    if (d.range_noise && st == kPoint) {
      // The ziggurat's rectangle test, then the wedge or tail if needed.
      const auto bits = static_cast<std::uint32_t>(v >> 32);
      const auto hz = static_cast<std::int32_t>(bits);
      const std::uint32_t iz = bits & 127u;
      const std::uint32_t mag = hz < 0 ? 0u - bits : bits;
      if (mag < gauss.k32()[iz])
        noise[k] = d.sigma * static_cast<float>(static_cast<double>(hz) * gauss.w()[iz]);
      else
        noise[k] = gaussian_slow_path(bits, key, k, d.sigma);
    }
  }
}

#if CALIBENCH_AVX2_DISPATCH
/// (2k + 1) phi for the 16 lanes k: lane k's SplitMix64 input is key + 2k phi, plus the phi
/// that splitmix64 adds first.
struct LaneOffsets {
  alignas(32) std::uint64_t v[kPacket];
  LaneOffsets() {
    for (std::size_t k = 0; k < kPacket; ++k) v[k] = (2 * k + 1) * kPhi;
  }
};
const LaneOffsets kLaneOffsets;

/// a * b mod 2^64 for four 64-bit lanes (AVX2 has no 64-bit multiply); b_hi = b >> 32.
__attribute__((target("avx2"))) inline __m256i mul64(__m256i a, __m256i b, __m256i b_hi) {
  const __m256i lo = _mm256_mul_epu32(a, b);
  const __m256i cross =
      _mm256_add_epi64(_mm256_mul_epu32(_mm256_srli_epi64(a, 32), b), _mm256_mul_epu32(a, b_hi));
  return _mm256_add_epi64(lo, _mm256_slli_epi64(cross, 32));
}

/// splitmix64(x) for four 64-bit lanes, x already offset by its first phi.
__attribute__((target("avx2"))) inline __m256i splitmix64_finish(__m256i x) {
  const __m256i m1 = _mm256_set1_epi64x(static_cast<long long>(kSplitMix64Mul1));
  const __m256i m1_hi = _mm256_set1_epi64x(static_cast<long long>(kSplitMix64Mul1 >> 32));
  const __m256i m2 = _mm256_set1_epi64x(static_cast<long long>(kSplitMix64Mul2));
  const __m256i m2_hi = _mm256_set1_epi64x(static_cast<long long>(kSplitMix64Mul2 >> 32));
  x = mul64(_mm256_xor_si256(x, _mm256_srli_epi64(x, 30)), m1, m1_hi);
  x = mul64(_mm256_xor_si256(x, _mm256_srli_epi64(x, 27)), m2, m2_hi);
  return _mm256_xor_si256(x, _mm256_srli_epi64(x, 31));
}

/// draw_lanes for all 16 lanes, eight at a time, without the random drop (callers take the
/// scalar loop when it is on): the same bits. Status and noise of lanes past n are computed
/// but not counted.
__attribute__((target("avx2"))) void draw_lanes_avx2(const DrawSettings& d, std::uint64_t key,
                                                     std::size_t n, const std::uint8_t* hit,
                                                     const float* cos_t, const float* inten,
                                                     std::int32_t* status, float* noise,
                                                     std::size_t* n_status) {
  const detail::Ziggurat& gauss = detail::Ziggurat::instance();
  const auto* k32 = reinterpret_cast<const int*>(gauss.k32());
  const __m256i sign = _mm256_set1_epi32(static_cast<int>(0x80000000u));
  const __m256 all = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
  const __m256 grazing_on = d.drop_grazing ? all : _mm256_setzero_ps();
  const __m256 low_on = d.drop_low ? all : _mm256_setzero_ps();
  for (std::size_t k0 = 0; k0 < kPacket; k0 += 8) {
    // x = key + (2k + 1) phi for lanes k0 .. k0 + 7, as two vectors of four.
    const __m256i keys = _mm256_set1_epi64x(static_cast<long long>(key));
    __m256i x[2];
    for (int h = 0; h < 2; ++h)
      x[h] = splitmix64_finish(_mm256_add_epi64(
          keys, _mm256_load_si256(reinterpret_cast<const __m256i*>(kLaneOffsets.v + k0 + 4 * h))));
    // The low and high 32 bits of the eight values, in lane order.
    const __m256 a = _mm256_castsi256_ps(x[0]), b = _mm256_castsi256_ps(x[1]);
    const __m256i lo = _mm256_permute4x64_epi64(
        _mm256_castps_si256(_mm256_shuffle_ps(a, b, _MM_SHUFFLE(2, 0, 2, 0))),
        _MM_SHUFFLE(3, 1, 2, 0));
    const __m256i hi = _mm256_permute4x64_epi64(
        _mm256_castps_si256(_mm256_shuffle_ps(a, b, _MM_SHUFFLE(3, 1, 3, 1))),
        _MM_SHUFFLE(3, 1, 2, 0));
    const __m256 u_low =
        _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_srli_epi32(lo, 8)), _mm256_set1_ps(0x1.0p-24f));
    const __m256 c = _mm256_loadu_ps(cos_t + k0), in = _mm256_loadu_ps(inten + k0);
    const __m256 grazing =
        _mm256_and_ps(grazing_on, _mm256_cmp_ps(c, _mm256_set1_ps(d.cos_grazing), _CMP_LT_OQ));
    const __m256 limit =
        _mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(d.low_slope), in), _mm256_set1_ps(d.low_floor));
    const __m256 low =
        _mm256_and_ps(low_on, _mm256_and_ps(_mm256_cmp_ps(in, _mm256_set1_ps(d.low_l), _CMP_LT_OQ),
                                            _mm256_cmp_ps(u_low, limit, _CMP_GE_OQ)));
    const __m128i hit8 = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(hit + k0));
    const __m256 miss =
        _mm256_castsi256_ps(_mm256_cmpeq_epi32(_mm256_cvtepu8_epi32(hit8), _mm256_setzero_si256()));
    // Status by priority: miss, grazing, low intensity, else point.
    __m256 st = _mm256_and_ps(low, _mm256_castsi256_ps(_mm256_set1_epi32(kLowIntensity)));
    st = _mm256_blendv_ps(st, _mm256_castsi256_ps(_mm256_set1_epi32(kGrazing)), grazing);
    st = _mm256_blendv_ps(st, _mm256_castsi256_ps(_mm256_set1_epi32(kMiss)), miss);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(status + k0), _mm256_castps_si256(st));
    const int counted = k0 >= n ? 0 : n - k0 >= 8 ? 0xFF : (1 << (n - k0)) - 1;
    const int m_miss = _mm256_movemask_ps(miss) & counted;
    const int m_grazing = _mm256_movemask_ps(grazing) & ~m_miss & counted;
    const int m_low = _mm256_movemask_ps(low) & ~m_miss & ~m_grazing & counted;
    n_status[kMiss] += static_cast<std::size_t>(__builtin_popcount(static_cast<unsigned>(m_miss)));
    n_status[kGrazing] +=
        static_cast<std::size_t>(__builtin_popcount(static_cast<unsigned>(m_grazing)));
    n_status[kLowIntensity] +=
        static_cast<std::size_t>(__builtin_popcount(static_cast<unsigned>(m_low)));
    if (!d.range_noise) {
      _mm256_storeu_ps(noise + k0, _mm256_setzero_ps());
      continue;
    }
    // The ziggurat's rectangle test on the high bits: |hz| < k32[hz & 127] (unsigned).
    const __m256i iz = _mm256_and_si256(hi, _mm256_set1_epi32(127));
    const __m256i mag = _mm256_abs_epi32(hi);  // 0u - bits for negative hz, also for INT_MIN
    const __m256i kz = _mm256_i32gather_epi32(k32, iz, 4);
    const __m256i accept =
        _mm256_cmpgt_epi32(_mm256_xor_si256(kz, sign), _mm256_xor_si256(mag, sign));
    // (The masked form: GCC 12 warns that the unmasked one reads an undefined register.)
    const __m256d every = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    const __m256d w0 = _mm256_mask_i32gather_pd(_mm256_setzero_pd(), gauss.w(),
                                                _mm256_castsi256_si128(iz), every, 8);
    const __m256d w1 = _mm256_mask_i32gather_pd(_mm256_setzero_pd(), gauss.w(),
                                                _mm256_extracti128_si256(iz, 1), every, 8);
    const __m256d v0 = _mm256_mul_pd(_mm256_cvtepi32_pd(_mm256_castsi256_si128(hi)), w0);
    const __m256d v1 = _mm256_mul_pd(_mm256_cvtepi32_pd(_mm256_extracti128_si256(hi, 1)), w1);
    const __m256 value = _mm256_mul_ps(
        _mm256_set1_ps(d.sigma),
        _mm256_insertf128_ps(_mm256_castps128_ps256(_mm256_cvtpd_ps(v0)), _mm256_cvtpd_ps(v1), 1));
    const __m256 point =
        _mm256_castsi256_ps(_mm256_cmpeq_epi32(_mm256_castps_si256(st), _mm256_setzero_si256()));
    _mm256_storeu_ps(noise + k0,
                     _mm256_and_ps(_mm256_and_ps(point, _mm256_castsi256_ps(accept)), value));
    // Points whose candidate the rectangle rejects: the wedge or the tail, lane by lane.
    int slow = _mm256_movemask_ps(_mm256_andnot_ps(_mm256_castsi256_ps(accept), point)) & counted;
    while (slow) {
      const int j = __builtin_ctz(static_cast<unsigned>(slow));
      slow &= slow - 1;
      const std::size_t k = k0 + static_cast<std::size_t>(j);
      alignas(32) std::uint32_t bits[8];
      _mm256_store_si256(reinterpret_cast<__m256i*>(bits), hi);
      noise[k] = gaussian_slow_path(bits[j], key, k, d.sigma);
    }
  }
}

/// A packet's per-lane outputs, as compact_lanes_avx2 reads them.
struct PackedLanes {
  const float *px, *py, *pz, *inten, *time, *range_true;
  const std::uint16_t* label;
  const std::uint32_t* instance;
};

/// For each 8-bit lane mask, the indices of its set lanes in order, then the rest: the
/// permutation that packs the selected lanes to the front (AVX2 has no compress instruction).
struct LeftPackTable {
  std::uint64_t index[256];
  LeftPackTable() {
    for (int m = 0; m < 256; ++m) {
      std::uint64_t packed = 0;
      int out = 0;
      for (int pass = 0; pass < 2; ++pass)
        for (int j = 0; j < 8; ++j)
          if (((m >> j) & 1) == (pass == 0 ? 1 : 0))
            packed |= static_cast<std::uint64_t>(j) << (8 * out++);
      index[m] = packed;
    }
  }
};
const LeftPackTable kLeftPack;

__attribute__((target("avx2"))) inline __m256 left_pack8(const float* v, __m256i perm) {
  return _mm256_permutevar8x32_ps(_mm256_loadu_ps(v), perm);
}

/// The scalar compaction loop of finish, eight lanes at a time: the point lanes among [0, n)
/// written in order from index `o` on, every channel; returns the index past them. Writes up
/// to 8 elements past the returned index (the staging buffer has room); the same bytes as the
/// scalar loop where it matters, below the returned index.
__attribute__((target("avx2"))) std::size_t compact_lanes_avx2(
    const PackedLanes& in, const std::int32_t* status, std::size_t n, LidarPoint* points,
    float* times, float* ranges, std::uint16_t* labels, std::uint32_t* instances, std::size_t o) {
  static_assert(sizeof(LidarPoint) == 16, "LidarPoint is x, y, z, intensity as floats");
  for (std::size_t k0 = 0; k0 < kPacket && k0 < n; k0 += 8) {
    const int lanes = n - k0 >= 8 ? 0xFF : (1 << (n - k0)) - 1;
    const __m256i st = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(status + k0));
    const int mask =
        _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(st, _mm256_setzero_si256()))) &
        lanes;
    if (mask == 0) continue;
    const __m256i perm = _mm256_cvtepu8_epi32(
        _mm_loadl_epi64(reinterpret_cast<const __m128i*>(&kLeftPack.index[mask])));
    const __m256 x = left_pack8(in.px + k0, perm), y = left_pack8(in.py + k0, perm),
                 z = left_pack8(in.pz + k0, perm), i = left_pack8(in.inten + k0, perm);
    // x, y, z, intensity of eight points, transposed to eight 16-byte LidarPoints.
    const __m256 t0 = _mm256_unpacklo_ps(x, y), t1 = _mm256_unpackhi_ps(x, y);
    const __m256 t2 = _mm256_unpacklo_ps(z, i), t3 = _mm256_unpackhi_ps(z, i);
    const __m256 p0 = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(1, 0, 1, 0));
    const __m256 p1 = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(3, 2, 3, 2));
    const __m256 p2 = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(1, 0, 1, 0));
    const __m256 p3 = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(3, 2, 3, 2));
    float* dst = reinterpret_cast<float*>(points + o);
    _mm256_storeu_ps(dst, _mm256_permute2f128_ps(p0, p1, 0x20));
    _mm256_storeu_ps(dst + 8, _mm256_permute2f128_ps(p2, p3, 0x20));
    _mm256_storeu_ps(dst + 16, _mm256_permute2f128_ps(p0, p1, 0x31));
    _mm256_storeu_ps(dst + 24, _mm256_permute2f128_ps(p2, p3, 0x31));
    _mm256_storeu_ps(times + o, left_pack8(in.time + k0, perm));
    _mm256_storeu_ps(ranges + o, left_pack8(in.range_true + k0, perm));
    _mm256_storeu_ps(reinterpret_cast<float*>(instances + o),
                     left_pack8(reinterpret_cast<const float*>(in.instance) + k0, perm));
    const __m256i label32 = _mm256_permutevar8x32_epi32(
        _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(in.label + k0))),
        perm);
    _mm_storeu_si128(
        reinterpret_cast<__m128i*>(labels + o),
        _mm_packus_epi32(_mm256_castsi256_si128(label32), _mm256_extracti128_si256(label32, 1)));
    o += static_cast<std::size_t>(__builtin_popcount(static_cast<unsigned>(mask)));
  }
  return o;
}
#endif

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
    const std::uint64_t key = splitmix64(c.laser_key[laser] ^ f0);  // = mix_seed(seed, laser, f0)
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
  result.rays = result.hits = result.dropped_random = result.dropped_low_intensity = 0;
  result.dropped_grazing = result.beyond_range = 0;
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
    const SE3 T = s.motion_distortion ? trajectory_.pose_at(start_time_s + time) * T_vehicle_lidar_
                                      : result.T_world_lidar_reference;
    Knot& knot = knots[k];
    knot.time = time;
    for (int c = 0; c < 9; ++c) knot.R[c] = static_cast<float>(T.linear()(c / 3, c % 3));
    for (int c = 0; c < 3; ++c) knot.p[c] = static_cast<float>(T.translation()(c));
  };
  const auto mark_moving = [&](std::size_t k) {
    knots[k].moving = false;
    for (int c = 0; c < 9; ++c) knots[k].moving |= knots[k].R[c] != knots[k + 1].R[c];
    for (int c = 0; c < 3; ++c) knots[k].moving |= knots[k].p[c] != knots[k + 1].p[c];
  };

  PacketContext ctx;
  ctx.tb = &tb;
  ctx.s = &s;
  ctx.knots = knots.data();
  ctx.rtc = world_.rtc_scene();
  ctx.packet_width = world_.packet_width();
  ctx.avx2 = use_avx2();
  ctx.streams = use_streams();  // else packet by packet (CALIBENCH_PACKETS=1), to compare
  const GroupFn trace_group = group_tracer(ctx.packet_width);
  std::vector<std::uint64_t> laser_keys(tb.lasers);
  for (std::size_t l = 0; l < tb.lasers; ++l)
    laser_keys[l] = splitmix64(splitmix64(seed) ^ (l * kPhi));
  ctx.laser_key = laser_keys.data();
  ctx.inv_resolution = 1.0f / tb.resolution;
  ctx.draws = draw_settings(s);
  ctx.alpha = static_cast<float>(s.intensity_attenuation_per_m);
  ctx.k_exp = static_cast<float>(s.intensity_cos_exponent);
  ctx.retro_gain = static_cast<float>(s.retro_gain);
  ctx.response = s.intensity_gain != 1.0 || s.intensity_offset != 0.0;
  ctx.gain = static_cast<float>(s.intensity_gain);
  ctx.offset = static_cast<float>(s.intensity_offset);
  ctx.tfar = s.drop_beyond_max_range ? tb.max_range : std::numeric_limits<float>::infinity();
  const Eigen::Matrix3f R_ref_T = result.T_world_lidar_reference.linear().transpose().cast<float>();
  const Eigen::Vector3f t_ref = result.T_world_lidar_reference.translation().cast<float>();
  for (int c = 0; c < 9; ++c) ctx.R_ref_T[c] = R_ref_T(c / 3, c % 3);
  for (int c = 0; c < 3; ++c) ctx.t_ref[c] = t_ref(c);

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
  const std::unique_ptr<std::atomic<std::uint8_t>[]> task_state(
      new std::atomic<std::uint8_t>[tasks]);
  for (std::size_t t = 0; t < tasks; ++t) task_state[t].store(0, std::memory_order_relaxed);
  constexpr std::uint8_t kTraced = 1, kPlaced = 2;
  task_offsets[0] = 0;
  task_state[0].store(kPlaced, std::memory_order_relaxed);

  PointCloud& cloud = result.cloud;
  // Sized for every ray to return and cut to the real count at the end (the buffers are
  // reused from sweep to sweep, so this initialises only the margin).
  cloud.points.resize(rays);
  result.laser.resize(rays);
  cloud.time.resize(s.timestamps ? rays : 0);
  cloud.label.resize(s.ground_truth ? rays : 0);
  cloud.instance.resize(s.ground_truth ? rays : 0);
  cloud.range_true.resize(s.ground_truth ? rays : 0);
  const Output output{cloud.points.data(),
                      result.laser.data(),
                      s.timestamps ? cloud.time.data() : nullptr,
                      s.ground_truth ? cloud.label.data() : nullptr,
                      s.ground_truth ? cloud.instance.data() : nullptr,
                      s.ground_truth ? cloud.range_true.data() : nullptr};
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
  const int threads = s.threads > 0 ? s.threads : omp_get_max_threads();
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
    for (std::ptrdiff_t k = 0; k < blocks; ++k) mark_moving(static_cast<std::size_t>(k));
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
  const std::size_t total = offset_of[tasks - 1] + points_of[tasks - 1];
  cloud.points.resize(total);
  result.laser.resize(total);
  cloud.time.resize(s.timestamps ? total : 0);
  cloud.label.resize(s.ground_truth ? total : 0);
  cloud.instance.resize(s.ground_truth ? total : 0);
  cloud.range_true.resize(s.ground_truth ? total : 0);
  result.beyond_range = miss;
  result.dropped_grazing = grazing;
  result.dropped_random = random;
  result.dropped_low_intensity = low;
  result.rays = rays;
  result.hits = rays - result.beyond_range;
}

}  // namespace calibench::raycast
