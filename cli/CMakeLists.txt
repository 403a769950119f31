# The `calibench` executable: main.cpp plus one cmd_*.cpp per subcommand.
file(GLOB CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(calibench ${CLI_SOURCES})
target_link_libraries(calibench PRIVATE calibench_warnings CLI11::CLI11 calibench::core)
# Modules link in as they appear.
foreach(module scenes raycast render methods methods_all validate reports)
  if(TARGET calibench_${module})
    target_link_libraries(calibench PRIVATE calibench::${module})
  endif()
endforeach()
# Extra libraries a subcommand needs (e.g. method modules) are listed in cli/extra_libs.cmake.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/extra_libs.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/extra_libs.cmake)
endif()
set_target_properties(calibench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
