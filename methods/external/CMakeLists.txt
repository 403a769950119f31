# `external`: methods in any language, run as persistent worker processes over JSON lines
# (PROTOCOL.md). Depends on core and the method interface only.
calibench_module(external
  SOURCES src/external.cpp src/frame_files.cpp src/protocol.cpp src/worker_pool.cpp
          src/worker_process.cpp
  PUBLIC_LIBS calibench::methods nlohmann_json::nlohmann_json
  PRIVATE_LIBS fmt::fmt Threads::Threads)
# Workers find this build's `calibench` Python package (python/) without any set-up.
target_compile_definitions(calibench_external PRIVATE
  CALIBENCH_PYTHON_PACKAGE_DIR="${CMAKE_BINARY_DIR}/python")
