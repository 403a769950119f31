# All third-party dependencies, found once, from Debian's packages (see scripts/install-deps.sh).
find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
if(CALIBENCH_LEARNING_ONLY)
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
else()
  # ximgproc (contrib): Calib-Anything's superpixel fallback.
  find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs ximgproc)
endif()
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(fmt REQUIRED)
find_package(OpenEXR REQUIRED)
# OpenMP: calibench::parallel_for (core/parallel.hpp), raycast's LiDAR sweep.
find_package(OpenMP REQUIRED COMPONENTS CXX)
# LibTorch: Debian's libtorch-dev (CPU) or an official CUDA LibTorch via -DCMAKE_PREFIX_PATH.
find_package(Torch REQUIRED)
# Its includes as SYSTEM so -Werror stays on our code.
add_library(calibench_torch INTERFACE)
target_include_directories(calibench_torch SYSTEM INTERFACE ${TORCH_INCLUDE_DIRS})
target_link_libraries(calibench_torch INTERFACE ${TORCH_LIBRARIES})
target_compile_options(calibench_torch INTERFACE ${TORCH_CXX_FLAGS})
if(CALIBENCH_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(CALIBENCH_LEARNING_ONLY)
  # Only lccnet_experiment uses CLI11 here; without it that tool is skipped.
  find_package(CLI11 QUIET)
  return()
endif()

find_package(CLI11 REQUIRED)
find_package(embree 3 REQUIRED)
# libdeflate: the deflate coder of the ground-truth EXR writer (render/src/exr.cpp).
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBDEFLATE REQUIRED IMPORTED_TARGET libdeflate)
find_package(Ceres REQUIRED)
find_package(assimp REQUIRED)
# Debian's PCL pulls VTK, whose CMake config wants MPI::MPI_C: find MPI (C) first.
find_package(MPI REQUIRED COMPONENTS C)
find_package(PCL 1.12 REQUIRED COMPONENTS common kdtree search features filters segmentation sample_consensus)
if(CALIBENCH_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

# PCL exports plain variables; wrap them in one imported target with SYSTEM includes.
add_library(calibench_pcl INTERFACE)
target_include_directories(calibench_pcl SYSTEM INTERFACE ${PCL_INCLUDE_DIRS})
target_link_libraries(calibench_pcl INTERFACE ${PCL_LIBRARIES})
target_compile_definitions(calibench_pcl INTERFACE ${PCL_DEFINITIONS})
