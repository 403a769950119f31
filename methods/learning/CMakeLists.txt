# The shared learning layer: training data, trainer, checkpoints, ladders, the generic learned
# Method. Depends only on core, methods and LibTorch (no Embree, PCL or CLI), so it builds
# anywhere LibTorch and Eigen exist, CPU or CUDA.
file(GLOB LEARNING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
calibench_module(learning
  SOURCES ${LEARNING_SOURCES}
  PUBLIC_LIBS calibench::core calibench::methods calibench_torch
  PRIVATE_LIBS nlohmann_json::nlohmann_json)
