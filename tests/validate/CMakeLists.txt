calibench_test(test_validate SOURCES test_validate.cpp
  LIBS calibench::validate calibench::methods_all calibench::core)
# The Slurm job writer (scripts, submit.sh against a stand-in sbatch); tests/cluster runs the
# scripts on a real single-node Slurm.
calibench_test(test_slurm SOURCES test_slurm.cpp LIBS calibench::validate calibench::core)
