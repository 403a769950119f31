# Experiment drivers: research programs that use the library as any program would, through
# the module targets and with calibench's warnings. Built only with -DCALIBENCH_EXPERIMENTS=ON;
# nothing in the library, the CLI or the tests depends on them.

# ca_sweep: the validator's sweep runner (validate::run_sweep, what `calibench sweep` calls)
# with only Calib-Anything registered, for machines without the LibTorch modules.
if(TARGET calibench_validate AND TARGET calibench_calib_anything)
  add_executable(ca_sweep ca_sweep.cpp)
  target_link_libraries(ca_sweep PRIVATE calibench_warnings calibench::validate
    calibench::calib_anything calibench::methods calibench::core fmt::fmt)
  set_target_properties(ca_sweep PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()

# lccnet_experiment: the accuracy experiment of methods/lccnet/README.md (analytic scenes,
# ladder training, per-stage evaluation) and `calibench train-ladder` without the rest of the
# CLI, so a CALIBENCH_LEARNING_ONLY build (a GPU machine) has the trainer's command line.
if(TARGET calibench_lccnet AND TARGET CLI11::CLI11)
  add_executable(lccnet_experiment lccnet_experiment.cpp)
  target_include_directories(lccnet_experiment PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(lccnet_experiment PRIVATE calibench_warnings calibench::lccnet CLI11::CLI11)
  set_target_properties(lccnet_experiment PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()

# calibench_nets_experiment: the accuracy experiments of methods/regnet/README.md and
# methods/calibnet/README.md.
if(TARGET calibench_regnet AND TARGET calibench_calibnet AND TARGET CLI11::CLI11)
  add_executable(calibench_nets_experiment nets_experiment.cpp)
  target_include_directories(calibench_nets_experiment PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(calibench_nets_experiment PRIVATE calibench_warnings calibench::calibnet
    calibench::regnet CLI11::CLI11 nlohmann_json::nlohmann_json)
  set_target_properties(calibench_nets_experiment PROPERTIES
    RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()

# ca_diagnose: Calib-Anything's objective on frames with known ground truth
# (methods/calib_anything/README.md).
if(TARGET calibench_calib_anything)
  add_executable(ca_diagnose ca_diagnose.cpp)
  target_link_libraries(ca_diagnose PRIVATE calibench_warnings calibench::calib_anything
    calibench::core)
  set_target_properties(ca_diagnose PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()
