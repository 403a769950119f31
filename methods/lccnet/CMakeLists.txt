# LCCNet on the shared learning layer.
calibench_module(lccnet
  SOURCES src/lccnet.cpp src/register.cpp
  PUBLIC_LIBS calibench::learning
  PRIVATE_LIBS)
# The accuracy experiment of README.md (analytic scenes, ladder training, per-stage evaluation)
# without the full CLI: the trainer's command line in a CALIBENCH_LEARNING_ONLY build.
if(TARGET CLI11::CLI11)
  add_executable(lccnet_experiment tools/lccnet_experiment.cpp)
  target_link_libraries(lccnet_experiment PRIVATE calibench_warnings calibench::lccnet CLI11::CLI11)
  set_target_properties(lccnet_experiment PROPERTIES RUNTIME_OUTPUT_DIRECTORY
    ${CMAKE_BINARY_DIR}/bin)
endif()
