# The camera renderer and the synthetic dataset generator. It traces the raycast module's
# Embree world, so it is built only when that module is.
if(NOT TARGET calibench_raycast OR NOT TARGET calibench_scenes)
  message(STATUS "calibench: render module skipped (needs calibench_scenes and calibench_raycast)")
  return()
endif()
file(GLOB RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
calibench_module(render
  SOURCES ${RENDER_SOURCES}
  PUBLIC_LIBS calibench::core calibench::scenes calibench::raycast nlohmann_json::nlohmann_json
  PRIVATE_LIBS OpenEXR::OpenEXR OpenEXR::OpenEXRCore PkgConfig::LIBDEFLATE opencv_imgproc opencv_imgcodecs fmt::fmt Threads::Threads)
