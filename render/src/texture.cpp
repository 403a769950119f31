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

/// A modulation factor whose neutral value is `mean`, its deviation from it scaled by the
/// texture's contrast and kept non-negative (contrast 1: the factor itself, bit for bit).
inline float vary(float factor, float mean, float contrast) {
  return contrast == 1.f ? factor : std::max(0.f, mean + contrast * (factor - mean));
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
  f.wall = jitter_colour(t.albedo, t.seed, 0.15f * t.contrast);  // plaster or brick
  return f;
}

CALIBENCH_CLONES
Vector3f facade(const Texture& t, const SurfacePoint& sp, float noise) {
  const float fp = sp.footprint_m;
  const float c = t.contrast;
  if (is_roof(sp))  // roof or floor slab: tar paper / gravel
    return Vector3f(0.11f, 0.105f, 0.10f) * vary(0.8f + 0.4f * noise, 1.f, c);
  const Eigen::Vector2f q = surface_coords(sp);
  const float s = q.x(), h = q.y();
  const float scale = std::max(0.2f, t.scale_m);
  const Texture::FacadeLayout layout = t.facade ? *t.facade : facade_layout(t);
  const std::uint32_t style = layout.style;
  const float floor_h = layout.floor_h, bay_w = layout.bay_w, offset = layout.offset;

  // Wall with large-scale stains.
  Vector3f wall = layout.wall;
  wall *= vary(0.86f + 0.26f * noise, 1.f, c);
  if (style & 1u) {  // brick courses: 0.075 m rows, 0.24 m bricks with running bond
    const float k = detail(0.075f, fp);
    if (k > 0.f) {
      const float row = h / 0.075f;
      const float col = s / 0.24f + 0.5f * std::floor(row);
      const float mortar = std::max(1.f - smoothstep(0.0f, 0.12f, fract(row)),
                                    1.f - smoothstep(0.0f, 0.05f, fract(col)));
      const float brick = unit(hash(static_cast<std::int32_t>(std::floor(col)),
                                    static_cast<std::int32_t>(std::floor(row)), t.seed));
      wall = mix(wall * vary(0.85f + 0.3f * brick * k, 1.f, c), Vector3f(0.55f, 0.53f, 0.5f),
                 0.6f * mortar * k);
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
  const float c = t.contrast * t.wear;  // x 1 is the contrast itself, bit for bit
  float v = vary(0.78f + 0.44f * noise, 1.f, c);
  // Repaired patches: large dark blotches.
  const float patch = value_noise(q.x() * 0.08f, q.y() * 0.08f, t.seed + 5u);
  if (patch > 0.72f) v *= 0.78f;
  // Aggregate: light and dark stones at ~2 cm, faded out when the pixel is coarser.
  const float k = detail(0.02f, fp);
  if (k > 0.f) {
    const float stone =
        unit(hash(static_cast<std::int32_t>(std::floor(q.x() * 50.f)),
                  static_cast<std::int32_t>(std::floor(q.y() * 50.f)), t.seed + 9u));
    v *= vary(1.f + k * 0.5f * (stone - 0.5f), 1.f, c);
  }
  if (t.detail > 0.f) {
    // Wear (texture detail): coarse chippings, light stones of ~8 cm where the binder has worn
    // off (weighted by the road's wear too), and the dark lines of sealed cracks, at the scales
    // that stay visible along the road.
    const float kc = detail(1.f / 6.f, fp);
    if (kc > 0.f) {
      const float speck =
          smoothstep(0.55f, 0.68f, value_noise(q.x() * 12.f, q.y() * 12.f, t.seed + 21u));
      v *= std::max(0.f, 1.f + kc * 1.5f * t.detail * t.wear * (speck - 0.25f));
    }
    // The sealed cracks are bands of bitumen a few centimetres wide, fading out between pixels
    // of 7.5 and 15 cm on the road (issue #27: half as wide and gone at 5 cm pixels, they were
    // seen only in the first metres; KITTI's roads show them far along).
    const float kr = detail(0.15f, fp);
    if (kr > 0.f) {
      const float crack = value_noise(q.x() * 1.2f, q.y() * 1.2f, t.seed + 23u) - 0.5f;
      const float line = 1.f - smoothstep(0.f, 0.05f, std::abs(crack));
      v *= std::max(0.f, 1.f - kr * 0.6f * t.detail * line);
    }
  }
  return t.albedo * v;
}

CALIBENCH_CLONES
Vector3f concrete(const Texture& t, const SurfacePoint& sp, float noise) {
  const float fp = sp.footprint_m;
  const Eigen::Vector2f q = surface_coords(sp);
  const float slab = std::max(0.3f, t.scale_m);
  const float ct = t.contrast;
  Vector3f c = t.albedo * vary(0.84f + 0.3f * noise, 1.f, ct);
  // Slab joints, 2 cm wide.
  const float k = detail(0.02f, fp);
  const float jx = fract(q.x() / slab), jy = fract(q.y() / slab);
  const float joint = 0.02f / slab;
  if (k > 0.f && (jx < joint || jy < joint)) c *= vary(1.f - 0.45f * k, 1.f, ct);
  // Per-slab tone.
  const float tone = unit(hash(static_cast<std::int32_t>(std::floor(q.x() / slab)),
                               static_cast<std::int32_t>(std::floor(q.y() / slab)), t.seed));
  c *= vary(0.93f + 0.14f * tone, 1.f, ct);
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
  // Texture detail adds single leaves (5.5 cm) between lit leaves and the gaps.
  const float leaf =
      t.detail > 0.f
          ? t.detail * detail(0.06f, fp) *
                (value_noise(p.x() * 18.f, p.y() * 18.f, p.z() * 18.f, t.seed + 4u) - 0.5f)
          : 0.f;
  // Contrast weights the leaf-scale noise and steepens the step from gap to lit leaf (the
  // clump value stretched about the step's middle, 0.55).
  const float v = saturate(clump + 0.35f * t.contrast * fine + leaf);
  const float vc = t.contrast == 1.f ? v : 0.55f + t.contrast * (v - 0.55f);
  const Vector3f dark(0.018f, 0.035f, 0.012f), light(0.11f, 0.19f, 0.045f);
  Vector3f c = mix(dark, light, smoothstep(0.25f, 0.85f, vc));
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
  return t.albedo * vary(0.6f + 0.6f * stripes + 0.3f * fine, 0.9f, t.contrast);
}

CALIBENCH_CLONES
Vector3f lane_marking(const Texture& t, const SurfacePoint& sp, float noise) {
  const float fp = sp.footprint_m;
  const Eigen::Vector2f q = surface_coords(sp);
  Vector3f paint = t.albedo * vary(0.88f + 0.12f * noise, 1.f, t.contrast);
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
/// fbm_batch's kernels (texture_fbm_batch.cpp) hash the same entries; kSize is their kLatticeSize.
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

namespace {

CALIBENCH_CLONES
Eigen::Vector3f evaluate_pattern(const Texture& t, const SurfacePoint& sp, float noise) {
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

}  // namespace

CALIBENCH_CLONES
Eigen::Vector3f evaluate(const Texture& t, const SurfacePoint& sp, float noise) {
  const Vector3f albedo = evaluate_pattern(t, sp, noise);
  // Raised contrast and wear can push a factor's product past what a surface reflects.
  if (t.contrast == 1.f && t.detail == 0.f) return albedo;
  return albedo.cwiseMax(0.f).cwiseMin(1.f);
}

Eigen::Vector3f evaluate(const Texture& t, const SurfacePoint& sp) {
  FbmQuery q;
  fbm_query(t, sp, q);
  return evaluate(t, sp, q.octaves > 0 ? fbm(q.x, q.y, q.octaves, q.footprint, q.seed) : 0.f);
}

}  // namespace calibench::render
