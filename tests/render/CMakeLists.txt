if(TARGET calibench_render)
  # zlib's inflate checks calibench's own deflate streams (the reference decoder).
  find_package(ZLIB REQUIRED)
  calibench_test(test_render SOURCES test_render.cpp LIBS calibench::render calibench::scenes
                 calibench::raycast calibench::core ZLIB::ZLIB)
endif()
