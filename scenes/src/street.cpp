// The procedural street. Every random choice draws from an Rng seeded by mix_seed(seed, part),
// one stream per kind of feature, so changing e.g. the tree spacing leaves the buildings alone.
#include "calibench/scenes/street.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/random.hpp"
#include "calibench/scenes/primitives.hpp"
#include "street_parts.hpp"

namespace calibench::scenes {

namespace {

constexpr float kPi = 3.14159265358979323846f;

using namespace street_parts;  // streams, textures, mesh helpers and clutter (street_parts.hpp)

// ---- The generator -----------------------------------------------------------------------------

class StreetBuilder {
 public:
  StreetBuilder(Scene& scene, const StreetSettings& s, std::uint64_t seed)
      : scene_(scene), s_(s), seed_(seed) {
    for (const Object& o : scene.objects) next_instance_ = std::max(next_instance_, o.instance + 1);
    half_length_ = static_cast<float>(0.5 * s.length_m);
    half_road_ = static_cast<float>(0.5 * s.road_width_m);
    kerb_h_ = static_cast<float>(s.kerb_height_m);
    kerb_w_ = 0.15f;
    facade_y_ =
        half_road_ + kerb_w_ + static_cast<float>(s.sidewalk_width_m + s.building_setback_m);
    cell_ = static_cast<float>(s.tessellation_m);
  }

  void build() {
    make_materials();
    build_ground();
    build_markings();
    for (int side : {-1, 1}) {
      if (s_.buildings) build_buildings(side);
      build_cars(side);
      build_poles(side);
      build_signs(side);
      build_trees(side);
    }
    StreetLayout layout;
    layout.half_length = half_length_;
    layout.half_road = half_road_;
    layout.kerb_w = kerb_w_;
    layout.kerb_h = kerb_h_;
    layout.sidewalk_w = static_cast<float>(s_.sidewalk_width_m);
    layout.facade_y = facade_y_;
    layout.occupied = occupied_;
    layout.pole_tops = pole_tops_;
    build_street_clutter(scene_, s_, layout, seed_);
  }

 private:
  float variety() const { return static_cast<float>(std::clamp(s_.variety, 0.0, 1.0)); }
  // Mean spacing at the current density (density 0 disables the feature).
  double spacing(double base) const { return s_.density > 0.0 ? base / s_.density : 1e30; }
  // A value around `mid`, spread by `spread` scaled with variety.
  float vary(Rng& rng, float mid, float spread) const {
    return mid + variety() * spread * static_cast<float>(rng.uniform(-1.0, 1.0));
  }

  int texture(const std::string& name, cv::Mat image) {
    const int existing = scene_.find_texture(name);
    if (existing >= 0) return existing;
    scene_.textures.push_back({name, std::move(image)});
    return static_cast<int>(scene_.textures.size()) - 1;
  }
  int material(const std::string& name, const Vec3f& albedo, float reflectivity, bool retro = false,
               int tex = -1, float roughness = 0.8f) {
    return add_street_material(scene_, name, albedo, reflectivity, retro, tex, roughness);
  }
  void add(const std::string& name, Mesh mesh, int mat, SemanticClass cls, std::uint32_t inst) {
    add_street_object(scene_, name, std::move(mesh), mat, cls, inst);
  }
  std::uint32_t new_instance() { return next_instance_++; }

