#pragma once
// Procedural primitive meshes, built in a local frame (z up) with per-vertex normals and UVs.
#include "calibench/scenes/scene.hpp"

namespace calibench::scenes {

/// Axis-aligned box centred at the origin with the given full extents (m). Flat-shaded;
/// UVs in metres (u along the face's first axis) so textures tile by size.
Mesh make_box(const Vec3f& size);
/// Rectangle in the z = 0 plane, centred, facing +z; UVs in metres.
Mesh make_plane(float size_x, float size_y);
/// Cylinder along +z from z = 0 to z = height, with caps.
Mesh make_cylinder(float radius, float height, int segments = 16);
/// Cone / frustum along +z from radius r0 at z = 0 to r1 at z = height, with caps.
Mesh make_frustum(float r0, float r1, float height, int segments = 16);
/// UV sphere centred at the origin. Triangles face outwards.
Mesh make_sphere(float radius, int segments = 24, int rings = 12);
/// Ellipsoid with semi-axes (a, b, c), outward-facing.
Mesh make_ellipsoid(const Vec3f& semi_axes, int segments = 16, int rings = 8);
/// Extrude a closed counter-clockwise polygon in the x-z plane along y by `width`,
/// centred on y = 0 (car bodies are side profiles extruded across the car).
Mesh make_extruded_profile(const std::vector<Vec2f>& profile_xz, float width);

}  // namespace calibench::scenes
