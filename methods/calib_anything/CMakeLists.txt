# Calib-Anything (Luo, Yan, Li 2023): zero-training calibration from mask consistency.
# Ceres is not linked: the score is piecewise constant in the pose (points hop between pixels),
# so derivative-based polishing has nothing to follow (see README).
calibench_module(calib_anything
  SOURCES src/settings.cpp src/masks.cpp src/preprocess.cpp src/score.cpp src/search.cpp
          src/edge_refine.cpp src/calib_anything.cpp
  PUBLIC_LIBS calibench::methods opencv_core opencv_imgproc
  PRIVATE_LIBS calibench_pcl opencv_imgcodecs opencv_ximgproc OpenMP::OpenMP_CXX fmt::fmt)