  void make_materials() {
    Rng rng(mix_seed(seed_, kTextures));
    asphalt_ =
        material("street/asphalt", {0.07f, 0.07f, 0.075f}, 0.2f, false,
                 texture("street/asphalt", noise_texture(rng, {0.09f, 0.09f, 0.095f}, 0.03f)));
    paint_ = material("street/lane-paint", {0.85f, 0.85f, 0.82f}, 0.55f, true, -1, 0.6f);
    kerb_ = material("street/kerb", {0.5f, 0.5f, 0.48f}, 0.3f, false,
                     texture("street/concrete", noise_texture(rng, {0.5f, 0.5f, 0.48f}, 0.05f)));
    sidewalk_ = material("street/sidewalk", {0.4f, 0.37f, 0.34f}, 0.25f, false,
                         texture("street/paving", tile_texture(rng, {0.42f, 0.39f, 0.35f}, 2)));
    terrain_ = material("street/grass", {0.12f, 0.22f, 0.06f}, 0.35f, false,
                        texture("street/grass", noise_texture(rng, {0.13f, 0.24f, 0.07f}, 0.06f)));
    glass_ = material("street/glass", {0.05f, 0.07f, 0.09f}, 0.04f, false, -1, 0.1f);
    frame_ = material("street/window-frame", {0.8f, 0.8f, 0.78f}, 0.35f);
    const Vec3f facade_colours[6] = {{0.75f, 0.7f, 0.6f},  {0.7f, 0.45f, 0.35f},
                                     {0.55f, 0.6f, 0.65f}, {0.8f, 0.78f, 0.7f},
                                     {0.6f, 0.55f, 0.45f}, {0.45f, 0.42f, 0.4f}};
    for (int i = 0; i < 6; ++i) {
      const cv::Mat image = i % 3 == 1 ? brick_texture(rng, facade_colours[i])
                                       : noise_texture(rng, facade_colours[i], 0.04f);
      facades_.push_back(material(fmt::format("street/facade-{}", i), facade_colours[i], 0.3f,
                                  false, texture(fmt::format("street/facade-{}", i), image)));
    }
    const Vec3f car_colours[8] = {
        {0.6f, 0.05f, 0.04f},  {0.05f, 0.1f, 0.35f}, {0.7f, 0.7f, 0.72f}, {0.03f, 0.03f, 0.03f},
        {0.85f, 0.85f, 0.85f}, {0.3f, 0.32f, 0.35f}, {0.1f, 0.3f, 0.12f}, {0.7f, 0.55f, 0.1f}};
    for (int i = 0; i < 8; ++i)
      car_paints_.push_back(
          material(fmt::format("street/car-paint-{}", i), car_colours[i], 0.45f, false, -1, 0.3f));
    tyre_ = material("street/tyre", {0.02f, 0.02f, 0.02f}, 0.05f);
    lamp_ = material("street/lamp", {0.9f, 0.9f, 0.8f}, 0.5f);
    metal_ = material("street/pole-metal", {0.35f, 0.37f, 0.38f}, 0.35f, false, -1, 0.5f);
    bark_ = material("street/bark", {0.18f, 0.12f, 0.08f}, 0.3f, false,
                     texture("street/bark", noise_texture(rng, {0.2f, 0.13f, 0.08f}, 0.08f)));
    leaves_ = material("street/leaves", {0.1f, 0.25f, 0.07f}, 0.4f, false,
                       texture("street/leaves", noise_texture(rng, {0.12f, 0.28f, 0.08f}, 0.12f)));
    wood_ = material("street/fence-wood", {0.45f, 0.33f, 0.2f}, 0.3f);
    sign_red_ = material("street/sign-red", {0.7f, 0.05f, 0.05f}, 0.8f, true, -1, 0.4f);
    sign_blue_ = material("street/sign-blue", {0.05f, 0.2f, 0.6f}, 0.8f, true, -1, 0.4f);
    sign_white_ = material("street/sign-white", {0.9f, 0.9f, 0.9f}, 0.9f, true, -1, 0.4f);
    sign_yellow_ = material("street/sign-yellow", {0.9f, 0.75f, 0.05f}, 0.85f, true, -1, 0.4f);
  }

  void build_ground() {
    const float L = half_length_;
    Mesh road;
    add_quad(road, {-L, -half_road_, 0}, {L, -half_road_, 0}, {L, half_road_, 0},
             {-L, half_road_, 0}, Vec3f::UnitZ(), cell_, 4.0f);
    add("road", std::move(road), asphalt_, SemanticClass::kRoad, 0);
    for (int side : {-1, 1}) {
      const float sg = static_cast<float>(side);
      Mesh kerb, walk, terrain;
      const float y0 = sg * half_road_, y1 = sg * (half_road_ + kerb_w_);
      add_box(kerb, {-L, std::min(y0, y1), -0.05f}, {L, std::max(y0, y1), kerb_h_}, cell_);
      const float y2 = sg * facade_y_;
      add_box(walk, {-L, std::min(y1, y2), -0.05f}, {L, std::max(y1, y2), kerb_h_}, cell_);
      // Grass behind the facades, in the gaps between buildings and beyond the street's ends.
      const float far = 120.0f;
      add_quad(terrain, {-L - far, y2, 0}, {L + far, y2, 0}, {L + far, sg * far, 0},
               {-L - far, sg * far, 0}, Vec3f::UnitZ(), cell_ > 0 ? 4.0f * cell_ : 0.0f, 2.0f);
      for (float end : {-1.0f, 1.0f})
        add_quad(terrain, {end * L, 0, 0}, {end * (L + far), 0, 0}, {end * (L + far), y2, 0},
                 {end * L, y2, 0}, Vec3f::UnitZ(), cell_ > 0 ? 4.0f * cell_ : 0.0f, 2.0f);
      const std::string tag = side < 0 ? "right" : "left";
      add("kerb-" + tag, std::move(kerb), kerb_, SemanticClass::kOtherGround, 0);
      add("sidewalk-" + tag, std::move(walk), sidewalk_, SemanticClass::kSidewalk, 0);
      add("terrain-" + tag, std::move(terrain), terrain_, SemanticClass::kTerrain, 0);
    }
  }

