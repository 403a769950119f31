# reports/: HTML / Markdown / CSV reports from sweep results folders (figures drawn by gnuplot).
file(GLOB REPORTS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
set(reports_public calibench::core nlohmann_json::nlohmann_json)
if(TARGET calibench_validate)
  list(APPEND reports_public calibench::validate)
endif()
calibench_module(reports
  SOURCES ${REPORTS_SOURCES}
  PUBLIC_LIBS ${reports_public}
  PRIVATE_LIBS yaml-cpp fmt::fmt opencv_imgproc opencv_imgcodecs)
if(TARGET calibench_validate)
  target_compile_definitions(calibench_reports PUBLIC CALIBENCH_HAVE_VALIDATE=1)
endif()
# The literature numbers ship with the sources; the report reads them from here by default.
target_compile_definitions(calibench_reports PRIVATE
  CALIBENCH_REPORTS_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
