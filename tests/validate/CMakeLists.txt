calibench_test(test_validate SOURCES test_validate.cpp
  LIBS calibench::validate calibench::methods_all calibench::core)