  void build_markings() {
    const float L = half_length_;
    const float z = 0.004f;  // 4 mm paint above the asphalt
    const float w = 0.12f;
    Mesh paint;
    auto strip = [&](float x0, float x1, float y0, float y1) {
      add_quad(paint, {x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z}, Vec3f::UnitZ());
    };
    crosswalk_x_ = 0.3f * L;
    const float crossing_half = 2.0f;
    auto in_crossing = [&](float x0, float x1) {
      return s_.crosswalk && x1 > crosswalk_x_ - crossing_half - 1.0f &&
             x0 < crosswalk_x_ + crossing_half + 1.0f;
    };
    // Centre line: 3 m dashes every 9 m.
    for (float x = -L + 1.0f; x + 3.0f < L; x += 9.0f)
      if (!in_crossing(x, x + 3.0f)) strip(x, x + 3.0f, -0.5f * w, 0.5f * w);
    // Solid lines between the driving and the parking lanes (or along the kerbs).
    const float park = static_cast<float>(s_.parking_lane_width_m);
    const float edge = half_road_ - std::max(park, 0.3f);
    for (int side : {-1, 1}) {
      const float y = static_cast<float>(side) * edge;
      strip(-L, crosswalk_x_ - crossing_half - 1.0f, y - 0.5f * w, y + 0.5f * w);
      strip(crosswalk_x_ + crossing_half + 1.0f, L, y - 0.5f * w, y + 0.5f * w);
    }
    if (s_.crosswalk) {
      // Zebra stripes, 0.5 m wide and 0.5 m apart, across the driving lanes; stop lines.
      for (float y = -edge + 0.25f; y + 0.5f <= edge; y += 1.0f)
        strip(crosswalk_x_ - crossing_half, crosswalk_x_ + crossing_half, y, y + 0.5f);
      strip(crosswalk_x_ - crossing_half - 1.0f, crosswalk_x_ - crossing_half - 0.7f, -edge, 0.0f);
      strip(crosswalk_x_ + crossing_half + 0.7f, crosswalk_x_ + crossing_half + 1.0f, 0.0f, edge);
    }
    add("lane-markings", std::move(paint), paint_, SemanticClass::kLaneMarking, 0);
  }

  void build_buildings(int side) {
    Rng rng(mix_seed(seed_, kBuildings, static_cast<std::uint64_t>(side + 1)));
    const float sg = static_cast<float>(side);
    float x = -half_length_;
    while (x < half_length_ - 4.0f) {
      // A gap (with a fence) now and then.
      if (rng.uniform() < 0.25) {
        const float gap = static_cast<float>(rng.uniform(3.0, 8.0));
        const float x1 = std::min(x + gap, half_length_);
        if (s_.fences) build_fence(side, x, x1, rng);
        x = x1;
        continue;
      }
      const float width = std::min(vary(rng, 14.0f, 8.0f), half_length_ - x);
      if (width < 4.0f) break;
      const float lo_h = static_cast<float>(s_.building_height_min_m);
      const float hi_h = static_cast<float>(s_.building_height_max_m);
      const float floors_f =
          std::round(vary(rng, 0.5f * (lo_h + hi_h), 0.5f * (hi_h - lo_h)) / 3.0f);
      const int floors = std::max(1, static_cast<int>(floors_f));
      const float depth = vary(rng, 12.0f, 4.0f);
      const int facade = facades_[rng.below(
          1 + static_cast<std::uint64_t>(variety() * static_cast<float>(facades_.size() - 1)))];
      build_building(side, x, x + width, floors, depth, facade, rng);
      x += width;
    }
    (void)sg;
  }

