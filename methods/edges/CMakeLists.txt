# Edge alignment (Levinson & Thrun, RSS 2013) on Ceres: `edges`.
calibench_module(edges
  SOURCES src/features.cpp src/objective.cpp src/edges.cpp
  PUBLIC_LIBS calibench::methods opencv_core
  PRIVATE_LIBS Ceres::ceres opencv_imgproc fmt::fmt)
