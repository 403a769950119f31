calibench_test(test_raycast SOURCES test_raycast.cpp LIBS calibench::raycast calibench::scenes calibench::core)
# White-box: the simulator's draw keys (raycast/src/lidar_keys.hpp).
target_include_directories(test_raycast PRIVATE ${PROJECT_SOURCE_DIR}/raycast/src)
