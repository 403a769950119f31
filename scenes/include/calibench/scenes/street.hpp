#pragma once
// The procedural street: a seeded, reproducible scene with the features calibration methods
// align on (edges, poles, planes), built without any assets.
#include <cstdint>

#include "calibench/scenes/scene.hpp"

namespace calibench::scenes {

struct StreetSettings {
  double length_m = 160.0;        ///< street length along the world x axis (m)
  double road_width_m = 10.0;     ///< kerb to kerb (m): two lanes plus the parking lanes
  double sidewalk_width_m = 3.0;  ///< each side (m)
  double kerb_height_m = 0.15;    ///< (m)
  double density = 1.0;           ///< scales the number of cars, poles, trees, signs (0..3)
  double variety = 0.5;           ///< 0 = uniform sizes and colours, 1 = widely varied
  double building_height_min_m = 8.0;
  double building_height_max_m = 24.0;
  double building_setback_m = 0.5;    ///< gap between sidewalk and facade (m)
  double parked_car_spacing_m = 9.0;  ///< mean spacing along each kerb at density 1 (m)
  double tree_spacing_m = 14.0;       ///< mean spacing at density 1 (m)
  double pole_spacing_m = 25.0;       ///< street lights, each side (m)
  double sign_spacing_m = 40.0;       ///< traffic signs, each side (m)
  bool fences = true;                 ///< fences in the gaps between buildings
  bool buildings = true;
  int facade_detail = 1;    ///< 0 = flat facades, 1 = recessed windows, 2 = + window frames
  int curve_segments = 12;  ///< segments of round parts (poles, trunks, wheels)
  int crown_segments = 14;  ///< segments around a tree crown (rings = half of it)
  /// Split flat surfaces (road, sidewalks, walls) into cells of at most this size (m), as a
  /// scanned mesh would be; 0 keeps them as single quads. Only the triangle count changes.
  double tessellation_m = 0.0;
  double parking_lane_width_m = 2.0;  ///< inside road_width_m, each side; 0 = none
  bool crosswalk = true;

  // Edge content in geometry (issue #27), each off by default so that a street without these
  // keys is the street as before. Each draws from its own random stream.
  /// Each tree crown made of this many smaller leaf clusters with gaps between them, the sky
  /// showing through (0: one to three solid blobs). [0, 64]
  int crown_clusters = 0;
  /// Share of the frontage with hedges (kVegetation) in the front gardens, behind the
  /// sidewalks; needs building_setback_m >= 0.8. [0, 1]
  double hedge_coverage = 0.0;
  /// Share of the kerbs with low metal railings (kFence) along the sidewalk. [0, 1]
  double railing_coverage = 0.0;
  /// Mean spacing of bollards (kPole) along the kerbs, each side (m); 0: none, else >= 1.
  double bollard_spacing_m = 0.0;
  /// Overhead wires (kPole, 1.2 cm thick) between consecutive street lights on each side.
  bool overhead_wires = false;
};

/// Append the street to `scene` (materials, textures and objects), seeded by `seed`. Objects
/// that are "things" get consecutive instance ids after the scene's current maximum. The street
/// runs along +x from x = -length/2 to +length/2, the road centre line on y = 0, ground at z = 0.
void generate_street(Scene& scene, const StreetSettings& settings, std::uint64_t seed);

}  // namespace calibench::scenes
