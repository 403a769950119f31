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
# The per-pixel sources carry AVX2 clones of their hot functions (core/simd.hpp): no FMA
# contraction, so that both versions give the same bits on every machine, and sqrt without
# errno and selects without trap semantics, so that the lane loops vectorise (neither changes
# any value).
set_source_files_properties(src/renderer.cpp src/texture.cpp src/texture_fbm_batch.cpp
  src/image_formation.cpp PROPERTIES
  COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math;-ffp-contract=off")
