// The procedural street's mesh helpers and the helpers that add its materials and objects
// (street_parts.hpp).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <utility>

#include "street_parts.hpp"

namespace calibench::scenes::street_parts {

// A planar quad p0..p3 wound so that its normal faces `facing`, split into cells of at most
// `cell` metres (0 = one cell). UVs are in metres scaled by 1 / tile (texture repeats).
void add_quad(Mesh& mesh, Vec3f p0, Vec3f p1, Vec3f p2, Vec3f p3, const Vec3f& facing,
              float cell, float tile) {
  if ((p1 - p0).cross(p3 - p0).dot(facing) < 0.0f) {
    std::swap(p1, p3);
  }
  const Vec3f n = (p1 - p0).cross(p3 - p0).normalized();
  const float w = (p1 - p0).norm(), h = (p3 - p0).norm();
  const int nu = cell > 0.0f ? std::max(1, static_cast<int>(std::ceil(w / cell))) : 1;
  const int nv = cell > 0.0f ? std::max(1, static_cast<int>(std::ceil(h / cell))) : 1;
  const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
  for (int j = 0; j <= nv; ++j)
    for (int i = 0; i <= nu; ++i) {
      const float a = static_cast<float>(i) / static_cast<float>(nu);
      const float b = static_cast<float>(j) / static_cast<float>(nv);
      // Bilinear (the quads are planar parallelograms or rectangles).
      mesh.vertices.push_back((1 - a) * (1 - b) * p0 + a * (1 - b) * p1 + a * b * p2 +
                              (1 - a) * b * p3);
      mesh.normals.push_back(n);
      mesh.uvs.emplace_back(a * w / tile, b * h / tile);
    }
  const auto row = static_cast<std::uint32_t>(nu + 1);
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const std::uint32_t a =
          base + static_cast<std::uint32_t>(j) * row + static_cast<std::uint32_t>(i);
      mesh.triangles.emplace_back(a, a + 1, a + row + 1);
      mesh.triangles.emplace_back(a, a + row + 1, a + row);
    }
}

// An axis-aligned box from lo to hi, faces tessellated and UV-tiled like add_quad.
void add_box(Mesh& mesh, const Vec3f& lo, const Vec3f& hi, float cell, float tile, bool bottom) {
  const Vec3f c = 0.5f * (lo + hi);
  auto corner = [&](int i) {
    return Vec3f(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(), i & 4 ? hi.z() : lo.z());
  };
  const int faces[6][4] = {{0, 1, 5, 4}, {2, 3, 7, 6}, {0, 2, 6, 4},
                           {1, 3, 7, 5}, {4, 5, 7, 6}, {0, 1, 3, 2}};
  for (int f = 0; f < 6; ++f) {
    if (f == 5 && !bottom) continue;
    const Vec3f p0 = corner(faces[f][0]), p1 = corner(faces[f][1]);
    const Vec3f p2 = corner(faces[f][2]), p3 = corner(faces[f][3]);
    const Vec3f centre = 0.25f * (p0 + p1 + p2 + p3);
    add_quad(mesh, p0, p1, p2, p3, centre - c, cell, tile);
  }
}

Mesh placed(Mesh mesh, const Vec3f& position, float yaw) {
  SE3 T = SE3::Identity();
  T.linear() = Eigen::AngleAxisd(static_cast<double>(yaw), Vec3::UnitZ()).toRotationMatrix();
  T.translation() = position.cast<double>();
  mesh.transform(T);
  return mesh;
}

int add_street_material(Scene& scene, const std::string& name, const Vec3f& albedo,
                        float reflectivity, bool retro, int texture, float roughness) {
  Material m;
  m.name = name;
  m.albedo = albedo;
  m.reflectivity = reflectivity;
  m.retro_reflective = retro;
  m.texture = texture;
  m.roughness = roughness;
  return scene.add_material(m);
}

void add_street_object(Scene& scene, const std::string& name, Mesh mesh, int material,
                       SemanticClass cls, std::uint32_t instance) {
  if (mesh.empty()) return;
  scene.objects.push_back({name, std::move(mesh), material, cls, instance});
}

}  // namespace calibench::scenes::street_parts
