calibench_test(test_learning SOURCES test_learning.cpp test_torch_file.cpp LIBS calibench::learning)
