// Part of the LiDAR simulator (lidar_sim.cpp, its only includer): the AVX2 compaction of a packet's
// points (left-packing the lanes that became points into the output). Everything here has internal
// linkage, as it had in the one file, so the compiler sees and inlines the same code; the split is
// for the reader.
#pragma once
#include <cstdint>

#include "calibench/core/simd.hpp"
#include "lidar_sweep_state.hpp"

namespace calibench::raycast {
namespace {

#if CALIBENCH_AVX2_DISPATCH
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
#endif  // CALIBENCH_AVX2_DISPATCH

}  // namespace
}  // namespace calibench::raycast
