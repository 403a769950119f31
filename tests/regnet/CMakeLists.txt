calibench_test(test_regnet SOURCES test_regnet.cpp LIBS calibench::regnet calibench::core)
