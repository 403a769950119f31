calibench_test(test_core SOURCES test_geometry.cpp test_camera.cpp LIBS calibench::core)
