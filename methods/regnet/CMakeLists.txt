# RegNet (Schneider et al. 2017) on the shared learning layer.
calibench_module(regnet
  SOURCES src/regnet.cpp src/loss.cpp src/register.cpp
  PUBLIC_LIBS calibench::learning calibench::methods calibench::core calibench_torch)
# LibTorch's headers dominate compile time: one translation unit parses them once.
set_target_properties(calibench_regnet PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
