# Calib-Anything (Luo, Yan, Li 2023): zero-training calibration from mask consistency.
# Ceres is not linked: the score is piecewise constant in the pose (points hop between pixels),
# so derivative-based polishing has nothing to follow (see README).
calibench_module(calib_anything
  SOURCES src/settings.cpp src/masks.cpp src/preprocess.cpp src/score.cpp src/search.cpp
          src/calib_anything.cpp src/test_scene.cpp
  PUBLIC_LIBS calibench::methods opencv_core opencv_imgproc
  PRIVATE_LIBS calibench_pcl opencv_imgcodecs opencv_ximgproc OpenMP::OpenMP_CXX fmt::fmt)

# Objective diagnostics on frames with known ground truth (not built by default).
add_executable(ca_diagnose EXCLUDE_FROM_ALL tools/ca_diagnose.cpp)
target_link_libraries(ca_diagnose PRIVATE calibench::calib_anything calibench::core)

# The validator's sweep runner (validate::run_sweep, what `calibench sweep` calls) with only
# this method registered, for machines where the full CLI (LibTorch modules) is not built yet
# (not built by default: `ninja ca_sweep`). It compiles the validate sources itself, without
# the -Werror warnings target, so that a warning in work in progress elsewhere does not stop it.
if(EXISTS ${PROJECT_SOURCE_DIR}/validate/CMakeLists.txt)
  file(GLOB CA_SWEEP_VALIDATE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/validate/src/*.cpp)
  add_executable(ca_sweep EXCLUDE_FROM_ALL tools/ca_sweep.cpp ${CA_SWEEP_VALIDATE_SOURCES})
  target_include_directories(ca_sweep PRIVATE ${PROJECT_SOURCE_DIR}/validate/include)
  target_compile_definitions(ca_sweep PRIVATE CALIBENCH_HAVE_RENDER=1)
  target_link_libraries(ca_sweep PRIVATE calibench::calib_anything calibench_render
    calibench::core calibench::methods nlohmann_json::nlohmann_json yaml-cpp fmt::fmt
    Threads::Threads)
endif()
