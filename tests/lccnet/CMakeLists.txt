calibench_test(test_lccnet SOURCES test_lccnet.cpp LIBS calibench::lccnet)
calibench_test(test_reference SOURCES test_reference.cpp LIBS calibench::lccnet)
