# A narrow urban canyon: tall buildings close to a one-way street, dense parking, few trees.
# Many planar facades and long straight edges, short ranges, strong occlusion.
name: canyon
seed: 11
street:
  length_m: 140
  road_width_m: 8            # one 4 m lane plus two parking lanes
  sidewalk_width_m: 2
  density: 1.6
  variety: 0.8
  building_height_min_m: 18
  building_height_max_m: 40
  building_setback_m: 0.0
  tree_spacing_m: 40
  facade_detail: 2
trajectory:
  type: spline
  speed_mps: 6
  points: [[-55, 0, 0], [55, 0, 0]]
rig:
  lidar: hdl64e
  camera: kitti
