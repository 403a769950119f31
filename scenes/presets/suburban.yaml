# An open suburban road: low houses set back behind fences, wide sidewalks, many trees,
# sparse parking and long sight lines (ranges up to the sensor's 120 m).
name: suburban
seed: 23
street:
  length_m: 220
  road_width_m: 11
  sidewalk_width_m: 4
  building_setback_m: 6
  density: 0.7
  variety: 1.0
  building_height_min_m: 4
  building_height_max_m: 9
  tree_spacing_m: 9
  facade_detail: 1
trajectory:
  type: spline
  speed_mps: 12
  points: [[-90, -1.8, 0], [0, -1.8, 0], [90, -1.8, 0]]
rig:
  lidar: hdl64e
