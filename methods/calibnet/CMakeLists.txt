# CalibNet (Iyer et al. 2018) on the shared learning layer.
calibench_module(calibnet
  SOURCES src/lie.cpp src/spatial_transformer.cpp src/losses.cpp src/calibnet.cpp src/method.cpp
  PUBLIC_LIBS calibench::learning calibench::methods calibench::core calibench_torch)
# LibTorch's headers dominate compile time: one translation unit parses them once.
set_target_properties(calibench_calibnet PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
