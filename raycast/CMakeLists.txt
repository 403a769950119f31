# Raycast: the Embree world built from a Scene, the LiDAR models and the sensor simulation.
file(GLOB RAYCAST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
calibench_module(raycast
  SOURCES ${RAYCAST_SOURCES}
  PUBLIC_LIBS calibench::scenes embree
  PRIVATE_LIBS yaml-cpp fmt::fmt nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX opencv_imgproc)
target_compile_definitions(calibench_raycast PRIVATE
  CALIBENCH_LIDAR_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data/lidars")
