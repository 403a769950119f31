# The learned-method commands through the built `calibench` binary: train-ladder, calibrate
# with the ladder it wrote, and import-weights of an official-layout file.
if(TARGET calibench AND TARGET calibench_lccnet)
  calibench_test(test_cli_learning SOURCES test_cli_learning.cpp LIBS calibench::lccnet)
  add_dependencies(test_cli_learning calibench)
endif()

# The command line itself: mistyped subcommands, progress output off a terminal.
if(TARGET calibench)
  calibench_test(test_cli SOURCES test_cli.cpp)
  add_dependencies(test_cli calibench)
endif()
