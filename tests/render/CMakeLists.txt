if(TARGET calibench_render)
  # zlib's inflate checks calibench's own deflate streams (the reference decoder).
  find_package(ZLIB REQUIRED)
  calibench_test(test_render SOURCES test_render.cpp LIBS calibench::render calibench::scenes
                 calibench::raycast calibench::core ZLIB::ZLIB)
  # Domain randomisation, the settings patch and the kitti preset (issue #27).
  calibench_test(test_domain_randomization SOURCES test_domain_randomization.cpp
                 LIBS calibench::render calibench::scenes calibench::core)
endif()
