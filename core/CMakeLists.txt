file(GLOB CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
calibench_module(core
  SOURCES ${CORE_SOURCES}
  PUBLIC_LIBS Eigen3::Eigen opencv_core opencv_imgproc opencv_imgcodecs fmt::fmt yaml-cpp
    Threads::Threads
  PRIVATE_LIBS OpenEXR::OpenEXR OpenMP::OpenMP_CXX)
target_include_directories(calibench_core SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(calibench_core PRIVATE CALIBENCH_VERSION_STRING="${PROJECT_VERSION}")
