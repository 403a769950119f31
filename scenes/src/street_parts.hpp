#pragma once
// Internal to the procedural street (street.cpp): its textures (street_textures.cpp), mesh
// helpers (street_meshes.cpp) and the kerbside clutter and leaf clusters (street_clutter.cpp).
// Each function draws only from the Rng it is given, so where it lives changes no output.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "calibench/core/random.hpp"
#include "calibench/scenes/scene.hpp"

namespace calibench::scenes {
struct StreetSettings;
}

namespace calibench::scenes::street_parts {

/// The street's random streams: every feature draws from Rng(mix_seed(seed, stream, index)).
/// Append new streams at the end; reordering would change every street.
enum Stream : std::uint64_t {
  kTextures = 1,
  kBuildings,
  kCars,
  kPoles,
  kSigns,
  kTrees,
  kFences,
  kMarkings,
  kCrowns,    ///< leaf clusters of the tree crowns (crown_clusters)
  kHedges,    ///< hedges along the front gardens (hedge_coverage)
  kRailings,  ///< railings along the kerb (railing_coverage)
  kBollards,  ///< bollards along the kerb (bollard_spacing_m)
  kWires,     ///< overhead wires between the street lights (overhead_wires)
};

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
/// The material `name` of the scene (added when new; the first of that name wins), its index.
int add_street_material(Scene& scene, const std::string& name, const Vec3f& albedo,
                        float reflectivity, bool retro = false, int texture = -1,
                        float roughness = 0.8f);
/// Appends an object, unless its mesh is empty.
void add_street_object(Scene& scene, const std::string& name, Mesh mesh, int material,
                       SemanticClass cls, std::uint32_t instance);

// ---- Kerbside clutter and leaf clusters (street_clutter.cpp) ------------------------------------

/// Where the street's parts lie, as the builder of street.cpp laid them out.
struct StreetLayout {
  float half_length = 0, half_road = 0, kerb_w = 0, kerb_h = 0;
  float sidewalk_w = 0;  ///< sidewalk width (m); the front gardens lie behind it
  float facade_y = 0;    ///< |y| of the facades
  std::vector<std::pair<int, float>> occupied;   ///< (side, x) of poles, signs and trees
  std::vector<std::pair<int, Vec3f>> pole_tops;  ///< (side, top) of every street light
};

/// A tree crown as `clusters` smaller leaf clusters with gaps between them, filling the
/// ellipsoid of `semi_axes` around `centre` (what the crown was as one blob).
Mesh leaf_clusters(Rng& rng, const Vec3f& centre, const Vec3f& semi_axes, int clusters,
                   int segments);

/// Appends the clutter that `settings` asks for (hedges, railings, bollards, overhead wires;
/// all off by default), each with its material, class and a new instance id after the scene's
/// current maximum, drawing from the streams kHedges..kWires.
void build_street_clutter(Scene& scene, const StreetSettings& settings, const StreetLayout& layout,
                          std::uint64_t seed);

}  // namespace calibench::scenes::street_parts
