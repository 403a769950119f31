// Part of the LiDAR simulator (lidar_sim.cpp, its only includer): the random draws of a packet's
// lanes (counter-based SplitMix64, the ziggurat's Gaussian range noise, the drops), scalar and
// AVX2. Everything here has internal linkage, as it had in the one file, so the compiler sees and
// inlines the same code; the split is for the reader.
#pragma once
#include <cstdint>

#include "calibench/core/random.hpp"
#include "calibench/core/simd.hpp"
#include "gaussian.hpp"
#include "lidar_sweep_state.hpp"

namespace calibench::raycast {
namespace {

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
#endif  // CALIBENCH_AVX2_DISPATCH

}  // namespace
}  // namespace calibench::raycast
