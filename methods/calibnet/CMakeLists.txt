# CalibNet (Iyer et al. 2018) on the shared learning layer.
calibench_module(calibnet
  SOURCES src/lie.cpp src/spatial_transformer.cpp src/losses.cpp src/calibnet.cpp src/method.cpp
  PUBLIC_LIBS calibench::learning calibench::methods calibench::core calibench_torch)
# LibTorch's headers dominate compile time: one translation unit parses them once.
set_target_properties(calibench_calibnet PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)

# The accuracy experiments of methods/regnet/README.md and methods/calibnet/README.md.
if(TARGET calibench_regnet AND TARGET CLI11::CLI11)
  # Not built by default (ninja calibench_nets_experiment): a research driver, not part of CI.
  add_executable(calibench_nets_experiment EXCLUDE_FROM_ALL tools/nets_experiment.cpp)
  target_link_libraries(calibench_nets_experiment PRIVATE calibench_warnings calibench::calibnet
    calibench::regnet CLI11::CLI11 nlohmann_json::nlohmann_json)
  set_target_properties(calibench_nets_experiment PROPERTIES RUNTIME_OUTPUT_DIRECTORY
    ${CMAKE_BINARY_DIR}/bin)
endif()
