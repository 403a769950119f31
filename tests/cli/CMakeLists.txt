# The learned-method commands through the built `calibench` binary: train-ladder, calibrate
# with the ladder it wrote, and import-weights of an official-layout file.
if(TARGET calibench AND TARGET calibench_lccnet)
  calibench_test(test_cli_learning SOURCES test_cli_learning.cpp LIBS calibench::lccnet)
  add_dependencies(test_cli_learning calibench)
  # The reference weights in weights/ (issue #20): sha256, budget, and a quick held-out check.
  calibench_test(test_shipped_weights SOURCES test_shipped_weights.cpp
    LIBS calibench::methods_all calibench::learning)
  add_dependencies(test_shipped_weights calibench)
endif()

# The command line itself: mistyped subcommands, progress output off a terminal.
if(TARGET calibench)
  calibench_test(test_cli SOURCES test_cli.cpp)
  add_dependencies(test_cli calibench)
endif()