  // One building: a box whose street facade has a grid of recessed windows.
  void build_building(int side, float x0, float x1, int floors, float depth, int facade_mat,
                      Rng& rng) {
    const float sg = static_cast<float>(side);
    const float floor_h = 3.0f, ground_h = 3.6f;
    const float height = ground_h + floor_h * static_cast<float>(floors - 1);
    const float yf = sg * facade_y_;            // facade plane
    const float yb = sg * (facade_y_ + depth);  // back wall
    const Vec3f out(0, -sg, 0);                 // facade normal, towards the road
    const std::uint32_t id = new_instance();
    Mesh wall, glass, frames;
    // Sides, back and roof.
    {
      Mesh body;
      add_box(body, {x0, std::min(yf, yb), 0}, {x1, std::max(yf, yb), height}, cell_, 1.0f);
      // Drop the street face (the facade is built below with its windows).
      Mesh kept;
      for (const auto& t : body.triangles) {
        const Vec3f c = (body.vertices[t[0]] + body.vertices[t[1]] + body.vertices[t[2]]) / 3.0f;
        if (std::abs(c.y() - yf) > 1e-4f) kept.triangles.push_back(t);
      }
      body.triangles = std::move(kept.triangles);
      wall.append(body);
    }
    const float recess = s_.facade_detail >= 1 ? 0.15f : 0.0f;
    const float bay = vary(rng, 2.8f, 0.5f);
    const int bays = std::max(1, static_cast<int>((x1 - x0) / bay));
    const float bay_w = (x1 - x0) / static_cast<float>(bays);
    const float win_w = std::min(bay_w - 0.6f, vary(rng, 1.3f, 0.3f));
    // Facade point at (u along x, v up, d into the building).
    auto P = [&](float u, float v, float d) { return Vec3f(x0 + u, yf + sg * d, v); };
    auto wall_quad = [&](float u0, float v0, float u1, float v1) {
      if (u1 - u0 < 1e-4f || v1 - v0 < 1e-4f) return;
      add_quad(wall, P(u0, v0, 0), P(u1, v0, 0), P(u1, v1, 0), P(u0, v1, 0), out, cell_, 1.0f);
    };
    for (int f = 0; f < floors; ++f) {
      const float v0 = f == 0 ? 0.0f : ground_h + floor_h * static_cast<float>(f - 1);
      const float fh = f == 0 ? ground_h : floor_h;
      const float sill = f == 0 ? 0.5f : 0.9f;
      const float win_h = f == 0 ? 2.4f : 1.5f;
      for (int b = 0; b < bays; ++b) {
        const float u0 = bay_w * static_cast<float>(b), u1 = u0 + bay_w;
        const float wu0 = u0 + 0.5f * (bay_w - win_w), wu1 = wu0 + win_w;
        const float wv0 = v0 + sill, wv1 = wv0 + win_h;
        wall_quad(u0, v0, wu0, v0 + fh);
        wall_quad(wu1, v0, u1, v0 + fh);
        wall_quad(wu0, v0, wu1, wv0);
        wall_quad(wu0, wv1, wu1, v0 + fh);
        // Glass at the back of the recess, reveals around it.
        add_quad(glass, P(wu0, wv0, recess), P(wu1, wv0, recess), P(wu1, wv1, recess),
                 P(wu0, wv1, recess), out);
        if (recess > 0.0f) {
          const Vec3f mid = P(0.5f * (wu0 + wu1), 0.5f * (wv0 + wv1), 0.0f);
          auto reveal = [&](const Vec3f& e0, const Vec3f& e1) {
            const Vec3f back = sg * Vec3f(0, recess, 0);
            const Vec3f inward = mid - 0.5f * (e0 + e1);
            add_quad(wall, e0, e1, e1 + back, e0 + back, Vec3f(inward.x(), 0, inward.z()));
          };
          reveal(P(wu0, wv0, 0), P(wu1, wv0, 0));
          reveal(P(wu0, wv1, 0), P(wu1, wv1, 0));
          reveal(P(wu0, wv0, 0), P(wu0, wv1, 0));
          reveal(P(wu1, wv0, 0), P(wu1, wv1, 0));
        }
        if (s_.facade_detail >= 2) {
          // A sill that sticks out and a mullion across the glass.
          add_box(frames, Vec3f(x0 + wu0 - 0.05f, std::min(yf, yf - sg * 0.08f), wv0 - 0.06f),
                  Vec3f(x0 + wu1 + 0.05f, std::max(yf, yf - sg * 0.08f), wv0), 0.0f, 1.0f, true);
          const float um = 0.5f * (wu0 + wu1);
          const float yr = yf + sg * (recess - 0.02f);
          add_box(frames, Vec3f(x0 + um - 0.03f, std::min(yr, yr - sg * 0.04f), wv0),
                  Vec3f(x0 + um + 0.03f, std::max(yr, yr - sg * 0.04f), wv1), 0.0f);
        }
      }
    }
    const std::string name = fmt::format("building-{}", id);
    add(name, std::move(wall), facade_mat, SemanticClass::kBuilding, id);
    add(name + "/windows", std::move(glass), glass_, SemanticClass::kBuilding, id);
    add(name + "/frames", std::move(frames), frame_, SemanticClass::kBuilding, id);
  }

