# Scenes: YAML scene files, mesh loading (Assimp), primitives and the procedural street.
# No Embree here: the raycast module builds the Embree world from a Scene.
file(GLOB SCENES_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
calibench_module(scenes
  SOURCES ${SCENES_SOURCES}
  PUBLIC_LIBS calibench::core
  PRIVATE_LIBS yaml-cpp assimp::assimp fmt::fmt opencv_imgproc opencv_imgcodecs)
target_compile_definitions(calibench_scenes PRIVATE
  CALIBENCH_SCENES_PRESETS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/presets")
