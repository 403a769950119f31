# validate/: metrics, statistics, sweep specs, the sweep runner and its results folder.
file(GLOB VALIDATE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
calibench_module(validate
  SOURCES ${VALIDATE_SOURCES}
  PUBLIC_LIBS calibench::core nlohmann_json::nlohmann_json yaml-cpp
  PRIVATE_LIBS calibench::methods fmt::fmt Threads::Threads)
# methods is PRIVATE: validate's headers name no method type, so what links validate (reports,
# the CLI's report command) does not get the methods through it (DEVELOPERS.md).
if(TARGET calibench_render)
  target_link_libraries(calibench_validate PRIVATE calibench::render)
  target_compile_definitions(calibench_validate PRIVATE CALIBENCH_HAVE_RENDER=1)
endif()