  void build_fence(int side, float x0, float x1, Rng& rng) {
    if (x1 - x0 < 1.0f) return;
    const float sg = static_cast<float>(side);
    const float y = sg * (facade_y_ + 0.3f);
    const float h = vary(rng, 1.4f, 0.4f);
    Mesh fence;
    for (float x = x0 + 0.1f; x < x1 - 0.05f; x += 2.0f)  // posts
      add_box(fence, {x - 0.04f, y - 0.04f, 0}, {x + 0.04f, y + 0.04f, h + 0.1f});
    for (float z : {0.25f, h - 0.15f})  // rails
      add_box(fence, {x0 + 0.05f, y + 0.04f * sg - 0.02f, z},
              {x1 - 0.05f, y + 0.04f * sg + 0.02f, z + 0.08f}, 0.0f, 1.0f, true);
    for (float x = x0 + 0.2f; x < x1 - 0.1f; x += 0.16f)  // pickets
      add_box(fence, {x - 0.04f, y - 0.07f * sg - 0.01f, 0.05f},
              {x + 0.04f, y - 0.07f * sg + 0.01f, h}, 0.0f, 1.0f, true);
    const std::uint32_t id = new_instance();
    add(fmt::format("fence-{}", id), std::move(fence), wood_, SemanticClass::kFence, id);
  }

  // A car-like mesh: lower body and a glass cabin from side profiles, a roof, four wheels.
  void build_car(const Vec3f& position, float yaw, Rng& rng) {
    const float L = vary(rng, 4.4f, 0.5f), W = vary(rng, 1.8f, 0.1f);
    const float s = L / 4.5f;
    auto scaled = [&](std::vector<Vec2f> profile, float sx, float sz) {
      for (Vec2f& p : profile) p = Vec2f(p.x() * sx - 0.5f * L, p.y() * sz);
      return profile;
    };
    const float hz = vary(rng, 1.0f, 0.12f);  // height scale (SUVs vs. sedans)
    const std::vector<Vec2f> body = scaled({{0.0f, 0.3f},
                                            {4.5f, 0.3f},
                                            {4.5f, 0.72f},
                                            {4.3f, 0.88f},
                                            {3.3f, 0.98f},
                                            {0.9f, 1.0f},
                                            {0.1f, 0.95f},
                                            {0.0f, 0.8f}},
                                           s, hz);
    const std::vector<Vec2f> cabin =
        scaled({{0.75f, 0.97f}, {3.35f, 0.96f}, {2.75f, 1.42f}, {1.25f, 1.45f}}, s, hz);
    Mesh paint = make_extruded_profile(body, W);
    Mesh roof;
    add_box(roof, {(1.3f * s - 0.5f * L), -0.5f * W + 0.12f, 1.42f * hz},
            {(2.7f * s - 0.5f * L), 0.5f * W - 0.12f, 1.47f * hz}, 0.0f, 1.0f, true);
    paint.append(roof);
    Mesh windows = make_extruded_profile(cabin, W - 0.16f);
    Mesh wheels;
    const int seg = std::max(8, s_.curve_segments);
    for (float wx : {0.75f * s, 3.65f * s})
      for (float wy : {-1.0f, 1.0f}) {
        Mesh wheel = make_cylinder(0.32f, 0.22f, seg);
        SE3 T = SE3::Identity();
        T.linear() = Eigen::AngleAxisd(-wy * M_PI / 2, Vec3::UnitX()).toRotationMatrix();
        T.translation() = Vec3(wx - 0.5 * L, wy * (0.5 * W - 0.2), 0.32);
        if (wy < 0) T.translation().y() -= 0.02;
        wheel.transform(T);
        wheels.append(wheel);
      }
    const std::uint32_t id = new_instance();
    const std::string name = fmt::format("car-{}", id);
    const int mat = car_paints_[rng.below(
        1 + static_cast<std::uint64_t>(variety() * static_cast<float>(car_paints_.size() - 1)))];
    add(name, placed(std::move(paint), position, yaw), mat, SemanticClass::kCar, id);
    add(name + "/windows", placed(std::move(windows), position, yaw), glass_, SemanticClass::kCar,
        id);
    add(name + "/wheels", placed(std::move(wheels), position, yaw), tyre_, SemanticClass::kCar, id);
  }

