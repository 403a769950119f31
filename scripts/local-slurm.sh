#!/usr/bin/env bash
# A single-node Slurm on 127.0.0.1 for trying `calibench slurm` jobs on one machine, and for
# tests/cluster: munged, slurmctld and slurmd (Debian packages munge and slurm-wlm) with every
# file of theirs -- MUNGE key and socket, slurm.conf, state, spool, logs, pid files -- in DIR.
# Runs as root (slurmd starts jobs as their users; munged and slurmd run as root here). No
# cgroups: processes are tracked through /proc, so it also runs in a container.
#
#   scripts/local-slurm.sh start DIR [CPUS]   start; prints "export SLURM_CONF=DIR/slurm.conf"
#   scripts/local-slurm.sh stop DIR           stop the daemons started in DIR (by pid file)
#
# Exit status of start: 0 when the node is idle and takes jobs; 3 when it cannot run here (not
# root, packages missing), with the reason on stderr; 1 when a daemon failed (logs in DIR/log).
set -euo pipefail

usage() {
  echo "usage: $0 start DIR [CPUS] | stop DIR" >&2
  exit 2
}
[ $# -ge 2 ] || usage
action="$1"
dir="$(mkdir -p "$2" && cd "$2" && pwd)"
cpus="${3:-2}"
PATH="$PATH:/usr/sbin:/sbin"

stop() {
  local name pid i
  # Jobs still queued or running on this cluster first (its own SLURM_CONF: no other cluster
  # is reached), so that no job step outlives the daemons.
  if [ -f "$dir/slurmctld.pid" ] && kill -0 "$(cat "$dir/slurmctld.pid")" 2>/dev/null; then
    export SLURM_CONF="$dir/slurm.conf"
    scancel --full -u "$(id -un)" 2>/dev/null || true
    for i in $(seq 1 150); do
      [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break
      sleep 0.1
    done
  fi
  # slurmd first, munged last (the others authenticate through it); only our own pids.
  for name in slurmd slurmctld munged; do
    [ -f "$dir/$name.pid" ] || continue
    pid="$(cat "$dir/$name.pid")"
    if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
      kill -TERM "$pid" 2>/dev/null || true
      for i in $(seq 1 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
      kill -0 "$pid" 2>/dev/null && kill -KILL "$pid" 2>/dev/null || true
    fi
    rm -f "$dir/$name.pid"
  done
}

free_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

start() {
  if [ "$(id -u)" -ne 0 ]; then
    echo "local-slurm: needs root (munged and slurmd run as root here)" >&2
    exit 3
  fi
  local p
  for p in munged slurmctld slurmd sbatch squeue scontrol scancel sinfo python3; do
    if ! command -v "$p" >/dev/null; then
      echo "local-slurm: $p not installed (scripts/install-deps.sh installs munge and slurm-wlm)" >&2
      exit 3
    fi
  done
  mkdir -p "$dir/state" "$dir/spool" "$dir/log"
  # The cluster's MUNGE key: 1 KiB from the kernel's random source, readable by root only.
  rm -f "$dir/munge.key"
  dd if=/dev/urandom of="$dir/munge.key" bs=1024 count=1 status=none
  chmod 400 "$dir/munge.key"
  munged --force --socket="$dir/munge.sock" --key-file="$dir/munge.key" \
    --pid-file="$dir/munged.pid" --log-file="$dir/log/munged.log" --seed-file="$dir/munged.seed"
  local ctld_port slurmd_port
  ctld_port="$(free_port)"
  slurmd_port="$(free_port)"
  while [ "$slurmd_port" = "$ctld_port" ]; do slurmd_port="$(free_port)"; done
  cat >"$dir/slurm.conf" <<EOF
ClusterName=calibench-local
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge.sock
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
# No cgroups (containers): processes tracked through /proc, no CPU binding.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
MpiDefault=none
ReturnToService=2
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
# Finished jobs stay visible to scontrol for an hour; scancel's SIGKILL 10 s after SIGTERM.
MinJobAge=3600
KillWait=10
NodeName=calibench0 NodeHostname=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=2048 State=UNKNOWN
PartitionName=debug Nodes=calibench0 Default=YES MaxTime=INFINITE State=UP
EOF
  export SLURM_CONF="$dir/slurm.conf"
  slurmctld
  slurmd -N calibench0
  local i
  for i in $(seq 1 150); do
    if sinfo -h -o %T 2>/dev/null | grep -q idle; then
      echo "export SLURM_CONF=$dir/slurm.conf"
      return 0
    fi
    sleep 0.2
  done
  echo "local-slurm: the node did not become idle within 30 s; logs in $dir/log" >&2
  tail -n 5 "$dir"/log/*.log >&2 || true
  exit 1
}

case "$action" in
  start) start ;;
  stop) stop ;;
  *) usage ;;
esac
