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
# The learning stack alone: core, the method interface, methods/learning, LCCNet, RegNet,
# CalibNet, the reference methods and their tests (with -DCALIBENCH_EXPERIMENTS=ON also
# lccnet_experiment, the trainer's command line). It needs LibTorch (CPU or CUDA), Eigen, OpenCV, OpenEXR, fmt, yaml-cpp,
# nlohmann-json and OpenMP (the compiler's; core's parallel_for), and not Embree, PCL, VTK, MPI, Ceres, Assimp or libdeflate, so it builds
# where a GPU and an official LibTorch are (README "Learned methods on a GPU").
option(CALIBENCH_LEARNING_ONLY "Build only the learning stack (no Embree, PCL, Ceres, MPI)" OFF)

# Sanitizer builds (README "Fuzzing and sanitizers"): -DCALIBENCH_SANITIZE=address,undefined or
# thread instruments everything built; -DCALIBENCH_FUZZ=ON (with clang++-14) builds the
# libFuzzer harnesses of tests/fuzz, everything instrumented for coverage and ASan/UBSan.
set(CALIBENCH_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined or thread")
option(CALIBENCH_FUZZ "Build the libFuzzer harnesses (clang only)" OFF)
if(CALIBENCH_SANITIZE)
  add_compile_options(-fsanitize=${CALIBENCH_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${CALIBENCH_SANITIZE})
  if(CALIBENCH_SANITIZE MATCHES "thread")
    # core/simd.hpp: no target_clones (their ifunc resolvers crash before TSan is initialised).
    # (core/parallel.cpp also runs parallel_for on std::thread under GCC's __SANITIZE_THREAD__.)
    add_compile_definitions(CALIBENCH_NO_TARGET_CLONES)
  endif()
endif()
if(CALIBENCH_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

include(CalibenchWarnings)
include(CalibenchDependencies)

enable_testing()

# One target per module. The data flow runs one way:
# scene -> Embree world -> LiDAR and camera -> dataset -> frames -> methods -> results -> stats -> report
if(CALIBENCH_LEARNING_ONLY)
  set(CALIBENCH_MODULES core methods)
  set(CALIBENCH_METHOD_DIRS reference learning lccnet regnet calibnet all)
  set(CALIBENCH_TEST_DIRS core learning lccnet regnet calibnet)
else()
  set(CALIBENCH_MODULES core scenes raycast render methods validate reports cli python)
  set(CALIBENCH_METHOD_DIRS reference learning lccnet regnet calibnet calib_anything edges
      mutual_info external all)
  set(CALIBENCH_TEST_DIRS "")  # every folder of tests/
endif()
foreach(module ${CALIBENCH_MODULES})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()

if(CALIBENCH_BUILD_BENCH AND NOT CALIBENCH_LEARNING_ONLY AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
if(CALIBENCH_BUILD_TESTS)
  add_subdirectory(tests)
endif()
# Experiment drivers (tools/): research programs, outside the library and the default build.
option(CALIBENCH_EXPERIMENTS "Build the experiment drivers of tools/" OFF)
if(CALIBENCH_EXPERIMENTS)
  add_subdirectory(tools)
endif()
