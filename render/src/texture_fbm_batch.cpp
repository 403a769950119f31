// fbm_batch: fbm of many queries at once, eight (AVX2) or sixteen (AVX-512) lanes at a time,
// bit for bit the scalar fbm of texture.cpp (the renderer's noise pass).
#include "calibench/render/texture.hpp"

#include "calibench/core/simd.hpp"

namespace calibench::render {

#if CALIBENCH_AVX2_DISPATCH
namespace {

/// The side of texture.cpp's value-noise lattice table (Lattice::kSize), whose entries the
/// kernels hash rather than read.
constexpr int kLatticeSize = 256;

__attribute__((target("avx2"))) inline __m256i hash8(__m256i x) {
  x = _mm256_xor_si256(x, _mm256_srli_epi32(x, 16));
  x = _mm256_mullo_epi32(x, _mm256_set1_epi32(static_cast<int>(0x7feb352dU)));
  x = _mm256_xor_si256(x, _mm256_srli_epi32(x, 15));
  x = _mm256_mullo_epi32(x, _mm256_set1_epi32(static_cast<int>(0x846ca68bU)));
  x = _mm256_xor_si256(x, _mm256_srli_epi32(x, 16));
  return x;
}

/// Lattice's table entries at cells (ix & 255, iy & 255), hashed as the table was made rather
/// than read: eight table reads would need a gather, slower here than the hashes.
__attribute__((target("avx2"))) inline __m256 lattice8(__m256i ix, __m256i iy) {
  const __m256i m = _mm256_set1_epi32(kLatticeSize - 1);
  const __m256i i =
      _mm256_or_si256(_mm256_slli_epi32(_mm256_and_si256(iy, m), 8), _mm256_and_si256(ix, m));
  const __m256i h = hash8(_mm256_xor_si256(i, _mm256_set1_epi32(0x5bd1e995)));
  return _mm256_mul_ps(_mm256_cvtepi32_ps(_mm256_srli_epi32(h, 8)),
                       _mm256_set1_ps(1.0f / 16777216.0f));
}

__attribute__((target("avx2"))) inline __m256 smooth8(__m256 t) {
  return _mm256_mul_ps(_mm256_mul_ps(t, t),
                       _mm256_sub_ps(_mm256_set1_ps(3.f), _mm256_mul_ps(_mm256_set1_ps(2.f), t)));
}

__attribute__((target("avx2"))) inline __m256 lerp8(__m256 a, __m256 b, __m256 t) {
  return _mm256_add_ps(a, _mm256_mul_ps(_mm256_sub_ps(b, a), t));
}

/// fbm of eight queries, one per lane: fbm's loop lane by lane, the same operations in the
/// same order (so the same bits); a lane stops where fbm's loop breaks (its octaves are done,
/// or the footprint fades the octave out), by a mask.
__attribute__((target("avx2"))) void fbm8(const float* x, const float* y, const float* fp,
                                          const int* octaves, const std::uint32_t* seed,
                                          float* out) {
  const __m256 vx = _mm256_loadu_ps(x), vy = _mm256_loadu_ps(y), vfp = _mm256_loadu_ps(fp);
  const __m256i voct = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(octaves));
  const __m256i vseed = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(seed));
  const __m256i m = _mm256_set1_epi32(kLatticeSize - 1), one = _mm256_set1_epi32(1);
  const __m256 zero = _mm256_setzero_ps(), onef = _mm256_set1_ps(1.f);
  const __m256 unfiltered = _mm256_cmp_ps(vfp, zero, _CMP_LE_OQ);  // footprint <= 0: k = 1
  const __m256 two_fp = _mm256_mul_ps(_mm256_set1_ps(2.f), vfp);
  __m256 sum = zero, norm = zero, amp = _mm256_set1_ps(0.5f), freq = onef;
  __m256 active = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
  for (int i = 0;; ++i) {
    const __m256 k = _mm256_blendv_ps(
        _mm256_min_ps(onef, _mm256_max_ps(zero, _mm256_sub_ps(_mm256_set1_ps(2.f),
                                                              _mm256_mul_ps(two_fp, freq)))),
        onef, unfiltered);
    const __m256 more = _mm256_castsi256_ps(_mm256_cmpgt_epi32(voct, _mm256_set1_epi32(i)));
    active = _mm256_and_ps(active, _mm256_and_ps(more, _mm256_cmp_ps(k, zero, _CMP_GT_OQ)));
    if (_mm256_movemask_ps(active) == 0) break;
    const __m256 px = _mm256_mul_ps(vx, freq), py = _mm256_mul_ps(vy, freq);
    const __m256 fx = _mm256_floor_ps(px), fy = _mm256_floor_ps(py);
    const __m256i h = hash8(_mm256_add_epi32(vseed, _mm256_set1_epi32(i)));
    const __m256i ix = _mm256_add_epi32(_mm256_cvttps_epi32(fx), _mm256_and_si256(h, m));
    const __m256i iy =
        _mm256_add_epi32(_mm256_cvttps_epi32(fy), _mm256_and_si256(_mm256_srli_epi32(h, 8), m));
    const __m256 tx = smooth8(_mm256_sub_ps(px, fx)), ty = smooth8(_mm256_sub_ps(py, fy));
    const __m256i ix1 = _mm256_add_epi32(ix, one), iy1 = _mm256_add_epi32(iy, one);
    const __m256 top = lerp8(lattice8(ix, iy), lattice8(ix1, iy), tx);
    const __m256 bottom = lerp8(lattice8(ix, iy1), lattice8(ix1, iy1), tx);
    const __m256 noise = lerp8(top, bottom, ty);
    const __m256 term =
        _mm256_mul_ps(_mm256_mul_ps(amp, k), _mm256_sub_ps(noise, _mm256_set1_ps(0.5f)));
    sum = _mm256_blendv_ps(sum, _mm256_add_ps(sum, term), active);
    norm = _mm256_blendv_ps(norm, _mm256_add_ps(norm, amp), active);
    amp = _mm256_mul_ps(amp, _mm256_set1_ps(0.5f));
    freq = _mm256_mul_ps(freq, _mm256_set1_ps(2.03f));
  }
  const __m256 value = _mm256_add_ps(_mm256_set1_ps(0.5f), _mm256_div_ps(sum, norm));
  _mm256_storeu_ps(
      out, _mm256_blendv_ps(_mm256_set1_ps(0.5f), value, _mm256_cmp_ps(norm, zero, _CMP_GT_OQ)));
}

