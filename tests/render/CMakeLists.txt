if(TARGET calibench_render)
  calibench_test(test_render SOURCES test_render.cpp LIBS calibench::render calibench::scenes
                 calibench::raycast calibench::core)
endif()
