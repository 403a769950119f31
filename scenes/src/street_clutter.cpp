// The street's edge content in geometry (issue #27): tree crowns of separate leaf clusters,
// hedges in the front gardens, railings and bollards along the kerbs, overhead wires between
// the street lights. KITTI's Canny edges lie in such things (foliage with gaps against the sky,
// railings, wires, kerbside clutter); as meshes the LiDAR sees them too. Every feature is off
// by default and draws from its own stream (street_parts::Stream), so a street that asks for
// none of them is the street as before, and one feature's settings leave the others' draws.
#include <algorithm>
#include <cmath>
#include <string>
#include <tuple>
#include <vector>

#include <fmt/format.h>

#include "calibench/core/decalibration.hpp"
#include "calibench/scenes/primitives.hpp"
#include "calibench/scenes/street.hpp"
#include "street_parts.hpp"

namespace calibench::scenes::street_parts {

namespace {

constexpr double kTwoPi = 6.28318530717958647692;

/// A straight tube of `radius` from a to b (a thin cylinder turned onto the segment).
Mesh tube(const Vec3f& a, const Vec3f& b, float radius, int segments) {
  const Vec3 d = (b - a).cast<double>();
  Mesh m = make_cylinder(radius, static_cast<float>(d.norm()), segments);
  const Mat3 R =
      Eigen::Quaterniond::FromTwoVectors(Vec3::UnitZ(), d.normalized()).toRotationMatrix();
  m.transform(make_transform(R, a.cast<double>()));
  return m;
}

class ClutterBuilder {
 public:
  ClutterBuilder(Scene& scene, const StreetSettings& s, const StreetLayout& layout,
                 std::uint64_t seed)
      : scene_(scene), s_(s), l_(layout), seed_(seed) {
    for (const Object& o : scene.objects) next_instance_ = std::max(next_instance_, o.instance + 1);
  }

  void build() {
    for (int side : {-1, 1}) {
      hedges(side);
      railings(side);
      bollards(side);
      wires(side);
    }
  }

 private:
  float uniform(Rng& rng, float lo, float hi) const {
    return static_cast<float>(rng.uniform(lo, hi));
  }
  int material(const std::string& name, const Vec3f& albedo, float reflectivity, bool retro = false,
               float roughness = 0.8f) {
    return add_street_material(scene_, name, albedo, reflectivity, retro, -1, roughness);
  }
  void add(const std::string& name, Mesh mesh, int mat, SemanticClass cls, std::uint32_t id) {
    add_street_object(scene_, name, std::move(mesh), mat, cls, id);
  }
  bool near_occupied(int side, float x, float clearance) const {
    for (const auto& [sd, px] : l_.occupied)
      if (sd == side && std::abs(px - x) < clearance) return true;
    for (const auto& [sd, x0, x1] : railings_)
      if (sd == side && x > x0 - clearance && x < x1 + clearance) return true;
    return false;
  }

  // Hedges: runs of 4-14 m with gateways, in the front gardens just behind the sidewalk; a
  // box core (so that the LiDAR does not see through at the bottom) under rows of leafy lumps
  // whose tops make an irregular outline.
  void hedges(int side) {
    const float garden = l_.half_road + l_.kerb_w + l_.sidewalk_w;
    const float setback = l_.facade_y - garden;
    if (s_.hedge_coverage <= 0.0 || setback < 0.8f) return;
    Rng rng(mix_seed(seed_, kHedges, static_cast<std::uint64_t>(side + 1)));
    const int mat = material("street/leaves-hedge", {0.07f, 0.19f, 0.05f}, 0.22f);
    const float sg = static_cast<float>(side);
    const float depth = std::min(0.9f, setback - 0.3f);
    const float yc = sg * (garden + 0.15f + 0.5f * depth);
    for (float x = -l_.half_length; x < l_.half_length - 2.0f;) {
      const float x1 = std::min(x + uniform(rng, 4.0f, 14.0f), l_.half_length);
      const float gate = uniform(rng, 0.8f, 1.6f);
      const float h = uniform(rng, 0.8f, 1.6f);
      if (rng.uniform() < s_.hedge_coverage && x1 - gate - x > 1.5f)
        hedge(x, x1 - gate, yc, depth, h, mat, rng);
      x = x1;
    }
  }
  void hedge(float x0, float x1, float yc, float depth, float h, int mat, Rng& rng) {
    const float z0 = l_.kerb_h;
    Mesh m;
    add_box(m, {x0, yc - 0.4f * depth, z0}, {x1, yc + 0.4f * depth, z0 + 0.8f * h});
    for (float u = x0 + 0.3f; u < x1 - 0.2f; u += uniform(rng, 0.45f, 0.7f)) {
      const float rx = uniform(rng, 0.35f, 0.55f);
      const float rz = uniform(rng, 0.25f, 0.4f);
      const float top = z0 + h - rz * uniform(rng, 0.4f, 1.0f);
      Mesh lump = make_ellipsoid({rx, 0.55f * depth, rz}, 8, 4);
      lump.transform(make_transform(Mat3(Mat3::Identity()), Vec3(u, yc, top)));
      m.append(lump);
    }
    const std::uint32_t id = next_instance_++;
    add(fmt::format("hedge-{}", id), std::move(m), mat, SemanticClass::kVegetation, id);
  }