CALIBENCH_AVX512_KERNELS_BEGIN

CALIBENCH_AVX512 inline __m512i hash16(__m512i x) {
  x = _mm512_xor_si512(x, _mm512_srli_epi32(x, 16));
  x = _mm512_mullo_epi32(x, _mm512_set1_epi32(static_cast<int>(0x7feb352dU)));
  x = _mm512_xor_si512(x, _mm512_srli_epi32(x, 15));
  x = _mm512_mullo_epi32(x, _mm512_set1_epi32(static_cast<int>(0x846ca68bU)));
  x = _mm512_xor_si512(x, _mm512_srli_epi32(x, 16));
  return x;
}

CALIBENCH_AVX512 inline __m512 lattice16(__m512i ix, __m512i iy) {
  const __m512i m = _mm512_set1_epi32(kLatticeSize - 1);
  const __m512i i =
      _mm512_or_si512(_mm512_slli_epi32(_mm512_and_si512(iy, m), 8), _mm512_and_si512(ix, m));
  const __m512i h = hash16(_mm512_xor_si512(i, _mm512_set1_epi32(0x5bd1e995)));
  return _mm512_mul_ps(_mm512_cvtepi32_ps(_mm512_srli_epi32(h, 8)),
                       _mm512_set1_ps(1.0f / 16777216.0f));
}

CALIBENCH_AVX512 inline __m512 smooth16(__m512 t) {
  return _mm512_mul_ps(_mm512_mul_ps(t, t),
                       _mm512_sub_ps(_mm512_set1_ps(3.f), _mm512_mul_ps(_mm512_set1_ps(2.f), t)));
}

CALIBENCH_AVX512 inline __m512 lerp16(__m512 a, __m512 b, __m512 t) {
  return _mm512_add_ps(a, _mm512_mul_ps(_mm512_sub_ps(b, a), t));
}

