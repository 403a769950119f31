#pragma once
// Internal to the procedural street (street.cpp): its textures (street_textures.cpp) and mesh
// helpers (street_meshes.cpp). Each function draws only from the Rng it is given, so where it
// lives changes no output.
#include <cstdint>

#include <opencv2/core.hpp>

#include "calibench/core/random.hpp"
#include "calibench/scenes/scene.hpp"

namespace calibench::scenes::street_parts {

// ---- Procedural textures (128 x 128, BGR, one texture repeat per metre of UV) ---------------

cv::Vec3b to_bgr(const Vec3f& rgb);
/// Uniform noise of +-amplitude around `base`, blurred 3 x 3.
cv::Mat noise_texture(Rng& rng, const Vec3f& base, float amplitude);
/// Square tiles with dark joints; `tiles` per texture repeat.
cv::Mat tile_texture(Rng& rng, const Vec3f& base, int tiles);
/// Running-bond bricks: 8 courses per metre.
cv::Mat brick_texture(Rng& rng, const Vec3f& base);

// ---- Mesh helpers ------------------------------------------------------------------------------

/// A planar quad p0..p3 wound so that its normal faces `facing`, split into cells of at most
/// `cell` metres (0 = one cell). UVs are in metres scaled by 1 / tile (texture repeats).
void add_quad(Mesh& mesh, Vec3f p0, Vec3f p1, Vec3f p2, Vec3f p3, const Vec3f& facing,
              float cell = 0.0f, float tile = 1.0f);
/// An axis-aligned box from lo to hi, faces tessellated and UV-tiled like add_quad.
void add_box(Mesh& mesh, const Vec3f& lo, const Vec3f& hi, float cell = 0.0f, float tile = 1.0f,
             bool bottom = false);
/// `mesh` turned by `yaw` about z and moved to `position`.
Mesh placed(Mesh mesh, const Vec3f& position, float yaw);

}  // namespace calibench::scenes::street_parts
