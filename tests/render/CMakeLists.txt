if(TARGET calibench_render)
  # zlib's inflate checks calibench's own deflate streams (the reference decoder).
  find_package(ZLIB REQUIRED)
  # The renderer against analytic answers, the generator, textures and image formation, and the
  # PNG, deflate and EXR encoders, and golden digests of generated sequences (helpers shared by
  # these files: render_fixtures.hpp).
  calibench_test(test_render SOURCES test_render_analytic.cpp test_generate.cpp
                 test_image_formation.cpp test_encoders.cpp test_golden.cpp LIBS calibench::render calibench::scenes
                 calibench::raycast calibench::core ZLIB::ZLIB LABELS threads)
  # Domain randomisation, the settings patch and the kitti preset (issue #27).
  calibench_test(test_domain_randomization SOURCES test_domain_randomization.cpp
                 LIBS calibench::render calibench::scenes calibench::core)
endif()