  void build_cars(int side) {
    if (s_.density <= 0.0) return;
    if (s_.parking_lane_width_m <= 0.0) return;
    Rng rng(mix_seed(seed_, kCars, static_cast<std::uint64_t>(side + 1)));
    const float y = static_cast<float>(side) *
                    (half_road_ - 0.5f * static_cast<float>(s_.parking_lane_width_m));
    const double mean_gap = spacing(s_.parked_car_spacing_m) - 4.5;
    double x = -half_length_ + rng.uniform(1.0, 6.0);
    while (x < half_length_ - 3.0) {
      const float fx = static_cast<float>(x);
      if (std::abs(fx - crosswalk_x_) > 6.0f || !s_.crosswalk) {
        const float yaw = rng.uniform() < 0.8 ? (side < 0 ? 0.0f : kPi) : (side < 0 ? kPi : 0.0f);
        build_car({fx + 2.25f, y + vary(rng, 0.0f, 0.15f), 0.0f}, yaw + vary(rng, 0.0f, 0.04f),
                  rng);
      }
      x += 4.5 + std::max(0.6, mean_gap * (0.3 + 1.4 * rng.uniform()));
    }
  }

  bool free_spot(int side, float x, float clearance) {
    for (const auto& [sd, px] : occupied_)
      if (sd == side && std::abs(px - x) < clearance) return false;
    return true;
  }

  void build_poles(int side) {
    if (s_.density <= 0.0) return;
    Rng rng(mix_seed(seed_, kPoles, static_cast<std::uint64_t>(side + 1)));
    const float sg = static_cast<float>(side);
    const float y = sg * (half_road_ + kerb_w_ + 0.5f);
    const double step = spacing(s_.pole_spacing_m);
    for (double x = -half_length_ + (side < 0 ? 5.0 : 5.0 + 0.5 * step); x < half_length_ - 2.0;
         x += step) {
      const float fx = static_cast<float>(x) + vary(rng, 0.0f, 2.0f);
      occupied_.emplace_back(side, fx);
      const float h = vary(rng, 7.0f, 1.5f);
      pole_tops_.emplace_back(side, Vec3f(fx, y, kerb_h_ + h));
      Mesh pole = make_frustum(0.1f, 0.06f, h, s_.curve_segments);
      pole.transform(make_transform(Mat3(Mat3::Identity()), Vec3(fx, y, kerb_h_)));
      Mesh arm, head;
      const float arm_len = 1.6f;
      add_box(arm, {fx - 0.04f, std::min(y, y - sg * arm_len), kerb_h_ + h - 0.1f},
              {fx + 0.04f, std::max(y, y - sg * arm_len), kerb_h_ + h}, 0.0f, 1.0f, true);
      pole.append(arm);
      const float yl = y - sg * arm_len;
      add_box(head, {fx - 0.3f, yl - 0.15f, kerb_h_ + h - 0.18f},
              {fx + 0.3f, yl + 0.15f, kerb_h_ + h - 0.05f}, 0.0f, 1.0f, true);
      const std::uint32_t id = new_instance();
      add(fmt::format("streetlight-{}", id), std::move(pole), metal_, SemanticClass::kPole, id);
      add(fmt::format("streetlight-{}/lamp", id), std::move(head), lamp_, SemanticClass::kPole, id);
    }
  }