/// fbm8 sixteen lanes wide: the same operations in the same order, with mask registers for
/// the blends (the same bits; tested against fbm lane by lane).
CALIBENCH_AVX512 void fbm16(const float* x, const float* y, const float* fp, const int* octaves,
                            const std::uint32_t* seed, float* out) {
  const __m512 vx = _mm512_loadu_ps(x), vy = _mm512_loadu_ps(y), vfp = _mm512_loadu_ps(fp);
  const __m512i voct = _mm512_loadu_si512(octaves);
  const __m512i vseed = _mm512_loadu_si512(seed);
  const __m512i m = _mm512_set1_epi32(kLatticeSize - 1), one = _mm512_set1_epi32(1);
  const __m512 zero = _mm512_setzero_ps(), onef = _mm512_set1_ps(1.f);
  const __mmask16 unfiltered = _mm512_cmp_ps_mask(vfp, zero, _CMP_LE_OQ);  // k = 1
  const __m512 two_fp = _mm512_mul_ps(_mm512_set1_ps(2.f), vfp);
  __m512 sum = zero, norm = zero, amp = _mm512_set1_ps(0.5f), freq = onef;
  __mmask16 active = 0xFFFF;
  for (int i = 0;; ++i) {
    const __m512 k = _mm512_mask_blend_ps(
        unfiltered,
        _mm512_min_ps(onef, _mm512_max_ps(zero, _mm512_sub_ps(_mm512_set1_ps(2.f),
                                                              _mm512_mul_ps(two_fp, freq)))),
        onef);
    const __mmask16 more = _mm512_cmpgt_epi32_mask(voct, _mm512_set1_epi32(i));
    active = static_cast<__mmask16>(active & more & _mm512_cmp_ps_mask(k, zero, _CMP_GT_OQ));
    if (active == 0) break;
    const __m512 px = _mm512_mul_ps(vx, freq), py = _mm512_mul_ps(vy, freq);
    const __m512 fx = _mm512_roundscale_ps(px, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    const __m512 fy = _mm512_roundscale_ps(py, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
    const __m512i h = hash16(_mm512_add_epi32(vseed, _mm512_set1_epi32(i)));
    const __m512i ix = _mm512_add_epi32(_mm512_cvttps_epi32(fx), _mm512_and_si512(h, m));
    const __m512i iy =
        _mm512_add_epi32(_mm512_cvttps_epi32(fy), _mm512_and_si512(_mm512_srli_epi32(h, 8), m));
    const __m512 tx = smooth16(_mm512_sub_ps(px, fx)), ty = smooth16(_mm512_sub_ps(py, fy));
    const __m512i ix1 = _mm512_add_epi32(ix, one), iy1 = _mm512_add_epi32(iy, one);
    const __m512 top = lerp16(lattice16(ix, iy), lattice16(ix1, iy), tx);
    const __m512 bottom = lerp16(lattice16(ix, iy1), lattice16(ix1, iy1), tx);
    const __m512 noise = lerp16(top, bottom, ty);
    const __m512 term =
        _mm512_mul_ps(_mm512_mul_ps(amp, k), _mm512_sub_ps(noise, _mm512_set1_ps(0.5f)));
    sum = _mm512_mask_add_ps(sum, active, sum, term);
    norm = _mm512_mask_add_ps(norm, active, norm, amp);
    amp = _mm512_mul_ps(amp, _mm512_set1_ps(0.5f));
    freq = _mm512_mul_ps(freq, _mm512_set1_ps(2.03f));
  }
  const __m512 value = _mm512_add_ps(_mm512_set1_ps(0.5f), _mm512_div_ps(sum, norm));
  _mm512_storeu_ps(out, _mm512_mask_blend_ps(_mm512_cmp_ps_mask(norm, zero, _CMP_GT_OQ),
                                             _mm512_set1_ps(0.5f), value));
}

CALIBENCH_AVX512_KERNELS_END

/// fbm_batch through a kernel of L lanes: the queries with octaves, L at a time, the last
/// group padded with no-octave lanes.
template <int L, void (*Kernel)(const float*, const float*, const float*, const int*,
                                const std::uint32_t*, float*)>
void fbm_batch_lanes(const FbmQuery* queries, std::size_t n, float* out) {
  alignas(64) float x[L], y[L], fp[L], value[L];
  alignas(64) int octaves[L];
  alignas(64) std::uint32_t seed[L];
  std::size_t index[L];
  int lanes = 0;
  const auto flush = [&] {
    for (int l = lanes; l < L; ++l) {
      x[l] = y[l] = fp[l] = 0.f;
      octaves[l] = 0;
      seed[l] = 0;
    }
    Kernel(x, y, fp, octaves, seed, value);
    for (int l = 0; l < lanes; ++l) out[index[l]] = value[l];
    lanes = 0;
  };
  for (std::size_t i = 0; i < n; ++i) {
    const FbmQuery& q = queries[i];
    if (q.octaves <= 0) continue;
    x[lanes] = q.x;
    y[lanes] = q.y;
    fp[lanes] = q.footprint;
    octaves[lanes] = q.octaves;
    seed[lanes] = q.seed;
    index[lanes] = i;
    if (++lanes == L) flush();
  }
  if (lanes > 0) flush();
}

}  // namespace
#endif

void fbm_batch(const FbmQuery* queries, std::size_t n, float* out) {
#if CALIBENCH_AVX2_DISPATCH
  if (use_avx512()) return fbm_batch_lanes<16, fbm16>(queries, n, out);
  if (use_avx2()) return fbm_batch_lanes<8, fbm8>(queries, n, out);
#endif
  for (std::size_t i = 0; i < n; ++i) {
    const FbmQuery& q = queries[i];
    if (q.octaves > 0) out[i] = fbm(q.x, q.y, q.octaves, q.footprint, q.seed);
  }
}

}  // namespace calibench::render
