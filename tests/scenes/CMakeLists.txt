calibench_test(test_scenes SOURCES test_scenes.cpp LIBS calibench::scenes)
