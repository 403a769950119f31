#include "calibench/scenes/primitives.hpp"

#include <cmath>

namespace calibench::scenes {

namespace {

constexpr float kPi = 3.14159265358979323846f;

using Tri = Eigen::Matrix<std::uint32_t, 3, 1>;

// A flat quad p0 p1 p2 p3 (counter-clockwise seen from the front) with UVs in metres along
// its two edges.
void add_quad(Mesh& mesh, const Vec3f& p0, const Vec3f& p1, const Vec3f& p2, const Vec3f& p3) {
  const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
  const Vec3f n = (p1 - p0).cross(p3 - p0).normalized();
  const float w = (p1 - p0).norm(), h = (p3 - p0).norm();
  mesh.vertices.insert(mesh.vertices.end(), {p0, p1, p2, p3});
  mesh.normals.insert(mesh.normals.end(), {n, n, n, n});
  mesh.uvs.insert(mesh.uvs.end(), {Vec2f(0, 0), Vec2f(w, 0), Vec2f(w, h), Vec2f(0, h)});
  mesh.triangles.emplace_back(base, base + 1, base + 2);
  mesh.triangles.emplace_back(base, base + 2, base + 3);
}

// A closed surface of revolution / ellipsoid grid: rows of rings from bottom to top.
Mesh make_lathe(int segments, const std::vector<Vec3f>& profile /* (radius_x, radius_y, z) */,
                bool cap_bottom, bool cap_top) {
  Mesh mesh;
  const int rings = static_cast<int>(profile.size());
  for (int r = 0; r < rings; ++r) {
    for (int s = 0; s <= segments; ++s) {
      const float a = 2.0f * kPi * static_cast<float>(s) / static_cast<float>(segments);
      const Vec3f& p = profile[static_cast<std::size_t>(r)];
      mesh.vertices.emplace_back(p.x() * std::cos(a), p.y() * std::sin(a), p.z());
      mesh.uvs.emplace_back(static_cast<float>(s) / static_cast<float>(segments),
                            static_cast<float>(r) / static_cast<float>(std::max(1, rings - 1)));
    }
  }
  const auto row = static_cast<std::uint32_t>(segments + 1);
  for (int r = 0; r + 1 < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const std::uint32_t a = static_cast<std::uint32_t>(r) * row + static_cast<std::uint32_t>(s);
      const std::uint32_t b = a + 1, c = a + row, d = a + row + 1;
      if (mesh.vertices[a] != mesh.vertices[b]) mesh.triangles.emplace_back(a, b, d);
      if (mesh.vertices[c] != mesh.vertices[d]) mesh.triangles.emplace_back(a, d, c);
    }
  // Smooth normals from the grid (area-weighted face normals).
  mesh.normals.assign(mesh.vertices.size(), Vec3f::Zero());
  for (const Tri& t : mesh.triangles) {
    const Vec3f n = (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                        .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    for (int k = 0; k < 3; ++k) mesh.normals[t[k]] += n;
  }
  for (Vec3f& n : mesh.normals) n = n.norm() > 0 ? n.normalized() : Vec3f::UnitZ();
  auto cap = [&](int r, bool up) {
    const Vec3f& p = profile[static_cast<std::size_t>(r)];
    if (p.x() <= 0.0f) return;
    const auto centre = static_cast<std::uint32_t>(mesh.vertices.size());
    const Vec3f n = up ? Vec3f::UnitZ() : Vec3f(-Vec3f::UnitZ());
    mesh.vertices.emplace_back(0.0f, 0.0f, p.z());
    mesh.normals.push_back(n);
    mesh.uvs.emplace_back(0.5f, 0.5f);
    for (int s = 0; s <= segments; ++s) {
      const float a = 2.0f * kPi * static_cast<float>(s) / static_cast<float>(segments);
      mesh.vertices.emplace_back(p.x() * std::cos(a), p.y() * std::sin(a), p.z());
      mesh.normals.push_back(n);
      mesh.uvs.emplace_back(0.5f + 0.5f * std::cos(a), 0.5f + 0.5f * std::sin(a));
    }
    for (int s = 0; s < segments; ++s) {
      const std::uint32_t a = centre + 1 + static_cast<std::uint32_t>(s);
      if (up)
        mesh.triangles.emplace_back(centre, a, a + 1);
      else
        mesh.triangles.emplace_back(centre, a + 1, a);
    }
  };
  if (cap_bottom) cap(0, false);
  if (cap_top) cap(rings - 1, true);
  return mesh;
}

}  // namespace

Mesh make_box(const Vec3f& size) {
  const Vec3f h = 0.5f * size;
  Mesh mesh;
  const Vec3f c[8] = {{-h.x(), -h.y(), -h.z()}, {h.x(), -h.y(), -h.z()}, {h.x(), h.y(), -h.z()},
                      {-h.x(), h.y(), -h.z()},  {-h.x(), -h.y(), h.z()}, {h.x(), -h.y(), h.z()},
                      {h.x(), h.y(), h.z()},    {-h.x(), h.y(), h.z()}};
  add_quad(mesh, c[0], c[1], c[5], c[4]);  // -y
  add_quad(mesh, c[1], c[2], c[6], c[5]);  // +x
  add_quad(mesh, c[2], c[3], c[7], c[6]);  // +y
  add_quad(mesh, c[3], c[0], c[4], c[7]);  // -x
  add_quad(mesh, c[4], c[5], c[6], c[7]);  // +z
  add_quad(mesh, c[3], c[2], c[1], c[0]);  // -z
  return mesh;
}

Mesh make_plane(float size_x, float size_y) {
  Mesh mesh;
  const float x = 0.5f * size_x, y = 0.5f * size_y;
  add_quad(mesh, {-x, -y, 0}, {x, -y, 0}, {x, y, 0}, {-x, y, 0});
  return mesh;
}

Mesh make_frustum(float r0, float r1, float height, int segments) {
  segments = std::max(3, segments);
  // Duplicate the rim rings so the side has its own normals and the caps stay flat.
  return make_lathe(segments, {{r0, r0, 0.0f}, {r1, r1, height}}, true, true);
}

Mesh make_cylinder(float radius, float height, int segments) {
  return make_frustum(radius, radius, height, segments);
}

Mesh make_ellipsoid(const Vec3f& semi_axes, int segments, int rings) {
  segments = std::max(3, segments);
  rings = std::max(2, rings);
  std::vector<Vec3f> profile;
  for (int r = 0; r <= rings; ++r) {
    const float phi = -0.5f * kPi + kPi * static_cast<float>(r) / static_cast<float>(rings);
    const float c = std::cos(phi);
    profile.emplace_back(semi_axes.x() * (r == 0 || r == rings ? 0.0f : c),
                         semi_axes.y() * (r == 0 || r == rings ? 0.0f : c),
                         semi_axes.z() * std::sin(phi));
  }
  return make_lathe(segments, profile, false, false);
}

Mesh make_sphere(float radius, int segments, int rings) {
  return make_ellipsoid(Vec3f::Constant(radius), segments, rings);
}

Mesh make_extruded_profile(const std::vector<Vec2f>& profile_xz, float width) {
  Mesh mesh;
  const std::size_t n = profile_xz.size();
  if (n < 3) return mesh;
  const float y0 = -0.5f * width, y1 = 0.5f * width;
  // Sides: one quad per edge. Counter-clockwise in x-z seen from +y means the outward normal of
  // edge (a -> b) is (dz, -dx) in x-z.
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2f& a = profile_xz[i];
    const Vec2f& b = profile_xz[(i + 1) % n];
    add_quad(mesh, {a.x(), y1, a.y()}, {b.x(), y1, b.y()}, {b.x(), y0, b.y()}, {a.x(), y0, a.y()});
  }
  // Caps: a fan from the centroid (the profiles used are star-shaped about it).
  Vec2f centroid = Vec2f::Zero();
  for (const Vec2f& p : profile_xz) centroid += p;
  centroid /= static_cast<float>(n);
  for (int side = 0; side < 2; ++side) {
    const float y = side == 0 ? y1 : y0;
    const Vec3f normal = side == 0 ? Vec3f::UnitY() : Vec3f(-Vec3f::UnitY());
    const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
    mesh.vertices.emplace_back(centroid.x(), y, centroid.y());
    mesh.normals.push_back(normal);
    mesh.uvs.emplace_back(centroid.x(), centroid.y());
    for (const Vec2f& p : profile_xz) {
      mesh.vertices.emplace_back(p.x(), y, p.y());
      mesh.normals.push_back(normal);
      mesh.uvs.emplace_back(p.x(), p.y());
    }
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint32_t a = base + 1 + static_cast<std::uint32_t>(i);
      const std::uint32_t b = base + 1 + static_cast<std::uint32_t>((i + 1) % n);
      // The profile runs counter-clockwise in (x, z); seen from +y that is clockwise, so the
      // +y cap takes (centre, b, a) to face +y.
      if (side == 0)
        mesh.triangles.emplace_back(base, b, a);
      else
        mesh.triangles.emplace_back(base, a, b);
    }
  }
  return mesh;
}

}  // namespace calibench::scenes
