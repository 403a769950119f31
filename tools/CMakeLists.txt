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
