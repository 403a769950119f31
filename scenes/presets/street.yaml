# The default calibench scene: a procedural two-lane street with parking lanes, kerbs,
# sidewalks, buildings with window facades, parked cars, street lights, retro-reflective
# signs, trees and fences. Every key is optional except where noted; unknown keys are errors.
name: street
seed: 7                      # drives every random choice of the generator

street:                      # the procedural generator (scenes/street.hpp: StreetSettings)
  length_m: 160
  road_width_m: 10           # kerb to kerb, including the 2 m parking lanes
  sidewalk_width_m: 3
  density: 1.0               # cars, poles, trees, signs: 0 (none) .. 3 (crowded)
  variety: 0.6               # 0 = uniform sizes and colours .. 1 = widely varied
  building_height_min_m: 8
  building_height_max_m: 24
  facade_detail: 2           # 0 flat, 1 recessed windows, 2 + sills and mullions
  curve_segments: 16
  crown_segments: 16

# Extra objects: mesh files (OBJ, PLY, glTF; relative to this file) or primitives.
objects:
  - name: bollard
    primitive: {type: cylinder, radius: 0.1, height: 0.9, segments: 16}
    position: [12.0, -5.6, 0.15]
    material: bollard-paint
    class: pole

materials:
  - name: bollard-paint
    albedo: [0.8, 0.6, 0.05]
    reflectivity: 0.5

sun: {azimuth_deg: 140, elevation_deg: 40, intensity: 3.0}
sky: {zenith: [0.25, 0.45, 0.85], horizon: [0.75, 0.82, 0.9], intensity: 1.0}

# The ego car drives in the right-hand lane (y < 0) along +x.
trajectory:
  type: spline
  speed_mps: 8
  points: [[-60, -1.5, 0], [0, -1.5, 0], [30, -1.4, 0], [60, -1.6, 0]]

rig:
  lidar: hdl64e              # a preset (hdl64e, vlp16, hdl32e, os128) or a beam-table file
  camera: kitti
  # KITTI 2011_09_26 calib_velo_to_cam as a 3x4 [R | t], row-major.
  T_cam_lidar:
    matrix: [7.533745e-03, -9.999714e-01, -6.166020e-04, -4.069766e-03,
             1.480249e-02, 7.280733e-04, -9.998902e-01, -7.631618e-02,
             9.998621e-01, 7.523790e-03, 1.480755e-02, -2.717806e-01]
  T_vehicle_lidar: {translation: [0, 0, 1.73], rotation_deg: [0, 0, 0]}
