# Geometry, camera models, KITTI I/O, datasets and overlays (helpers of the KITTI and dataset
# files: kitti_fixtures.hpp). The label `core` marks the tests of calibench_core alone, which
# CI also runs under ASan + UBSan (`scripts/run.sh sanitize core`).
calibench_test(test_core SOURCES test_geometry.cpp test_camera.cpp test_kitti.cpp test_datasets.cpp
  test_overlay.cpp test_scan_rings.cpp LIBS calibench::core LABELS core)
