include(GoogleTest)

# calibench_test(name SOURCES ... LIBS ... [LABELS ...] [TIMEOUT s])
# Tests read the real KITTI samples from ../shared/data (CALIBENCH_SHARED_DATA).
# Label long-running tests "long": the default test command excludes them (ctest -LE long).
# CALIBENCH_SHARED (the folder holding data/, as for the CLI) overrides the default when set at
# configure time.
if(DEFINED ENV{CALIBENCH_SHARED})
  set(CALIBENCH_SHARED_DEFAULT "$ENV{CALIBENCH_SHARED}/data")
else()
  set(CALIBENCH_SHARED_DEFAULT "${CMAKE_SOURCE_DIR}/../shared/data")
endif()
set(CALIBENCH_SHARED_DATA "${CALIBENCH_SHARED_DEFAULT}" CACHE PATH "KITTI sample data for tests")
if(NOT EXISTS "${CALIBENCH_SHARED_DATA}/kitti-object" OR
   NOT EXISTS "${CALIBENCH_SHARED_DATA}/kitti-raw-calib")
  message(WARNING "calibench: the real KITTI samples are not at ${CALIBENCH_SHARED_DATA} "
    "(kitti-object, kitti-raw-calib): the tests that check against real KITTI will fail, each "
    "naming the missing file. Put the samples in ../shared/data beside the repository, or set "
    "CALIBENCH_SHARED to the folder that holds data/ and configure a new build folder.")
endif()
function(calibench_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS;PROPERTIES" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE calibench_warnings GTest::gtest GTest::gtest_main ${ARG_LIBS})
  target_compile_definitions(${name} PRIVATE
    CALIBENCH_SHARED_DATA="${CALIBENCH_SHARED_DATA}"
    CALIBENCH_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    CALIBENCH_BINARY_DIR="${CMAKE_BINARY_DIR}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  if(CALIBENCH_SANITIZE)
    # Instrumented code runs several times slower (the Jets of Ceres and LibTorch's CPU
    # kernels most): a sweep of mutual_info fits took over 600 s under ASan on 2 cores.
    math(EXPR ARG_TIMEOUT "${ARG_TIMEOUT} * 5")
  endif()
  set(props TIMEOUT ${ARG_TIMEOUT})
  if(ARG_LABELS)
    list(APPEND props LABELS "${ARG_LABELS}")
  endif()
  list(APPEND props ${ARG_PROPERTIES})  # more ctest properties, e.g. FIXTURES_REQUIRED x
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${props})
endfunction()

file(GLOB test_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir ${test_dirs})
  get_filename_component(dir_name ${dir} NAME)
  if(CALIBENCH_TEST_DIRS AND NOT dir_name IN_LIST CALIBENCH_TEST_DIRS)
    continue()
  endif()
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# The learning stack configures without the geometry stack (README "Learned methods on a GPU"):
# with these packages made unfindable, any find_package(... REQUIRED) of them would fail.
if(NOT CALIBENCH_LEARNING_ONLY)
  set(no_geometry_stack "")
  foreach(pkg embree PCL VTK MPI Ceres assimp PkgConfig benchmark)
    list(APPEND no_geometry_stack -DCMAKE_DISABLE_FIND_PACKAGE_${pkg}=ON)
  endforeach()
  add_test(NAME Build.LearningOnlyNeedsNoGeometryStack
    COMMAND ${CMAKE_COMMAND} -S ${CMAKE_SOURCE_DIR} -B ${CMAKE_BINARY_DIR}/learning-only-check
      -G ${CMAKE_GENERATOR} -DCALIBENCH_LEARNING_ONLY=ON -DCALIBENCH_WERROR=${CALIBENCH_WERROR}
      ${no_geometry_stack})
  set_tests_properties(Build.LearningOnlyNeedsNoGeometryStack PROPERTIES TIMEOUT 300
    FIXTURES_REQUIRED learning_only_fresh)
  # A fresh folder each time: a cache left by an earlier run would keep its old -D settings.
  add_test(NAME Build.LearningOnlyCheckFolderCleared
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${CMAKE_BINARY_DIR}/learning-only-check)
  set_tests_properties(Build.LearningOnlyCheckFolderCleared PROPERTIES
    FIXTURES_SETUP learning_only_fresh)
endif()

# Module dependencies run one way, in includes and CMake links (DEVELOPERS.md); the self-test
# shows the checker finds each kind of violation.
find_program(CALIBENCH_DEPS_PYTHON NAMES python3 REQUIRED)
add_test(NAME Build.ModuleDependenciesRunOneWay
  COMMAND ${CALIBENCH_DEPS_PYTHON} ${CMAKE_SOURCE_DIR}/scripts/check-module-deps.py ${CMAKE_SOURCE_DIR})
add_test(NAME Build.ModuleDependencyCheckFindsViolations
  COMMAND ${CALIBENCH_DEPS_PYTHON} ${CMAKE_SOURCE_DIR}/scripts/check-module-deps.py --self-test)
# Issue #27's sim-to-real ratio and its bootstrap intervals, by trial and by frame.
add_test(NAME Scripts.SimToRealRatioSelfTest
  COMMAND ${CALIBENCH_DEPS_PYTHON} ${CMAKE_SOURCE_DIR}/scripts/sim-to-real-ratio.py --self-test)
