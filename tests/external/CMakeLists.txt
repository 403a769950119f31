# The external method against hostile workers (C++), and the Python package with pytest.
calibench_test(test_external SOURCES test_external.cpp
  LIBS calibench::external calibench::validate calibench::methods_all calibench::core)
target_compile_definitions(test_external PRIVATE CALIBENCH_PYTHON="${CALIBENCH_PYTHON_EXECUTABLE}")

if(TARGET calibench_python)
  # pytest from ctest: the package from this build tree, the calibench command beside it. Two
  # entries so that ctest -j runs the sweeps beside the rest.
  set(env "PYTHONPATH=${CALIBENCH_PYTHON_DIR};CALIBENCH_BIN=${CMAKE_BINARY_DIR}/bin/calibench;CALIBENCH_SOURCE_DIR=${CMAKE_SOURCE_DIR};CALIBENCH_SHARED_DATA=${CALIBENCH_SHARED_DATA};CALIBENCH_PYTHON=${CALIBENCH_PYTHON_EXECUTABLE}")
  foreach(part "python.calibench;not sweep" "python.calibench.sweeps;sweep")
    list(GET part 0 name)
    list(GET part 1 selection)
    add_test(NAME ${name}
      COMMAND ${CALIBENCH_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider -k "${selection}"
              ${CMAKE_CURRENT_SOURCE_DIR}/test_python.py)
    set_tests_properties(${name} PROPERTIES TIMEOUT 300 ENVIRONMENT "${env}")
  endforeach()
  # The sweeps (edge-align against identity, 48 trials; the end-to-end sweep with kill,
  # resume, shards, merge and report) take 1 to 3 minutes each on 2 cores: label long.
  set_tests_properties(python.calibench.sweeps PROPERTIES TIMEOUT 900 LABELS long)
endif()
