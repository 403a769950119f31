# Mutual information of reflectivity and grey level (Pandey et al., JFR 2015) on Ceres:
# `mutual_info`.
calibench_module(mutual_info
  SOURCES src/histogram.cpp src/objective.cpp src/mutual_info.cpp
  PUBLIC_LIBS calibench::methods
  PRIVATE_LIBS Ceres::ceres opencv_core opencv_imgproc fmt::fmt)