  // Railings: runs of 3-10 m of a low metal fence 0.25 m from the kerb (posts every 1.25 m or
  // less, a top rail at 0.95 m and a middle rail), broken where a pole, sign or tree stands.
  void railings(int side) {
    if (s_.railing_coverage <= 0.0) return;
    Rng rng(mix_seed(seed_, kRailings, static_cast<std::uint64_t>(side + 1)));
    const int mat = material("street/railing-metal", {0.3f, 0.32f, 0.33f}, 0.4f, false, 0.4f);
    const float y = static_cast<float>(side) * (l_.half_road + l_.kerb_w + 0.25f);
    for (float x = -l_.half_length + 2.0f; x < l_.half_length - 2.0f;) {
      const float x1 = std::min(x + uniform(rng, 3.0f, 10.0f), l_.half_length - 2.0f);
      const float gap = uniform(rng, 2.0f, 12.0f);
      if (rng.uniform() < s_.railing_coverage) {
        // Cut the run where something stands within 0.5 m of it.
        std::vector<float> cuts;
        for (const auto& [sd, px] : l_.occupied)
          if (sd == side && px > x - 0.5f && px < x1 + 0.5f) cuts.push_back(px);
        std::sort(cuts.begin(), cuts.end());
        float a = x;
        for (std::size_t i = 0; i <= cuts.size(); ++i) {
          const float b = i < cuts.size() ? cuts[i] - 0.5f : x1;
          if (b - a >= 1.0f) railing(side, a, b, y, mat);
          if (i < cuts.size()) a = std::max(a, cuts[i] + 0.5f);
        }
      }
      x = x1 + gap;
    }
  }
  void railing(int side, float x0, float x1, float y, int mat) {
    const float z0 = l_.kerb_h;
    Mesh m;
    const int posts = std::max(1, static_cast<int>(std::ceil((x1 - x0) / 1.25f)));
    for (int i = 0; i <= posts; ++i) {
      const float x = x0 + (x1 - x0) * static_cast<float>(i) / static_cast<float>(posts);
      add_box(m, {x - 0.02f, y - 0.02f, z0}, {x + 0.02f, y + 0.02f, z0 + 0.95f});
    }
    for (float z : {0.5f, 0.95f})
      add_box(m, {x0 - 0.02f, y - 0.02f, z0 + z - 0.03f}, {x1 + 0.02f, y + 0.02f, z0 + z}, 0.0f,
              1.0f, true);
    railings_.emplace_back(side, x0, x1);
    const std::uint32_t id = next_instance_++;
    add(fmt::format("railing-{}", id), std::move(m), mat, SemanticClass::kFence, id);
  }

  // Bollards 0.2 m from the kerb, about bollard_spacing_m apart, where nothing else stands;
  // each with a retro-reflective band near its top.
  void bollards(int side) {
    if (s_.bollard_spacing_m <= 0.0) return;
    Rng rng(mix_seed(seed_, kBollards, static_cast<std::uint64_t>(side + 1)));
    const int body = material("street/bollard", {0.1f, 0.1f, 0.11f}, 0.3f, false, 0.5f);
    const int band = material("street/bollard-band", {0.85f, 0.85f, 0.85f}, 0.8f, true, 0.4f);
    const float y = static_cast<float>(side) * (l_.half_road + l_.kerb_w + 0.2f);
    const auto step = static_cast<float>(s_.bollard_spacing_m);
    for (float x = -l_.half_length + uniform(rng, 1.0f, step); x < l_.half_length - 1.0f;
         x += step * uniform(rng, 0.5f, 1.5f)) {
      const float r = uniform(rng, 0.06f, 0.09f);
      const float h = uniform(rng, 0.8f, 1.0f);
      if (near_occupied(side, x, 0.6f)) continue;
      Mesh m = make_cylinder(r, h, 12);
      m.transform(make_transform(Mat3(Mat3::Identity()), Vec3(x, y, l_.kerb_h)));
      Mesh b = make_cylinder(r + 0.004f, 0.08f, 12);
      b.transform(make_transform(Mat3(Mat3::Identity()), Vec3(x, y, l_.kerb_h + h - 0.2f)));
      const std::uint32_t id = next_instance_++;
      add(fmt::format("bollard-{}", id), std::move(m), body, SemanticClass::kPole, id);
      add(fmt::format("bollard-{}/band", id), std::move(b), band, SemanticClass::kPole, id);
    }
  }

