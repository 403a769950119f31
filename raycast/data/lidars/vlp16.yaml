# Velodyne VLP-16 (Puck): 16 lasers from -15 to +15 deg in 2 deg steps, in the
# interleaved firing order of its data sheet. 10 Hz, 0.2 deg azimuth step, 100 m range.
name: vlp16
rotation_hz: 10
firings_per_revolution: 1800
min_range_m: 0.5
max_range_m: 100
range_resolution_m: 0.002
beam_divergence_mrad: 3.0
lasers:
  - [-15.000, 0.0]  # 0
  - [1.000, 0.0]  # 1
  - [-13.000, 0.0]  # 2
  - [3.000, 0.0]  # 3
  - [-11.000, 0.0]  # 4
  - [5.000, 0.0]  # 5
  - [-9.000, 0.0]  # 6
  - [7.000, 0.0]  # 7
  - [-7.000, 0.0]  # 8
  - [9.000, 0.0]  # 9
  - [-5.000, 0.0]  # 10
  - [11.000, 0.0]  # 11
  - [-3.000, 0.0]  # 12
  - [13.000, 0.0]  # 13
  - [-1.000, 0.0]  # 14
  - [15.000, 0.0]  # 15
