calibench_test(test_raycast SOURCES test_raycast.cpp LIBS calibench::raycast calibench::scenes calibench::core)
