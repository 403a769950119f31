#pragma once
// Surface textures: procedural patterns (facade with windows, asphalt, concrete, foliage, bark,
// lane paint, checkerboard) and image textures from the scene file. Pure functions of the hit
// point: world position, world normal, optional mesh UV and the pixel footprint (for
// filtering out detail finer than a pixel, so distant surfaces do not shimmer).
//
// The world is z-up (LiDAR convention). Walls use a horizontal tangent coordinate along the
// wall and the height z; floors use (x, y); the checkerboard and image textures project along
// the dominant axis of the normal.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace calibench::render {

enum class Pattern {
  kPlain,
  kChecker,
  kFacade,
  kAsphalt,
  kConcrete,
  kFoliage,
  kBark,
  kLaneMarking,
  kImage,
};
std::string to_string(Pattern p);
/// "plain", "checker", "facade", "asphalt", "concrete", "foliage", "bark", "lane", "image".
/// Throws ConfigError listing the known names.
Pattern parse_pattern(const std::string& name);

/// A decoded image texture in linear RGB (CV_32FC3), sampled bilinearly with wrap-around.
class ImageTexture {
 public:
  /// Reads an 8-bit image (PNG, JPEG) and converts sRGB to linear. Throws DataError.
  static std::shared_ptr<const ImageTexture> load(const std::filesystem::path& path);
  explicit ImageTexture(cv::Mat linear_rgb);
  /// u, v in texture periods (1 = the whole image); v grows downward in the image.
  Eigen::Vector3f sample(float u, float v) const;
  int width() const { return image_.cols; }
  int height() const { return image_.rows; }

 private:
  cv::Mat image_;  // CV_32FC3, RGB
};

struct Texture {
  Pattern pattern = Pattern::kPlain;
  Eigen::Vector3f albedo{0.5f, 0.5f, 0.5f};      ///< linear RGB base colour
  Eigen::Vector3f albedo2{0.03f, 0.03f, 0.03f};  ///< second colour (checker, window glass)
  float scale_m = 1.0f;    ///< size of one period (checker square, image tile, facade scale)
  std::uint32_t seed = 0;  ///< per-object variation (window layout, colour jitter)
  bool windows = true;     ///< facade: paint windows (off when the mesh has real ones)
  /// Albedo variation of the procedural patterns around their local mean: every grain, stain,
  /// stone, slab and brick factor is 1 + contrast * (factor - 1), and foliage's leaf-scale
  /// noise grows and its lit-leaf / gap transition sharpens by the same factor (1: the patterns
  /// as designed, bit for bit; 0: flat). Image textures and the checkerboard ignore it.
  float contrast = 1.0f;
  /// Weight of the fine wear structure the patterns add (0: none, the patterns as designed):
  /// on asphalt, worn-out chippings (light stones of ~8 cm) and sealed crack lines; on
  /// foliage, single leaves (5.5 cm) between the leaf clumps and their gaps.
  float detail = 0.0f;
  /// How worn asphalt reads (RenderSettings::road_wear; other patterns ignore it): multiplies
  /// contrast and detail for its grain, stones and worn chippings, the fine speckle that reads
  /// as gravel near the camera; its sealed cracks and repair patches keep theirs (1: as the
  /// other patterns).
  float wear = 1.0f;
  std::shared_ptr<const ImageTexture> image;  ///< for Pattern::kImage

  /// The facade pattern's per-object constants (wall colour, floor height, bay width and
  /// offset, style bits), functions of the fields above. prepare() makes them once; without
  /// them the pattern makes them at every hit, with the same result.
  struct FacadeLayout {
    Eigen::Vector3f wall;
    std::uint32_t style;
    float floor_h, bay_w, offset;
  };
  std::optional<FacadeLayout> facade;
};

/// Makes the per-object constants that the texture's pattern can reuse from hit to hit (call
/// again after changing the texture's fields).
void prepare(Texture& texture);

/// What a texture needs to know about the hit.
struct SurfacePoint {
  Eigen::Vector3f position;  ///< world, metres
  Eigen::Vector3f normal;    ///< world, unit
  Eigen::Vector2f uv{0.f, 0.f};
  bool has_uv = false;
  float footprint_m = 0.0f;  ///< width of the pixel on the surface (0: no filtering)
};

/// Linear RGB albedo in [0, 1] at the hit.
Eigen::Vector3f evaluate(const Texture& texture, const SurfacePoint& point);

/// The fbm noise a pattern needs at a hit (octaves 0: none). A renderer asks for it first,
/// evaluates many queries at once (fbm_batch), then the pattern with the value: the same
/// albedo as evaluate(texture, point), bit for bit.
struct FbmQuery {
  float x = 0.f, y = 0.f, footprint = 0.f;
  int octaves = 0;
  std::uint32_t seed = 0;
};
/// Writes the query into `query` (a band's array of them, with no temporary to copy).
void fbm_query(const Texture& texture, const SurfacePoint& point, FbmQuery& query);
inline FbmQuery fbm_query(const Texture& texture, const SurfacePoint& point) {
  FbmQuery query;
  fbm_query(texture, point, query);
  return query;
}

/// Surface coordinates, in which the patterns lie: (along the wall, height) on walls, (x, y)
/// on floors and roofs (|n.z| > 0.7). The along-wall coordinate runs along the tangent z x n
/// of the unit normal n. Written for loops over many hits, which the compiler vectorises.
inline float along_wall(float px, float py, float nx, float ny) {
  const float inv = 1.0f / std::sqrt(nx * nx + ny * ny);
  return (-ny * px + nx * py) * inv;
}
inline bool is_floor(float nz) {
  return std::abs(nz) > 0.7f;
}

/// What fbm_query asks for, by the side of the hit: the surface coordinates times `scale`,
/// `octaves` octaves (0: no noise) and `seed`. A renderer that makes the surface coordinates of
/// many hits at once (along_wall, is_floor) makes the same queries from it, bit for bit:
/// {u * scale, v * scale, footprint, octaves, seed}.
struct FbmRule {
  struct Side {
    float scale = 1.f;
    int octaves = 0;
    std::uint32_t seed = 0;
  };
  Side wall, floor;
};
FbmRule fbm_rule(const Texture& texture);

/// `noise`: fbm of fbm_query(texture, point), ignored when it has no octaves.
Eigen::Vector3f evaluate(const Texture& texture, const SurfacePoint& point, float noise);
/// out[i] = fbm(queries[i]...) for every query with octaves; others leave out[i] as it is.
/// Eight queries at a time, one per AVX2 lane, where the CPU has it (and CALIBENCH_NO_AVX2 is
/// not set): the same bits as fbm.
void fbm_batch(const FbmQuery* queries, std::size_t n, float* out);

// Noise primitives (exposed for tests): deterministic, platform-independent.
float value_noise(float x, float y, std::uint32_t seed);
float value_noise(float x, float y, float z, std::uint32_t seed);
/// Fractal sum of `octaves` value-noise octaves in [0, 1]; octaves whose wavelength is below
/// twice the footprint fade out.
float fbm(float x, float y, int octaves, float footprint, std::uint32_t seed);

}  // namespace calibench::render
