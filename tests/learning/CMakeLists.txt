calibench_test(test_learning SOURCES test_learning.cpp LIBS calibench::learning)
