# The shared learning layer: training data, trainer, checkpoints, ladders, the generic learned
# Method. Depends only on core, methods and LibTorch (no Embree, PCL or CLI), so it builds
# anywhere LibTorch and Eigen exist, CPU or CUDA.
# OpenSSL's SHA-256 (libcrypto) checks the shipped reference weights (learning/reference.hpp).
# Found directly: CMake's FindOpenSSL calls pkg_check_modules whenever PKG_CONFIG_FOUND is set,
# which breaks the learning-only configuration (no PkgConfig there).
find_path(CALIBENCH_OPENSSL_INCLUDE_DIR openssl/evp.h REQUIRED)
find_library(CALIBENCH_CRYPTO_LIBRARY crypto REQUIRED)
add_library(calibench_openssl_crypto INTERFACE)
target_include_directories(calibench_openssl_crypto SYSTEM INTERFACE ${CALIBENCH_OPENSSL_INCLUDE_DIR})
target_link_libraries(calibench_openssl_crypto INTERFACE ${CALIBENCH_CRYPTO_LIBRARY})
file(GLOB LEARNING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
calibench_module(learning
  SOURCES ${LEARNING_SOURCES}
  PUBLIC_LIBS calibench::core calibench::methods calibench_torch
  PRIVATE_LIBS nlohmann_json::nlohmann_json calibench_openssl_crypto)
# The reference weights of the source tree this calibench is built from (weights/).
target_compile_definitions(calibench_learning PRIVATE
  CALIBENCH_WEIGHTS_DIR="${PROJECT_SOURCE_DIR}/weights")
