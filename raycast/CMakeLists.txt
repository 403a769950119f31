# Raycast: the Embree world built from a Scene, the LiDAR models and the sensor simulation.
file(GLOB RAYCAST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
calibench_module(raycast
  SOURCES ${RAYCAST_SOURCES}
  PUBLIC_LIBS calibench::scenes embree
  PRIVATE_LIBS yaml-cpp fmt::fmt nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX opencv_imgproc)
target_compile_definitions(calibench_raycast PRIVATE
  CALIBENCH_LIDAR_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data/lidars")
# The LiDAR inner loop: sqrt without errno and selects without trap semantics, so that the
# lane loops vectorise (neither changes any value), and no FMA contraction, so
# that every instruction set gives the same bytes (the output must not depend on the machine).
set_source_files_properties(src/lidar_sim.cpp PROPERTIES
  COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math;-ffp-contract=off")
