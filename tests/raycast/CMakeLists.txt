# The Embree world, the LiDAR simulation (analytic and statistical, reproducibility) and the
# sequence writer (helpers shared by these files: raycast_fixtures.hpp).
calibench_test(test_raycast SOURCES test_world.cpp test_lidar_sim.cpp test_lidar_reproducibility.cpp
  test_sequence.cpp LIBS calibench::raycast calibench::scenes calibench::core)
# White-box: the simulator's draw keys (raycast/src/lidar_keys.hpp).
target_include_directories(test_raycast PRIVATE ${PROJECT_SOURCE_DIR}/raycast/src)