  void build_signs(int side) {
    if (s_.density <= 0.0) return;
    Rng rng(mix_seed(seed_, kSigns, static_cast<std::uint64_t>(side + 1)));
    const float sg = static_cast<float>(side);
    const float y = sg * (half_road_ + kerb_w_ + 0.4f);
    const double step = spacing(s_.sign_spacing_m);
    for (double x = -half_length_ + 12.0 + (side > 0 ? 0.5 * step : 0.0); x < half_length_ - 2.0;
         x += step * (0.7 + 0.6 * rng.uniform())) {
      float fx = static_cast<float>(x);
      if (!free_spot(side, fx, 2.0f)) fx += 3.0f;
      occupied_.emplace_back(side, fx);
      const float h = vary(rng, 2.3f, 0.3f);
      Mesh pole = make_cylinder(0.035f, h, std::max(8, s_.curve_segments / 2));
      pole.transform(make_transform(Mat3(Mat3::Identity()), Vec3(fx, y, kerb_h_)));
      // The plate faces the traffic that drives on this side (right-hand traffic): -x on the
      // right (y < 0), +x on the left.
      const float facing = side < 0 ? -1.0f : 1.0f;
      const float zc = kerb_h_ + h + 0.35f;
      const std::uint64_t kind = rng.below(3);
      Mesh plate;
      int mat = sign_white_;
      if (kind == 0) {  // round
        plate = make_cylinder(0.32f, 0.02f, 24);
        SE3 T = SE3::Identity();
        T.linear() = Eigen::AngleAxisd(facing * M_PI / 2, Vec3::UnitY()).toRotationMatrix();
        T.translation() = Vec3(fx + facing * 0.05, y, zc);
        plate.transform(T);
        mat = rng.uniform() < 0.5 ? sign_red_ : sign_blue_;
      } else if (kind == 1) {  // triangle, point up
        std::vector<Vec2f> tri{{-0.4f, -0.3f}, {0.4f, -0.3f}, {0.0f, 0.4f}};
        plate = make_extruded_profile(tri, 0.02f);  // in x-z, extruded along y
        SE3 T = SE3::Identity();
        T.linear() = Eigen::AngleAxisd(M_PI / 2, Vec3::UnitZ()).toRotationMatrix();  // face x
        T.translation() = Vec3(fx + facing * 0.05, y, zc);
        plate.transform(T);
        mat = sign_red_;
      } else {  // rectangle
        add_box(plate, {fx + facing * 0.04f - 0.01f, y - 0.35f, zc - 0.3f},
                {fx + facing * 0.04f + 0.01f, y + 0.35f, zc + 0.3f}, 0.0f, 1.0f, true);
        mat = rng.uniform() < 0.5 ? sign_blue_ : sign_yellow_;
      }
      const std::uint32_t id = new_instance();
      add(fmt::format("sign-{}/pole", id), std::move(pole), metal_, SemanticClass::kPole, id);
      add(fmt::format("sign-{}", id), std::move(plate), mat, SemanticClass::kTrafficSign, id);
    }
  }

