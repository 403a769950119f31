#include "calibench/render/image_formation.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/parallel.hpp"
#include "calibench/core/random.hpp"
#include "calibench/core/simd.hpp"

namespace calibench::render {

namespace {

/// Inverse of the standard normal CDF (Acklam's rational approximation, relative error
/// below 1.2e-9), for building the table below.
double normal_quantile(double p) {
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                             1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  const double lo = 0.02425;
  if (p < lo) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - lo) return -normal_quantile(1 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

/// Standard normal quantiles at (i + 0.5) / 65536: a 16-bit uniform indexes a Gaussian draw.
/// Cheaper than Box-Muller per pixel and as deterministic (tails truncated at 4.3 sigma).
const std::vector<float>& gaussian_table() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (int i = 0; i < 65536; ++i)
      t[static_cast<std::size_t>(i)] = static_cast<float>(normal_quantile((i + 0.5) / 65536.0));
    return t;
  }();
  return table;
}

/// The camera response after exposure, from the exposed linear value e to 8 bits: the tone
/// curve (filmic, or a clamp at 1) and the display gamma in one table, indexed by sqrt(e) so
/// that it is dense where the curve is steep. Past e_max the output is 255 (the filmic curve
/// reaches 1 at e = 7.24). One table read per value instead of the curve's division.
struct ToneTable {
  static constexpr int kSize = 8192;
  ToneTable(bool filmic, double gamma)
      : e_max(filmic ? 8.f : 1.f),
        scale(static_cast<float>((kSize - 1) / std::sqrt(filmic ? 8.0 : 1.0))) {
    for (int i = 0; i < kSize; ++i) {
      const double u = static_cast<double>(i) / (kSize - 1);
      const auto e = static_cast<float>(e_max * u * u);
      const double d = filmic ? filmic_curve(e) : std::min(e, 1.f);
      lut[i] = static_cast<unsigned char>(
          std::lround(255.0 * std::pow(std::min(1.0, std::max(0.0, d)), 1.0 / gamma)));
      lut32[i] = lut[i];
    }
  }
  /// The 8-bit value of e (negative counts as 0).
  unsigned char operator()(float e) const {
    return lut[static_cast<int>(std::sqrt(std::min(std::max(e, 0.f), e_max)) * scale + 0.5f)];
  }
  float e_max, scale;
  unsigned char lut[kSize];
  std::int32_t lut32[kSize];  ///< the same values, for 32-bit gathers
};

/// What develop_rows needs.
struct DevelopParams {
  const cv::Mat* radiance;
  cv::Mat* out;
  const ToneTable* tone;
  const float* gauss;
  float gain, vig, inv_r2, shot, read;
  double cx, cy;
  bool sensor_noise;
  std::uint64_t noise_seed;
  bool avx2;         ///< run develop_values_avx2
  bool avx512;       ///< run develop_block16 (AVX-512 with VBMI)
  const float* dx2;  ///< (x - cx)^2 of every column, as float: the vignetting's x term
};

/// The exposed value of one channel to 8 bits: noise, then the tone table.
inline unsigned char develop_value(float e, float n, float shot2, float read2,
                                   const ToneTable& tone) {
  e += n * std::sqrt(shot2 * std::max(e, 0.f) + read2);
  return tone(e);
}

#if CALIBENCH_AVX2_DISPATCH
/// develop_value over `count` channel values (exposed values e[], noise draws n[]), eight at a
/// time, into out[] (RGB order). Every operation is the scalar code's, in the same order and
/// with the same NaN handling, so the bytes are identical (tested).
__attribute__((target("avx2"))) void develop_values_avx2(const float* e, const float* n, int count,
                                                         bool noise, float shot2, float read2,
                                                         const ToneTable& tone,
                                                         unsigned char* out) {
  const __m256 zero = _mm256_setzero_ps(), half = _mm256_set1_ps(0.5f);
  const __m256 s2 = _mm256_set1_ps(shot2), r2 = _mm256_set1_ps(read2);
  const __m256 e_max = _mm256_set1_ps(tone.e_max), scale = _mm256_set1_ps(tone.scale);
  int j = 0;
  for (; j + 8 <= count; j += 8) {
    __m256 v = _mm256_loadu_ps(e + j);
    if (noise) {
      // std::max(v, 0) is (v < 0 ? 0 : v): max_ps(0, v) gives the same, NaN included.
      const __m256 sd =
          _mm256_sqrt_ps(_mm256_add_ps(_mm256_mul_ps(s2, _mm256_max_ps(zero, v)), r2));
      v = _mm256_add_ps(v, _mm256_mul_ps(_mm256_loadu_ps(n + j), sd));
    }
    // std::min(std::max(v, 0), e_max): min_ps(e_max, max_ps(0, v)).
    const __m256 t = _mm256_sqrt_ps(_mm256_min_ps(e_max, _mm256_max_ps(zero, v)));
    const __m256i idx = _mm256_cvttps_epi32(_mm256_add_ps(_mm256_mul_ps(t, scale), half));
    const __m256i val = _mm256_i32gather_epi32(tone.lut32, idx, 4);
    alignas(32) std::int32_t lane[8];
    _mm256_store_si256(reinterpret_cast<__m256i*>(lane), val);
    for (int k = 0; k < 8; ++k) out[j + k] = static_cast<unsigned char>(lane[k]);
  }
  for (; j < count; ++j)
    out[j] = noise ? develop_value(e[j], n[j], shot2, read2, tone) : tone(e[j]);
}

CALIBENCH_AVX512_KERNELS_BEGIN

/// Index vectors for develop_block16: three interleaved RGB vectors to planes, and the three
/// 8-bit planes (B, G, R at bytes 0, 16, 32) back to interleaved BGR.
struct Interleave16 {
  alignas(64) std::int32_t first[3][16], second[3][16];
  alignas(64) std::uint8_t bgr[64];
  Interleave16() {
    for (int c = 0; c < 3; ++c)
      for (int j = 0; j < 16; ++j) {
        // Element 3j + c of the 48: from the first two vectors (indices 0-31 of the first
        // permutation), else from the third (16 + its index in the second permutation).
        const int e = 3 * j + c;
        first[c][j] = e < 32 ? e : 0;
        second[c][j] = e < 32 ? j : 16 + (e - 32);
      }
    for (int j = 0; j < 64; ++j) {
      const int pixel = j / 3, c = j % 3;  // output byte j: channel c of the BGR pixel
      bgr[j] = static_cast<std::uint8_t>(j < 48 ? 16 * c + pixel : 0);
    }
  }
};

/// develop_rows' work for the 16 pixels from column x of one row, in registers: exposure and
/// vignetting, the SplitMix64 draws (64-bit lanes), the noise table and tone table gathers,
/// and the BGR bytes. Every operation is the scalar code's, in the same order and with the same
/// NaN handling, so the bytes are identical (tested against the AVX2 and scalar paths).
CALIBENCH_AVX512_VBMI void develop_block16(const DevelopParams& p, const Interleave16& il,
                                           const float* in, unsigned char* o, int x,
                                           std::uint64_t row_key, float dy2, float shot2,
                                           float read2) {
  const ToneTable& tone = *p.tone;
  const __m512 a = _mm512_loadu_ps(in + 3 * x), b = _mm512_loadu_ps(in + 3 * x + 16),
               c = _mm512_loadu_ps(in + 3 * x + 32);
  // v = gain * (1 - vig * (dx^2 + dy^2) * inv_r2)
  const __m512 r2 = _mm512_add_ps(_mm512_loadu_ps(p.dx2 + x), _mm512_set1_ps(dy2));
  const __m512 v = _mm512_mul_ps(
      _mm512_set1_ps(p.gain),
      _mm512_sub_ps(_mm512_set1_ps(1.f), _mm512_mul_ps(_mm512_mul_ps(_mm512_set1_ps(p.vig), r2),
                                                       _mm512_set1_ps(p.inv_r2))));
  __m512 e[3];
  for (int ch = 0; ch < 3; ++ch) {
    const __m512 ab = _mm512_permutex2var_ps(a, _mm512_load_si512(il.first[ch]), b);
    e[ch] = _mm512_mul_ps(_mm512_permutex2var_ps(ab, _mm512_load_si512(il.second[ch]), c), v);
  }
  const __m512 zero = _mm512_setzero_ps();
  if (p.sensor_noise) {
    // splitmix64(noise_seed ^ (y << 32 | x)) for pixels x..x+7 and x+8..x+15.
    __m512i h[2];
    for (int half = 0; half < 2; ++half) {
      const __m512i cols = _mm512_add_epi64(_mm512_set1_epi64(x + 8 * half),
                                            _mm512_set_epi64(7, 6, 5, 4, 3, 2, 1, 0));
      __m512i k = _mm512_xor_si512(_mm512_set1_epi64(static_cast<long long>(row_key)), cols);
      k = _mm512_add_epi64(k, _mm512_set1_epi64(static_cast<long long>(kSplitMix64Increment)));
      k = _mm512_mullo_epi64(_mm512_xor_si512(k, _mm512_srli_epi64(k, 30)),
                             _mm512_set1_epi64(static_cast<long long>(kSplitMix64Mul1)));
      k = _mm512_mullo_epi64(_mm512_xor_si512(k, _mm512_srli_epi64(k, 27)),
                             _mm512_set1_epi64(static_cast<long long>(kSplitMix64Mul2)));
      h[half] = _mm512_xor_si512(k, _mm512_srli_epi64(k, 31));
    }
    const __m512i low16 = _mm512_set1_epi64(0xFFFF);
    const __m512 s2 = _mm512_set1_ps(shot2), rd2 = _mm512_set1_ps(read2);
    for (int ch = 0; ch < 3; ++ch) {
      // Bits 16 ch .. 16 ch + 15 of each draw, as sixteen 32-bit table indices.
      const __m256i lo = _mm512_cvtepi64_epi32(
          _mm512_and_si512(_mm512_srli_epi64(h[0], static_cast<unsigned>(16 * ch)), low16));
      const __m256i hi = _mm512_cvtepi64_epi32(
          _mm512_and_si512(_mm512_srli_epi64(h[1], static_cast<unsigned>(16 * ch)), low16));
      const __m512i idx = _mm512_inserti64x4(_mm512_castsi256_si512(lo), hi, 1);
      const __m512 n = _mm512_i32gather_ps(idx, p.gauss, 4);
      // std::max(v, 0) is (v < 0 ? 0 : v): max_ps(0, v) gives the same, NaN included.
      const __m512 sd =
          _mm512_sqrt_ps(_mm512_add_ps(_mm512_mul_ps(s2, _mm512_max_ps(zero, e[ch])), rd2));
      e[ch] = _mm512_add_ps(e[ch], _mm512_mul_ps(n, sd));
    }
  }
  const __m512 e_max = _mm512_set1_ps(tone.e_max), scale = _mm512_set1_ps(tone.scale),
               half = _mm512_set1_ps(0.5f);
  __m128i bytes[3];
  for (int ch = 0; ch < 3; ++ch) {
    // std::min(std::max(v, 0), e_max): min_ps(e_max, max_ps(0, v)).
    const __m512 t = _mm512_sqrt_ps(_mm512_min_ps(e_max, _mm512_max_ps(zero, e[ch])));
    const __m512i idx = _mm512_cvttps_epi32(_mm512_add_ps(_mm512_mul_ps(t, scale), half));
    bytes[ch] = _mm512_cvtepi32_epi8(_mm512_i32gather_epi32(idx, tone.lut32, 4));
  }
  // B, G, R at bytes 0, 16, 32, then interleaved.
  __m512i planes = _mm512_castsi128_si512(bytes[2]);
  planes = _mm512_inserti32x4(planes, bytes[1], 1);
  planes = _mm512_inserti32x4(planes, bytes[0], 2);
  const __m512i out = _mm512_permutexvar_epi8(_mm512_load_si512(il.bgr), planes);
  _mm512_mask_storeu_epi8(o + 3 * x, (__mmask64{1} << 48) - 1, out);
}
CALIBENCH_AVX512_KERNELS_END
#endif

/// Rows [y_begin, y_end) of develop(): exposure, vignetting, noise, tone curve, 8 bits (BGR).
/// Per row, the exposed values and the noise draws go into two row buffers (scalar: one
/// SplitMix64 per pixel), then noise and tone curve run over them, eight values at a time on
/// AVX2 machines (develop_values_avx2), and the bytes are written in BGR order. Compiled for
/// AVX2 + FMA too (CALIBENCH_CLONES; no FMA contraction, so the same bits).
CALIBENCH_CLONES
void develop_rows(const DevelopParams& p, int y_begin, int y_end) {
  const cv::Mat& radiance = *p.radiance;
  const int W = radiance.cols;
  const ToneTable& tone = *p.tone;
  const float* gauss = p.gauss;
  const float shot2 = p.shot * p.shot, read2 = p.read * p.read;
  std::vector<float> exposed(3 * static_cast<std::size_t>(W)), noise(exposed.size());
  std::vector<unsigned char> rgb(exposed.size());
#if CALIBENCH_AVX2_DISPATCH
  static const Interleave16 interleave;
#endif
  for (int y = y_begin; y < y_end; ++y) {
    const float* in = radiance.ptr<float>(y);
    unsigned char* o = p.out->ptr<unsigned char>(y);
    const float dy = static_cast<float>(y - p.cy);
    int x_begin = 0;  // the columns before it are done
#if CALIBENCH_AVX2_DISPATCH
    if (p.avx512) {
      const std::uint64_t row_key = p.noise_seed ^ (static_cast<std::uint64_t>(y) << 32);
      for (; x_begin + 16 <= W; x_begin += 16)
        develop_block16(p, interleave, in, o, x_begin, row_key, dy * dy, shot2, read2);
      if (x_begin == W) continue;
    }
#endif
    for (int x = x_begin; x < W; ++x) {
      const float dx = static_cast<float>(x - p.cx);
      const float v = p.gain * (1.f - p.vig * (dx * dx + dy * dy) * p.inv_r2);
      for (int c = 0; c < 3; ++c) exposed[3 * x + c] = in[3 * x + c] * v;
      if (p.sensor_noise) {
        const std::uint64_t h = splitmix64(
            p.noise_seed ^ (static_cast<std::uint64_t>(y) << 32 | static_cast<std::uint64_t>(x)));
        noise[3 * x] = gauss[h & 0xFFFFu];
        noise[3 * x + 1] = gauss[(h >> 16) & 0xFFFFu];
        noise[3 * x + 2] = gauss[(h >> 32) & 0xFFFFu];
      }
    }
#if CALIBENCH_AVX2_DISPATCH
    const std::size_t j0 = 3 * static_cast<std::size_t>(x_begin);
    if (p.avx2) {
      develop_values_avx2(exposed.data() + j0, noise.data() + j0, 3 * (W - x_begin), p.sensor_noise,
                          shot2, read2, tone, rgb.data() + j0);
    } else
#else
    const std::size_t j0 = 3 * static_cast<std::size_t>(x_begin);
#endif
        if (p.sensor_noise) {
      for (std::size_t j = j0; j < exposed.size(); ++j)
        rgb[j] = develop_value(exposed[j], noise[j], shot2, read2, tone);
    } else {
      for (std::size_t j = j0; j < exposed.size(); ++j) rgb[j] = tone(exposed[j]);
    }
    for (int x = x_begin; x < W; ++x) {  // BGR output order
      o[3 * x] = rgb[3 * x + 2];
      o[3 * x + 1] = rgb[3 * x + 1];
      o[3 * x + 2] = rgb[3 * x];
    }
  }
}

// Vignetting: brightness falls with the squared distance from the principal point, by
// `vignetting_strength` at the farthest image corner (a smooth stand-in for cos^4): the factor
// is 1 - strength * r^2 * inv_r2.
struct Vignetting {
  double strength, inv_r2;
};
Vignetting vignetting_of(const CameraModel& camera, int W, int H, const RenderSettings& s) {
  const double far_x = std::max(camera.cx + 0.5, W - 0.5 - camera.cx);
  const double far_y = std::max(camera.cy + 0.5, H - 0.5 - camera.cy);
  return {s.vignetting ? s.vignetting_strength : 0.0, 1.0 / (far_x * far_x + far_y * far_y)};
}

// The stops an auto-exposing camera picks (RenderSettings::auto_exposure): in exposure_ev +-
// auto_exposure_range_ev, those whose noise-free image (vignetting and tone curve included) has
// the mean grey level auto_exposure_target, by bisection on every 4th pixel of every 4th row
// (the mean grey level does not fall as the exposure grows).
double metered_exposure_ev(const cv::Mat& radiance, const CameraModel& camera,
                           const RenderSettings& s, const ToneTable& tone) {
  const Vignetting vig = vignetting_of(camera, radiance.cols, radiance.rows, s);
  std::vector<float> samples;  // radiance x vignetting, RGB
  for (int y = 2; y < radiance.rows; y += 4) {
    const auto* row = radiance.ptr<cv::Vec3f>(y);
    for (int x = 2; x < radiance.cols; x += 4) {
      const double dx = x - camera.cx, dy = y - camera.cy;
      const auto v = static_cast<float>(1.0 - vig.strength * (dx * dx + dy * dy) * vig.inv_r2);
      for (int c = 0; c < 3; ++c) samples.push_back(row[x][c] * v);
    }
  }
  if (samples.empty()) return s.exposure_ev;
  const auto mean_grey = [&](double ev) {
    const auto g = static_cast<float>(std::exp2(ev));
    double sum = 0;
    for (std::size_t i = 0; i < samples.size(); i += 3)  // Rec. 601 luma of the 8-bit RGB
      sum += 0.299 * tone(g * samples[i]) + 0.587 * tone(g * samples[i + 1]) +
             0.114 * tone(g * samples[i + 2]);
    return sum / static_cast<double>(samples.size() / 3);
  };
  double lo = s.exposure_ev - s.auto_exposure_range_ev, hi = s.exposure_ev + s.auto_exposure_range_ev;
  if (mean_grey(lo) >= s.auto_exposure_target) return lo;
  if (mean_grey(hi) <= s.auto_exposure_target) return hi;
  for (int i = 0; i < 24; ++i) {  // 4 stops / 2^24: far below what 8 bits can show
    const double mid = 0.5 * (lo + hi);
    (mean_grey(mid) < s.auto_exposure_target ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

double metered_exposure_ev(const cv::Mat& radiance, const CameraModel& camera,
                           const RenderSettings& settings) {
  if (radiance.type() != CV_32FC3) throw Error("metered_exposure_ev: expected CV_32FC3 radiance");
  const ToneTable tone(settings.filmic, settings.gamma);
  return metered_exposure_ev(radiance, camera, settings, tone);
}

cv::Mat develop(const cv::Mat& radiance_in, const CameraModel& camera, const RenderSettings& s,
                std::uint64_t noise_seed, int threads) {
  cv::Mat out;
  develop(radiance_in, camera, s, noise_seed, out, threads);
  return out;
}

void develop(const cv::Mat& radiance_in, const CameraModel& camera, const RenderSettings& s,
             std::uint64_t noise_seed, cv::Mat& out, int threads) {
  if (radiance_in.type() != CV_32FC3) throw Error("develop: expected a CV_32FC3 radiance image");
  cv::Mat radiance;  // a new buffer when blurred: the caller's radiance stays as it was
  if (s.defocus_blur && s.defocus_sigma_px > 0) {
    const int half = static_cast<int>(std::ceil(3.0 * s.defocus_sigma_px));
    cv::GaussianBlur(radiance_in, radiance, cv::Size(2 * half + 1, 2 * half + 1),
                     s.defocus_sigma_px, s.defocus_sigma_px, cv::BORDER_REFLECT);
  } else {
    radiance = radiance_in;
  }
  const int W = radiance.cols, H = radiance.rows;
  out.create(H, W, CV_8UC3);
  const ToneTable tone(s.filmic, s.gamma);
  // Metered on the blurred radiance, which is what reaches the sensor.
  const double ev = s.auto_exposure ? metered_exposure_ev(radiance, camera, s, tone) : s.exposure_ev;
  const float gain = static_cast<float>(std::exp2(ev + s.exposure_compensation_ev));
  const std::vector<float>& gauss = gaussian_table();
  const Vignetting vignetting = vignetting_of(camera, W, H, s);
  const auto vig = static_cast<float>(vignetting.strength);
  const auto inv_r2 = static_cast<float>(vignetting.inv_r2);
  const float shot = static_cast<float>(s.shot_noise), read = static_cast<float>(s.read_noise);
  // (x - cx)^2 of each column as develop_rows computes it, for the 16-pixel blocks.
  std::vector<float> dx2(static_cast<std::size_t>(W));
  for (int x = 0; x < W; ++x) {
    const float dx = static_cast<float>(x - camera.cx);
    dx2[static_cast<std::size_t>(x)] = dx * dx;
  }
  const DevelopParams p{&radiance, &out,           &tone,      gauss.data(), gain,
                        vig,       inv_r2,         shot,       read,         camera.cx,
                        camera.cy, s.sensor_noise, noise_seed, use_avx2(),   use_avx512_vbmi(),
                        dx2.data()};
  // One contiguous block of rows per worker (noise is a function of seed and pixel, so the
  // split does not change the image).
  const int n = parallel_workers(static_cast<std::size_t>(H), std::max(1, threads));
  parallel_for(static_cast<std::size_t>(n), n, [&](std::size_t t, int) {
    const int i = static_cast<int>(t);
    develop_rows(p, H * i / n, H * (i + 1) / n);
  });
}

}  // namespace calibench::render
