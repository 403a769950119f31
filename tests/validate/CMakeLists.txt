# The validator: metrics, statistics, summaries, the reference methods, specs, sweeps and the
# robustness axes (helpers shared by these files: validate_fixtures.hpp).
calibench_test(test_validate SOURCES test_metrics.cpp test_stats.cpp test_summary.cpp
  test_reference_methods.cpp test_spec.cpp test_sweep.cpp test_robustness.cpp
  LIBS calibench::validate calibench::methods_all calibench::core
  LABELS threads)  # threads: also run under ThreadSanitizer (scripts/run.sh sanitize thread)
# The Slurm job writer (scripts, submit.sh against a stand-in sbatch); tests/cluster runs the
# scripts on a real single-node Slurm.
calibench_test(test_slurm SOURCES test_slurm.cpp LIBS calibench::validate calibench::core)
# Domain statistics (issue #27) and `calibench compare-domains` through the built binary.
calibench_test(test_domain_stats SOURCES test_domain_stats.cpp
  LIBS calibench::validate calibench::core nlohmann_json::nlohmann_json)
if(TARGET calibench)
  add_dependencies(test_domain_stats calibench)
endif()
