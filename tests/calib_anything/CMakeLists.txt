if(TARGET calibench_calib_anything)
  # test_scene.cpp: the analytic street fixture (also compiled into bench_calib_anything).
  calibench_test(test_calib_anything SOURCES test_calib_anything.cpp test_scene.cpp
    LIBS calibench::calib_anything opencv_imgcodecs)
endif()
