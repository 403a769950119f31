# `calibench slurm` end to end through the built `calibench` binary: on a single-node Slurm the
# test starts on localhost (munge + slurm-wlm, as root; skipped with the reason where the
# daemons cannot start), and the written scripts run by hand without Slurm.
if(TARGET calibench AND TARGET calibench_validate)
  calibench_test(test_slurm_cluster SOURCES test_slurm_cluster.cpp
    LIBS calibench::validate calibench::core TIMEOUT 600
    PROPERTIES FIXTURES_REQUIRED local_slurm)
  # Runs after every test above, also when one was killed at its timeout: stops the daemons of
  # a cluster whose test is gone (stop-leftover-clusters.sh).
  add_test(NAME cluster.StopLeftoverClusters
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/stop-leftover-clusters.sh)
  set_tests_properties(cluster.StopLeftoverClusters PROPERTIES FIXTURES_CLEANUP local_slurm
    TIMEOUT 120)
  add_dependencies(test_slurm_cluster calibench)
  # The test's own waits for Slurm jobs, scaled under sanitizers like every test's timeout
  # (tests/CMakeLists.txt).
  if(CALIBENCH_SANITIZE)
    target_compile_definitions(test_slurm_cluster PRIVATE CALIBENCH_TIMEOUT_SCALE=5)
  else()
    target_compile_definitions(test_slurm_cluster PRIVATE CALIBENCH_TIMEOUT_SCALE=1)
  endif()
endif()