  void build_trees(int side) {
    if (s_.density <= 0.0) return;
    Rng rng(mix_seed(seed_, kTrees, static_cast<std::uint64_t>(side + 1)));
    const float sg = static_cast<float>(side);
    const float y = sg * (half_road_ + kerb_w_ + 1.3f);
    const double step = spacing(s_.tree_spacing_m);
    Rng crowns(mix_seed(seed_, kCrowns, static_cast<std::uint64_t>(side + 1)));
    for (double x = -half_length_ + 3.0 + rng.uniform(0.0, step); x < half_length_ - 3.0;
         x += step * (0.6 + 0.8 * rng.uniform())) {
      const float fx = static_cast<float>(x);
      if (!free_spot(side, fx, 2.5f)) continue;
      occupied_.emplace_back(side, fx);
      const float trunk_h = vary(rng, 2.8f, 0.8f);
      const float r = vary(rng, 0.16f, 0.06f);
      Mesh trunk = make_frustum(r, 0.7f * r, trunk_h + 0.5f, s_.curve_segments);
      trunk.transform(make_transform(Mat3(Mat3::Identity()), Vec3(fx, y, kerb_h_)));
      Mesh crown;
      const int blobs =
          1 + static_cast<int>(rng.below(1 + static_cast<std::uint64_t>(2 * variety())));
      for (int b = 0; b < blobs; ++b) {
        const float cr = vary(rng, 1.9f, 0.7f);
        const Vec3f axes{cr, cr * vary(rng, 1.0f, 0.15f), cr * vary(rng, 0.9f, 0.2f)};
        const Vec3 centre(fx + (b == 0 ? 0.0 : rng.uniform(-0.9, 0.9)),
                          y + (b == 0 ? 0.0 : rng.uniform(-0.6, 0.6)),
                          kerb_h_ + trunk_h + 0.8 * cr + (b == 0 ? 0.0 : rng.uniform(0.0, 0.8)));
        const double spin = rng.uniform(0.0, 3.0);  // drawn either way: later trees keep theirs
        if (s_.crown_clusters > 0) {
          crown.append(leaf_clusters(crowns, centre.cast<float>(), axes, s_.crown_clusters,
                                     s_.crown_segments));
          continue;
        }
        Mesh blob = make_ellipsoid(axes, s_.crown_segments, std::max(4, s_.crown_segments / 2));
        blob.transform(make_transform(Vec3(0, 0, spin), centre));
        crown.append(blob);
      }
      const std::uint32_t id = new_instance();
      add(fmt::format("tree-{}/trunk", id), std::move(trunk), bark_, SemanticClass::kTrunk, id);
      add(fmt::format("tree-{}", id), std::move(crown), leaves_, SemanticClass::kVegetation, id);
    }
  }

  Scene& scene_;
  const StreetSettings& s_;
  std::uint64_t seed_;
  std::uint32_t next_instance_ = 1;
  float half_length_, half_road_, kerb_h_, kerb_w_, facade_y_, cell_;
  float crosswalk_x_ = 0.0f;
  std::vector<std::pair<int, float>> occupied_;   // (side, x) of poles, signs and trees
  std::vector<std::pair<int, Vec3f>> pole_tops_;  // (side, top) of the street lights
  int asphalt_ = 0, paint_ = 0, kerb_ = 0, sidewalk_ = 0, terrain_ = 0, glass_ = 0, frame_ = 0;
  int tyre_ = 0, lamp_ = 0, metal_ = 0, bark_ = 0, leaves_ = 0, wood_ = 0;
  int sign_red_ = 0, sign_blue_ = 0, sign_white_ = 0, sign_yellow_ = 0;
  std::vector<int> facades_, car_paints_;
};

}  // namespace

void generate_street(Scene& scene, const StreetSettings& settings, std::uint64_t seed) {
  if (!(settings.length_m > 10.0)) throw ConfigError("street: length_m must be > 10");
  if (!(settings.road_width_m >= 4.0 + 2.0 * settings.parking_lane_width_m))
    throw ConfigError("street: road_width_m must leave at least 4 m between the parking lanes");
  if (settings.density < 0.0 || settings.density > 3.0)
    throw ConfigError("street: density must lie in [0, 3]");
  if (settings.variety < 0.0 || settings.variety > 1.0)
    throw ConfigError("street: variety must lie in [0, 1]");
  if (settings.building_height_min_m > settings.building_height_max_m ||
      settings.building_height_min_m < 3.0)
    throw ConfigError("street: need 3 <= building_height_min_m <= building_height_max_m");
  if (settings.tessellation_m < 0.0) throw ConfigError("street: tessellation_m must be >= 0");
  if (settings.curve_segments < 3 || settings.crown_segments < 4)
    throw ConfigError("street: curve_segments must be >= 3 and crown_segments >= 4");
  if (settings.crown_clusters < 0 || settings.crown_clusters > 64)
    throw ConfigError("street: crown_clusters must lie in [0, 64] (0: solid crowns)");
  if (!(settings.hedge_coverage >= 0.0 && settings.hedge_coverage <= 1.0))
    throw ConfigError("street: hedge_coverage must lie in [0, 1]");
  if (!(settings.railing_coverage >= 0.0 && settings.railing_coverage <= 1.0))
    throw ConfigError("street: railing_coverage must lie in [0, 1]");
  if (!(settings.bollard_spacing_m == 0.0 ||
        (settings.bollard_spacing_m >= 1.0 && std::isfinite(settings.bollard_spacing_m))))
    throw ConfigError("street: bollard_spacing_m must be 0 (no bollards) or >= 1 m");
  StreetBuilder(scene, settings, seed).build();
}

}  // namespace calibench::scenes
