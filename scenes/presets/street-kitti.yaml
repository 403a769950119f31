# The street of the `kitti` generate preset (issue #27): the default street measured against
# KITTI with `calibench compare-domains` and changed where the measurement said so. KITTI's
# scans reach farther (95th percentile range 24-37 m against the default street's 19 m): a
# longer street with open ends, buildings set back behind front gardens, wider sidewalks and
# fewer parked cars. See render/README.md (calibration to KITTI) for the measured table.
name: street-kitti
seed: 7

street:
  length_m: 400
  road_width_m: 11
  sidewalk_width_m: 3.5
  building_setback_m: 5.0
  parked_car_spacing_m: 16
  density: 2.0
  variety: 0.8
  building_height_min_m: 6
  building_height_max_m: 20
  facade_detail: 2
  curve_segments: 16
  crown_segments: 16
  # Edge content in geometry (issue #27): KITTI's Canny edges lie in foliage with gaps against
  # the sky, hedges, railings, bollards and wires, which the LiDAR sees too.
  crown_clusters: 24
  hedge_coverage: 0.6
  railing_coverage: 0.3
  bollard_spacing_m: 8
  overhead_wires: true

objects:
  - name: bollard
    primitive: {type: cylinder, radius: 0.1, height: 0.9, segments: 16}
    position: [12.0, -6.1, 0.15]
    material: bollard-paint
    class: pole

materials:
  - name: bollard-paint
    albedo: [0.8, 0.6, 0.05]
    reflectivity: 0.5

sun: {azimuth_deg: 140, elevation_deg: 40, intensity: 6.0}
sky: {zenith: [0.21, 0.27, 0.4], horizon: [1.0, 1.0, 1.0], intensity: 2.4}

trajectory:
  type: spline
  speed_mps: 8
  points: [[-60, -1.6, 0], [0, -1.6, 0], [30, -1.5, 0], [60, -1.7, 0]]

rig:
  lidar: hdl64e
  camera: kitti
  T_cam_lidar:
    matrix: [7.533745e-03, -9.999714e-01, -6.166020e-04, -4.069766e-03,
             1.480249e-02, 7.280733e-04, -9.998902e-01, -7.631618e-02,
             9.998621e-01, 7.523790e-03, 1.480755e-02, -2.717806e-01]
  T_vehicle_lidar: {translation: [0, 0, 1.73], rotation_deg: [0, 0, 0]}
