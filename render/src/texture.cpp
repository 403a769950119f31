#include "calibench/render/texture.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/simd.hpp"

namespace calibench::render {

using Eigen::Vector3f;

namespace {

inline std::uint32_t hash(std::uint32_t x) {
  // lowbias32 (Chris Wellons): a well-mixed 32-bit integer hash.
  x ^= x >> 16;
  x *= 0x7feb352dU;
  x ^= x >> 15;
  x *= 0x846ca68bU;
  x ^= x >> 16;
  return x;
}
inline std::uint32_t hash(std::int32_t a, std::int32_t b, std::uint32_t seed) {
  return hash(static_cast<std::uint32_t>(a) ^ hash(static_cast<std::uint32_t>(b) ^ hash(seed)));
}
inline std::uint32_t hash(std::int32_t a, std::int32_t b, std::int32_t c, std::uint32_t seed) {
  return hash(static_cast<std::uint32_t>(c) ^ hash(a, b, seed));
}
inline float unit(std::uint32_t h) {
  return static_cast<float>(h >> 8) * (1.0f / 16777216.0f);
}
inline float smooth(float t) {
  return t * t * (3.f - 2.f * t);
}
inline float lerp(float a, float b, float t) {
  return a + (b - a) * t;
}
inline float fract(float x) {
  return x - std::floor(x);
}
inline float saturate(float x) {
  return std::min(1.f, std::max(0.f, x));
}
inline float smoothstep(float e0, float e1, float x) {
  return smooth(saturate((x - e0) / (e1 - e0)));
}
inline Vector3f mix(const Vector3f& a, const Vector3f& b, float t) {
  return a + (b - a) * t;
}

/// 1 when features of `size` metres are resolved, fading to 0 when the pixel is larger.
inline float detail(float size, float footprint) {
  return footprint <= 0.f ? 1.f : saturate(2.f - 2.f * footprint / size);
}

/// Surface coordinates: (along-wall, height) on walls, (x, y) on floors and roofs.
inline Eigen::Vector2f surface_coords(const SurfacePoint& sp) {
  const Vector3f& n = sp.normal;
  if (is_floor(n.z())) return {sp.position.x(), sp.position.y()};
  return {along_wall(sp.position.x(), sp.position.y(), n.x(), n.y()), sp.position.z()};
}

/// Projection along the dominant normal axis, with a consistent orientation per axis.
inline Eigen::Vector2f axis_coords(const SurfacePoint& sp) {
  const Vector3f a = sp.normal.cwiseAbs();
  const Vector3f& p = sp.position;
  if (a.x() >= a.y() && a.x() >= a.z()) return {p.y(), p.z()};
  if (a.y() >= a.z()) return {p.x(), p.z()};
  return {p.x(), p.y()};
}

Vector3f jitter_colour(const Vector3f& c, std::uint32_t seed, float amount) {
  const float r = unit(hash(seed * 3u + 1u)) - 0.5f;
  const float g = unit(hash(seed * 3u + 2u)) - 0.5f;
  const float v = unit(hash(seed * 3u + 3u)) - 0.5f;
  Vector3f out = c * (1.f + amount * v);
  out.x() *= 1.f + 0.5f * amount * r;
  out.z() *= 1.f + 0.5f * amount * g;
  return out.cwiseMax(0.f).cwiseMin(1.f);
}

// The patterns below that use fbm take its value (`noise`) from the caller, who asked for it
// with fbm_query; the query and the pattern must agree on the arguments.

bool is_roof(const SurfacePoint& sp) {
  return is_floor(sp.normal.z());
}

Texture::FacadeLayout facade_layout(const Texture& t) {
  const float scale = std::max(0.2f, t.scale_m);
  Texture::FacadeLayout f;
  f.style = hash(t.seed);
  f.floor_h = 3.1f * scale * (0.92f + 0.16f * unit(f.style));
  f.bay_w = (2.2f + 1.2f * unit(hash(f.style + 1u))) * scale;
  f.offset = f.bay_w * unit(hash(f.style + 2u));
  f.wall = jitter_colour(t.albedo, t.seed, 0.15f);  // plaster or brick
  return f;
}

CALIBENCH_CLONES
Vector3f facade(const Texture& t, const SurfacePoint& sp, float noise) {
  const float fp = sp.footprint_m;
  if (is_roof(sp))  // roof or floor slab: tar paper / gravel
    return Vector3f(0.11f, 0.105f, 0.10f) * (0.8f + 0.4f * noise);
  const Eigen::Vector2f q = surface_coords(sp);
  const float s = q.x(), h = q.y();
  const float scale = std::max(0.2f, t.scale_m);
  const Texture::FacadeLayout layout = t.facade ? *t.facade : facade_layout(t);
  const std::uint32_t style = layout.style;
  const float floor_h = layout.floor_h, bay_w = layout.bay_w, offset = layout.offset;

  // Wall with large-scale stains.
  Vector3f wall = layout.wall;
  wall *= 0.86f + 0.26f * noise;
  if (style & 1u) {  // brick courses: 0.075 m rows, 0.24 m bricks with running bond
    const float k = detail(0.075f, fp);
    if (k > 0.f) {
      const float row = h / 0.075f;
      const float col = s / 0.24f + 0.5f * std::floor(row);
      const float mortar = std::max(1.f - smoothstep(0.0f, 0.12f, fract(row)),
                                    1.f - smoothstep(0.0f, 0.05f, fract(col)));
      const float brick = unit(hash(static_cast<std::int32_t>(std::floor(col)),
                                    static_cast<std::int32_t>(std::floor(row)), t.seed));
      wall =
          mix(wall * (0.85f + 0.3f * brick * k), Vector3f(0.55f, 0.53f, 0.5f), 0.6f * mortar * k);
    }
  }

  if (h < 0.35f) return wall * 0.55f;  // plinth, dirtier
  if (!t.windows) return wall;
  const float level = std::floor(h / floor_h);
  const float fh = h / floor_h - level;
  const float fs = fract((s + offset) / bay_w);
  const std::int32_t bay = static_cast<std::int32_t>(std::floor((s + offset) / bay_w));
  // Cornice band at every floor line: a darker stripe with a light top edge.
  if (level >= 1 && fh < 0.04f) return wall * 0.7f;
  if (level >= 1 && fh < 0.06f) return (wall * 1.15f).cwiseMin(1.f);

  const bool ground = level < 1;
  // Window (or shop front on the ground floor) in the middle of each bay.
  const float w0 = ground ? 0.12f : 0.26f, w1 = ground ? 0.88f : 0.74f;
  const float h0 = ground ? 0.16f : 0.30f, h1 = ground ? 0.82f : 0.80f;
  const float frame = 0.07f * scale / bay_w;  // frame width in bay units
  const float frame_h = 0.07f * scale / floor_h;
  if (fs > w0 - frame && fs < w1 + frame && fh > h0 - frame_h && fh < h1 + frame_h) {
    const bool inner = fs > w0 && fs < w1 && fh > h0 && fh < h1;
    if (!inner) return Vector3f(0.62f, 0.6f, 0.56f) * (style & 2u ? 0.35f : 1.0f);
    // Glass: dark with a sky reflection that brightens toward the top; some windows lit or
    // curtained. A mullion splits upper windows in two.
    const std::uint32_t wh = hash(bay, static_cast<std::int32_t>(level), t.seed);
    if (!ground && std::abs((fs - 0.5f * (w0 + w1)) / (w1 - w0)) < 0.03f)
      return Vector3f(0.55f, 0.54f, 0.5f);
    const float v = (fh - h0) / (h1 - h0);
    Vector3f glass = t.albedo2 + Vector3f(0.05f, 0.07f, 0.10f) * (0.4f + v);
    const float kind = unit(wh);
    if (kind < 0.18f)
      glass = mix(glass, Vector3f(0.5f, 0.42f, 0.3f), 0.6f);  // curtain
    else if (kind > 0.9f)
      glass = Vector3f(0.02f, 0.02f, 0.025f);  // open, dark
    return glass;
  }
  // Sill shadow just below upper windows.
  if (!ground && fs > w0 && fs < w1 && fh > h0 - 0.05f && fh < h0 - frame_h) return wall * 0.6f;
  return wall;
}

CALIBENCH_CLONES
Vector3f asphalt(const Texture& t, const SurfacePoint& sp, float noise) {
  const float fp = sp.footprint_m;
  const Eigen::Vector2f q = surface_coords(sp);
  float v = 0.78f + 0.44f * noise;
  // Repaired patches: large dark blotches.
  const float patch = value_noise(q.x() * 0.08f, q.y() * 0.08f, t.seed + 5u);
  if (patch > 0.72f) v *= 0.78f;
  // Aggregate: light and dark stones at ~2 cm, faded out when the pixel is coarser.
  const float k = detail(0.02f, fp);
  if (k > 0.f) {
    const float stone =
        unit(hash(static_cast<std::int32_t>(std::floor(q.x() * 50.f)),
                  static_cast<std::int32_t>(std::floor(q.y() * 50.f)), t.seed + 9u));
    v *= 1.f + k * 0.5f * (stone - 0.5f);
  }
  return t.albedo * v;
}

CALIBENCH_CLONES
Vector3f concrete(const Texture& t, const SurfacePoint& sp, float noise) {
  const float fp = sp.footprint_m;
  const Eigen::Vector2f q = surface_coords(sp);
  const float slab = std::max(0.3f, t.scale_m);
  Vector3f c = t.albedo * (0.84f + 0.3f * noise);
  // Slab joints, 2 cm wide.
  const float k = detail(0.02f, fp);
  const float jx = fract(q.x() / slab), jy = fract(q.y() / slab);
  const float joint = 0.02f / slab;
  if (k > 0.f && (jx < joint || jy < joint)) c *= 1.f - 0.45f * k;
  // Per-slab tone.
  c *= 0.93f + 0.14f * unit(hash(static_cast<std::int32_t>(std::floor(q.x() / slab)),
                                 static_cast<std::int32_t>(std::floor(q.y() / slab)), t.seed));
  return c;
}

CALIBENCH_CLONES
Vector3f foliage(const Texture& t, const SurfacePoint& sp) {
  const float fp = sp.footprint_m;
  const Vector3f& p = sp.position;
  // Leaf clumps: 3D noise at two scales; gaps between clumps are deep shadow.
  const float clump = value_noise(p.x() * 2.2f, p.y() * 2.2f, p.z() * 2.2f, t.seed);
  const float fine =
      detail(0.12f, fp) * (value_noise(p.x() * 9.f, p.y() * 9.f, p.z() * 9.f, t.seed + 3u) - 0.5f);
  const float v = saturate(clump + 0.35f * fine);
  const Vector3f dark(0.018f, 0.035f, 0.012f), light(0.11f, 0.19f, 0.045f);
  Vector3f c = mix(dark, light, smoothstep(0.25f, 0.85f, v));
  // Tint by the material colour (relative to a neutral green) for species variety.
  const Vector3f tint = t.albedo.cwiseQuotient(Vector3f(0.1f, 0.2f, 0.05f)).cwiseMin(3.f);
  return c.cwiseProduct(tint).cwiseMin(1.f);
}

CALIBENCH_CLONES
Vector3f bark(const Texture& t, const SurfacePoint& sp) {
  const Vector3f& p = sp.position;
  const float ang = std::atan2(sp.normal.y(), sp.normal.x());
  const float stripes = value_noise(ang * 6.f, p.z() * 1.5f, t.seed);
  const float fine =
      detail(0.05f, sp.footprint_m) * (value_noise(ang * 30.f, p.z() * 12.f, t.seed + 1u) - 0.5f);
  return t.albedo * (0.6f + 0.6f * stripes + 0.3f * fine);
}

CALIBENCH_CLONES
Vector3f lane_marking(const Texture& t, const SurfacePoint& sp, float noise) {
  const float fp = sp.footprint_m;
  const Eigen::Vector2f q = surface_coords(sp);
  Vector3f paint = t.albedo * (0.88f + 0.12f * noise);
  // Worn spots where tyres cross the paint show the asphalt below.
  const float wear = value_noise(q.x() * 3.f, q.y() * 3.f, t.seed + 11u);
  const float k = detail(0.1f, fp);
  if (wear > 0.75f) paint = mix(paint, Vector3f(0.1f, 0.1f, 0.1f), 0.7f * k);
  return paint;
}

Vector3f checker(const Texture& t, const SurfacePoint& sp) {
  const Eigen::Vector2f q = axis_coords(sp) / std::max(1e-6f, t.scale_m);
  const long parity = static_cast<long>(std::floor(q.x())) + static_cast<long>(std::floor(q.y()));
  return (parity & 1L) ? t.albedo2 : t.albedo;
}

Vector3f image(const Texture& t, const SurfacePoint& sp) {
  if (!t.image) return t.albedo;
  Eigen::Vector2f q;
  if (sp.has_uv) {
    q = sp.uv;
  } else {
    q = axis_coords(sp) / std::max(1e-6f, t.scale_m);
    q.y() = -q.y();  // image rows grow downward, world height upward
  }
  return t.image->sample(q.x(), q.y()).cwiseProduct(t.albedo * 2.0f).cwiseMin(1.f);
}

}  // namespace

std::string to_string(Pattern p) {
  switch (p) {
    case Pattern::kPlain:
      return "plain";
    case Pattern::kChecker:
      return "checker";
    case Pattern::kFacade:
      return "facade";
    case Pattern::kAsphalt:
      return "asphalt";
    case Pattern::kConcrete:
      return "concrete";
    case Pattern::kFoliage:
      return "foliage";
    case Pattern::kBark:
      return "bark";
    case Pattern::kLaneMarking:
      return "lane";
    case Pattern::kImage:
      return "image";
  }
  return "plain";
}

Pattern parse_pattern(const std::string& name) {
  for (Pattern p :
       {Pattern::kPlain, Pattern::kChecker, Pattern::kFacade, Pattern::kAsphalt, Pattern::kConcrete,
        Pattern::kFoliage, Pattern::kBark, Pattern::kLaneMarking, Pattern::kImage})
    if (to_string(p) == name) return p;
  throw ConfigError(fmt::format(
      "unknown texture '{}': expected plain, checker, facade, asphalt, concrete, foliage, bark, "
      "lane or an image file",
      name));
}

std::shared_ptr<const ImageTexture> ImageTexture::load(const std::filesystem::path& path) {
  cv::Mat bgr = cv::imread(path.string(), cv::IMREAD_COLOR);
  if (bgr.empty()) throw DataError(path.string(), "cannot read the texture image");
  cv::Mat rgb, lin;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  rgb.convertTo(lin, CV_32FC3, 1.0 / 255.0);
  cv::pow(lin, 2.2, lin);  // sRGB to linear (gamma approximation)
  return std::make_shared<const ImageTexture>(lin);
}

ImageTexture::ImageTexture(cv::Mat linear_rgb) : image_(std::move(linear_rgb)) {
  if (image_.empty() || image_.type() != CV_32FC3)
    throw Error("ImageTexture: expected a non-empty CV_32FC3 image");
}

Eigen::Vector3f ImageTexture::sample(float u, float v) const {
  const float x = fract(u) * image_.cols - 0.5f, y = fract(v) * image_.rows - 0.5f;
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const float ax = x - x0, ay = y - y0;
  auto at = [&](int xi, int yi) {
    xi = (xi % image_.cols + image_.cols) % image_.cols;
    yi = (yi % image_.rows + image_.rows) % image_.rows;
    const cv::Vec3f& c = image_.at<cv::Vec3f>(yi, xi);
    return Vector3f(c[0], c[1], c[2]);
  };
  return mix(mix(at(x0, y0), at(x0 + 1, y0), ax), mix(at(x0, y0 + 1), at(x0 + 1, y0 + 1), ax), ay);
}

namespace {

/// Values at the lattice points of 2D value noise: a 256 x 256 table of hash values, shifted
/// by a per-seed offset. Four table reads per sample instead of seven hashes (textures are the
/// largest part of shading). The pattern repeats every 256 lattice cells, 30 m or more at the
/// finest octave of any texture here, and octaves of one fbm use different offsets.
struct Lattice {
  static constexpr std::uint32_t kSize = 256;
  float value[kSize * kSize];
  Lattice() {
    for (std::uint32_t i = 0; i < kSize * kSize; ++i) value[i] = unit(hash(i ^ 0x5bd1e995u));
  }
};
const Lattice kLattice;

inline float lattice_noise(float x, float y, std::uint32_t seed) {
  constexpr std::uint32_t m = Lattice::kSize - 1;
  const float fx = std::floor(x), fy = std::floor(y);
  const std::uint32_t h = hash(seed);
  const auto ix = static_cast<std::uint32_t>(static_cast<std::int32_t>(fx)) + (h & m);
  const auto iy = static_cast<std::uint32_t>(static_cast<std::int32_t>(fy)) + ((h >> 8) & m);
  const float tx = smooth(x - fx), ty = smooth(y - fy);
  const float* r0 = kLattice.value + (iy & m) * Lattice::kSize;
  const float* r1 = kLattice.value + ((iy + 1u) & m) * Lattice::kSize;
  const std::uint32_t x0 = ix & m, x1 = (ix + 1u) & m;
  return lerp(lerp(r0[x0], r0[x1], tx), lerp(r1[x0], r1[x1], tx), ty);
}

}  // namespace

CALIBENCH_CLONES
float value_noise(float x, float y, std::uint32_t seed) {
  return lattice_noise(x, y, seed);
}

// 3D noise hashes its lattice, hash(ix, iy, iz, seed), with the inner hashes shared between
// corners.
CALIBENCH_CLONES
float value_noise(float x, float y, float z, std::uint32_t seed) {
  const float fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
  const auto ix = static_cast<std::uint32_t>(static_cast<std::int32_t>(fx));
  const auto iy = static_cast<std::uint32_t>(static_cast<std::int32_t>(fy));
  const auto iz = static_cast<std::uint32_t>(static_cast<std::int32_t>(fz));
  const float tx = smooth(x - fx), ty = smooth(y - fy), tz = smooth(z - fz);
  const std::uint32_t hs = hash(seed);
  const std::uint32_t hy0 = hash(iy ^ hs), hy1 = hash((iy + 1u) ^ hs);
  const std::uint32_t h00 = hash(ix ^ hy0), h10 = hash((ix + 1u) ^ hy0);
  const std::uint32_t h01 = hash(ix ^ hy1), h11 = hash((ix + 1u) ^ hy1);
  float v[2];
  for (std::uint32_t k = 0; k < 2; ++k) {
    const std::uint32_t zk = iz + k;
    const float a = unit(hash(zk ^ h00)), b = unit(hash(zk ^ h10));
    const float c = unit(hash(zk ^ h01)), d = unit(hash(zk ^ h11));
    v[k] = lerp(lerp(a, b, tx), lerp(c, d, tx), ty);
  }
  return lerp(v[0], v[1], tz);
}

CALIBENCH_CLONES
float fbm(float x, float y, int octaves, float footprint, std::uint32_t seed) {
  float sum = 0.f, norm = 0.f, amp = 0.5f, freq = 1.f;
  for (int i = 0; i < octaves; ++i) {
    // detail(1 / freq, footprint) without the two divisions.
    const float k = footprint <= 0.f ? 1.f : saturate(2.f - 2.f * footprint * freq);
    if (k <= 0.f) break;
    sum +=
        amp * k * (lattice_noise(x * freq, y * freq, seed + static_cast<std::uint32_t>(i)) - 0.5f);
    norm += amp;
    amp *= 0.5f;
    freq *= 2.03f;
  }
  return norm > 0.f ? 0.5f + sum / norm : 0.5f;
}

void prepare(Texture& t) {
  t.facade.reset();
  if (t.pattern == Pattern::kFacade) t.facade = facade_layout(t);
}

FbmRule fbm_rule(const Texture& t) {
  // The facade's walls at 0.6 (seed + 17) and its roofs at 1, asphalt 0.35, concrete 0.8,
  // lane paint 2; the other patterns ask for no noise.
  FbmRule r;
  const auto both = [&](float scale, int octaves) { r.wall = r.floor = {scale, octaves, t.seed}; };
  switch (t.pattern) {
    case Pattern::kFacade:
      r.wall = {0.6f, 4, t.seed + 17u};
      r.floor = {1.f, 3, t.seed};
      break;
    case Pattern::kAsphalt:
      both(0.35f, 5);
      break;
    case Pattern::kConcrete:
      both(0.8f, 4);
      break;
    case Pattern::kLaneMarking:
      both(2.f, 3);
      break;
    default:
      break;
  }
  return r;
}

void fbm_query(const Texture& t, const SurfacePoint& sp, FbmQuery& query) {
  const FbmRule rule = fbm_rule(t);
  const FbmRule::Side& side = is_roof(sp) ? rule.floor : rule.wall;
  if (side.octaves == 0) {
    query = FbmQuery{};
    return;
  }
  const Eigen::Vector2f q = surface_coords(sp);
  query.x = q.x() * side.scale;  // x * 1 is x, bit for bit
  query.y = q.y() * side.scale;
  query.footprint = sp.footprint_m;
  query.octaves = side.octaves;
  query.seed = side.seed;
}

CALIBENCH_CLONES
Eigen::Vector3f evaluate(const Texture& t, const SurfacePoint& sp, float noise) {
  switch (t.pattern) {
    case Pattern::kPlain:
      return t.albedo;
    case Pattern::kChecker:
      return checker(t, sp);
    case Pattern::kFacade:
      return facade(t, sp, noise);
    case Pattern::kAsphalt:
      return asphalt(t, sp, noise);
    case Pattern::kConcrete:
      return concrete(t, sp, noise);
    case Pattern::kFoliage:
      return foliage(t, sp);
    case Pattern::kBark:
      return bark(t, sp);
    case Pattern::kLaneMarking:
      return lane_marking(t, sp, noise);
    case Pattern::kImage:
      return image(t, sp);
  }
  return t.albedo;
}

Eigen::Vector3f evaluate(const Texture& t, const SurfacePoint& sp) {
  FbmQuery q;
  fbm_query(t, sp, q);
  return evaluate(t, sp, q.octaves > 0 ? fbm(q.x, q.y, q.octaves, q.footprint, q.seed) : 0.f);
}

#if CALIBENCH_AVX2_DISPATCH
namespace {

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
  const __m256i m = _mm256_set1_epi32(Lattice::kSize - 1);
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
  const __m256i m = _mm256_set1_epi32(Lattice::kSize - 1), one = _mm256_set1_epi32(1);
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
  const __m512i m = _mm512_set1_epi32(Lattice::kSize - 1);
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
  const __m512i m = _mm512_set1_epi32(Lattice::kSize - 1), one = _mm512_set1_epi32(1);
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
