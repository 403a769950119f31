if(TARGET calibench_calib_anything)
  calibench_test(test_calib_anything SOURCES test_calib_anything.cpp
    LIBS calibench::calib_anything opencv_imgcodecs)
endif()
