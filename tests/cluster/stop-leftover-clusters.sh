#!/usr/bin/env bash
# ctest's cleanup step for the cluster tests (FIXTURES_CLEANUP local_slurm): a test that ctest
# killed at its timeout cannot stop the single-node Slurm it started, and its munged, slurmctld
# and slurmd would outlive it. This stops every such cluster under the temp folder whose test
# process is gone (the folder is calibench_cluster_PID_NAME, test_slurm_cluster.cpp's temp_dir);
# clusters of a test that still runs, in this ctest or another, are left alone.
tmp="${TMPDIR:-/tmp}"
script="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)/scripts/local-slurm.sh"
for d in "$tmp"/calibench_cluster_*/slurm; do
  [ -d "$d" ] || continue
  name="$(basename "$(dirname "$d")")"
  pid="${name#calibench_cluster_}"
  pid="${pid%%_*}"
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then continue; fi
  echo "stopping the cluster left in $d"
  bash "$script" stop "$d" || true
done
exit 0
