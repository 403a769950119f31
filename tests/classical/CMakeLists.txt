if(TARGET calibench_edges AND TARGET calibench_mutual_info)
  calibench_test(test_classical SOURCES test_classical.cpp
    LIBS calibench::edges calibench::mutual_info calibench::methods_all calibench::validate
         calibench_render calibench::core)
endif()
