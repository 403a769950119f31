calibench_test(test_core SOURCES test_geometry.cpp test_camera.cpp test_kitti.cpp LIBS calibench::core)
