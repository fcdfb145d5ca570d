#!/usr/bin/env bash
# Starts or stops a one-node Slurm cluster on this machine, without a service manager, for the
# `omrl sweep --backend slurm` tests (README, "On a cluster"). Slurm 22.05 from Debian's
# packages (slurm-wlm). Its state, logs and pids live in $OMRL_SLURM_DIR (default
# /tmp/omrl-slurm); `stop` kills the recorded pids.
# Usage: scripts/slurm-cluster.sh start|stop|status
set -euo pipefail
dir="${OMRL_SLURM_DIR:-/tmp/omrl-slurm}"
conf="$dir/slurm.conf"
case "${1:-}" in
start)
    "$0" stop >/dev/null 2>&1 || true
    rm -rf "$dir/state" && mkdir -p "$dir/state" "$dir/spool" "$dir/log"
    host="$(hostname -s)"
    cpus="$(nproc)"
    mem="$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)"
    # Facts of this machine kind: the cgroup proctrack fails silently (jobs "complete" with no
    # output), select/linear runs one task per node, and without kill_invalid_depend a failed
    # afterok leaves its dependents pending forever. jobcomp/filetxt keeps exit codes.
    cat > "$conf" <<CONF
ClusterName=omrl
SlurmctldHost=$host
AuthType=auth/none
CredType=cred/none
SlurmUser=root
SlurmdUser=root
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
DependencyParameters=kill_invalid_depend
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/log/jobcomp.txt
ReturnToService=2
MpiDefault=none
SchedulerType=sched/backfill
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=omrl Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF="$conf"
    slurmctld -f "$conf"
    slurmd -f "$conf"
    for _ in $(seq 50); do
        if sinfo -h -o %T 2>/dev/null | grep -q idle; then
            echo "slurm cluster up: SLURM_CONF=$conf"
            exit 0
        fi
        sleep 0.2
    done
    echo "slurm cluster did not come up; logs in $dir/log" >&2
    exit 1
    ;;
stop)
    for pid in "$dir/slurmd.pid" "$dir/slurmctld.pid"; do
        [ -f "$pid" ] && kill "$(cat "$pid")" 2>/dev/null || true
        rm -f "$pid"
    done
    ;;
status)
    SLURM_CONF="$conf" sinfo
    ;;
*)
    echo "usage: $0 start|stop|status" >&2
    exit 2
    ;;
esac