  // Overhead wires, 1.2 cm thick, sagging by about 1% of their span (a parabola in ten straight
  // pieces): two between each pair of neighbouring street lights on a side, 0.4 m and 1.0 m
  // below the tops, and from each light on the right (side -1) across the street to the
  // nearest one on the left within 12 m along it, as the span wires of German streets carry
  // their lamps over the road.
  void wires(int side) {
    if (!s_.overhead_wires) return;
    Rng rng(mix_seed(seed_, kWires, static_cast<std::uint64_t>(side + 1)));
    const int mat = material("street/wire", {0.03f, 0.03f, 0.03f}, 0.1f);
    std::vector<Vec3f> tops, across;
    for (const auto& [sd, top] : l_.pole_tops) (sd == side ? tops : across).push_back(top);
    std::sort(tops.begin(), tops.end(),
              [](const Vec3f& a, const Vec3f& b) { return a.x() < b.x(); });
    for (std::size_t i = 0; i < tops.size(); ++i) {
      Mesh m;
      if (i + 1 < tops.size() && tops[i + 1].x() - tops[i].x() < 60.0f)
        for (float drop : {0.4f, 1.0f}) wire(m, tops[i], tops[i + 1], drop, rng);
      if (side < 0) {
        const Vec3f* best = nullptr;
        for (const Vec3f& o : across)
          if (std::abs(o.x() - tops[i].x()) < 12.0f &&
              (!best || std::abs(o.x() - tops[i].x()) < std::abs(best->x() - tops[i].x())))
            best = &o;
        if (best) wire(m, tops[i], *best, 0.2f, rng);
      }
      const std::uint32_t id = next_instance_++;
      add(fmt::format("wire-{}", id), std::move(m), mat, SemanticClass::kPole, id);
    }
  }
  void wire(Mesh& m, const Vec3f& a, const Vec3f& b, float drop, Rng& rng) {
    const float sag = 0.01f * (b - a).norm() * uniform(rng, 0.7f, 1.3f);
    const int pieces = 10;
    Vec3f prev = a - Vec3f(0, 0, drop);
    for (int k = 1; k <= pieces; ++k) {
      const float t = static_cast<float>(k) / static_cast<float>(pieces);
      const Vec3f p = a + t * (b - a) - Vec3f(0, 0, drop + 4.0f * sag * t * (1.0f - t));
      m.append(tube(prev, p, 0.006f, 4));
      prev = p;
    }
  }

  Scene& scene_;
  const StreetSettings& s_;
  const StreetLayout& l_;
  std::uint64_t seed_;
  std::uint32_t next_instance_ = 1;
  std::vector<std::tuple<int, float, float>> railings_;  // (side, x0, x1) of each railing
};

}  // namespace

Mesh leaf_clusters(Rng& rng, const Vec3f& centre, const Vec3f& semi_axes, int clusters,
                   int segments) {
  // Cluster centres in the outer part of the envelope (depth 0.45-0.8 of its radius), fewer
  // underneath, where crowns are open; cluster radii 1.1 / cbrt(n) of its mean radius, so
  // that their volumes add up to about the envelope's: they overlap in places and leave gaps
  // in others, and the crown covers about as much of the image as the solid one did (smaller
  // clusters let so much more sky through that the grey histogram left KITTI's spread).
  const int seg = std::max(6, 2 * segments / 3);
  const float mean_r = semi_axes.mean();
  const float r0 = 1.1f * mean_r / std::cbrt(static_cast<float>(clusters));
  Mesh crown;
  for (int i = 0; i < clusters; ++i) {
    const double z = rng.uniform(-0.6, 1.0);
    const double phi = rng.uniform(0.0, kTwoPi);
    const double depth = rng.uniform(0.45, 0.8);
    const double rxy = std::sqrt(1.0 - z * z);
    const Vec3 offset(semi_axes.x() * depth * rxy * std::cos(phi),
                      semi_axes.y() * depth * rxy * std::sin(phi), semi_axes.z() * depth * z);
    const auto r = static_cast<float>(r0 * rng.uniform(0.8, 1.2));
    const auto ry = static_cast<float>(r * rng.uniform(0.85, 1.15));
    const auto rz = static_cast<float>(r * rng.uniform(0.7, 1.0));
    const double spin = rng.uniform(0.0, 3.0);
    Mesh c = make_ellipsoid({r, ry, rz}, seg, std::max(4, seg / 2));
    c.transform(make_transform(Vec3(0, 0, spin), centre.cast<double>() + offset));
    crown.append(c);
  }
  return crown;
}

void build_street_clutter(Scene& scene, const StreetSettings& settings, const StreetLayout& layout,
                          std::uint64_t seed) {
  ClutterBuilder(scene, settings, layout, seed).build();
}

}  // namespace calibench::scenes::street_parts
