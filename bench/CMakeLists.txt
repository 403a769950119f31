# Google Benchmark programs. Each reports ratios against a baseline measured in the same run.
# calibench_bench(name SOURCES ... LIBS ...)
function(calibench_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE calibench_warnings benchmark::benchmark ${ARG_LIBS})
  target_compile_definitions(${name} PRIVATE CALIBENCH_SHARED_DATA="${CALIBENCH_SHARED_DATA}"
    CALIBENCH_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
endfunction()
if(NOT DEFINED CALIBENCH_SHARED_DATA)
  set(CALIBENCH_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data")
endif()

# One line per benchmark program (append only):
if(TARGET calibench_render)
  calibench_bench(bench_render SOURCES bench_render.cpp LIBS calibench::render)
endif()
if(TARGET calibench_raycast)
  calibench_bench(bench_lidar SOURCES bench_lidar.cpp LIBS calibench::raycast calibench::scenes OpenMP::OpenMP_CXX)
endif()
if(TARGET calibench_lccnet)
  calibench_bench(bench_learning SOURCES bench_learning.cpp LIBS calibench::lccnet)
endif()
