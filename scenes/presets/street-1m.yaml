# The benchmark scene: the default street with its flat surfaces tessellated and its round
# parts finely segmented, about 1M triangles, as a scanned or artist-made asset would be.
# Same layout as street.yaml (same seed and generator settings apart from mesh resolution).
name: street-1m
seed: 7
street:
  length_m: 160
  road_width_m: 10
  sidewalk_width_m: 3
  density: 1.0
  variety: 0.6
  building_height_min_m: 8
  building_height_max_m: 24
  facade_detail: 2
  curve_segments: 32
  crown_segments: 64
  tessellation_m: 0.25
trajectory:
  type: spline
  speed_mps: 8
  points: [[-60, -1.5, 0], [0, -1.5, 0], [30, -1.4, 0], [60, -1.6, 0]]
rig:
  lidar: hdl64e
