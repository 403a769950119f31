calibench_test(test_calibnet SOURCES test_calibnet.cpp LIBS calibench::calibnet calibench::core)
