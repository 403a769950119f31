#pragma once
// Surface textures: procedural patterns (facade with windows, asphalt, concrete, foliage, bark,
// lane paint, checkerboard) and image textures from the scene file. Pure functions of the hit
// point: world position, world normal, optional mesh UV and the pixel footprint (for
// filtering out detail finer than a pixel, so distant surfaces do not shimmer).
//
// The world is z-up (LiDAR convention). Walls use a horizontal tangent coordinate along the
// wall and the height z; floors use (x, y); the checkerboard and image textures project along
// the dominant axis of the normal.
#include <cstdint>
#include <filesystem>
#include <memory>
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
  std::shared_ptr<const ImageTexture> image;  ///< for Pattern::kImage
};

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

// Noise primitives (exposed for tests): deterministic, platform-independent.
float value_noise(float x, float y, std::uint32_t seed);
float value_noise(float x, float y, float z, std::uint32_t seed);
/// Fractal sum of `octaves` value-noise octaves in [0, 1]; octaves whose wavelength is below
/// twice the footprint fade out.
float fbm(float x, float y, int octaves, float footprint, std::uint32_t seed);

}  // namespace calibench::render
