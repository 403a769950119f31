calibench_test(test_lccnet SOURCES test_lccnet.cpp LIBS calibench::lccnet)
