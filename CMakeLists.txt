cmake_minimum_required(VERSION 3.18)
# C is enabled because Debian's VTK (pulled in by PCL) needs MPI::MPI_C.
project(calibench VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

option(CALIBENCH_WERROR "Treat warnings in calibench's own code as errors" ON)
option(CALIBENCH_BUILD_TESTS "Build the GoogleTest suite" ON)
option(CALIBENCH_BUILD_BENCH "Build the Google Benchmark programs" ON)

include(CalibenchWarnings)
include(CalibenchDependencies)

enable_testing()

# One target per module. The data flow runs one way:
# scene -> Embree world -> LiDAR and camera -> dataset -> frames -> methods -> results -> stats -> report
foreach(module core scenes raycast render methods validate reports cli)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()

if(CALIBENCH_BUILD_BENCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
if(CALIBENCH_BUILD_TESTS)
  add_subdirectory(tests)
endif()
