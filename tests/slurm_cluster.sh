#!/bin/bash
# A single-node Slurm cluster in a folder, for tests and for trying the Slurm executor by hand:
#   tests/slurm_cluster.sh start DIR   # munged, slurmctld and slurmd on this machine (as root)
#   tests/slurm_cluster.sh stop DIR
# Clients then need SLURM_CONF=DIR/slurm.conf in their environment. The node is `localhost`, with
# this machine's cores; ports are picked free so that clusters of parallel tests do not meet.
set -euo pipefail
cmd=${1:?start or stop}
dir=$(realpath -m "${2:?the cluster folder}")

free_port() {
    python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

wait_for() {  # wait_for SECONDS COMMAND...: until the command succeeds
    local t=$1
    shift
    for _ in $(seq $((t * 10))); do
        "$@" >/dev/null 2>&1 && return 0
        sleep 0.1
    done
    echo "slurm_cluster: timed out waiting for: $*" >&2
    return 1
}

start() {
    mkdir -p "$dir"/{munge,spool,state,log}
    chmod 700 "$dir/munge"
    [ -f "$dir/munge/munge.key" ] || dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
    chmod 400 "$dir/munge/munge.key"
    munged --socket="$dir/munge/munge.socket" --key-file="$dir/munge/munge.key" \
        --log-file="$dir/log/munged.log" --pid-file="$dir/munge/munged.pid" --seed-file="$dir/munge/munge.seed" --force
    local cores
    cores=$(nproc)
    cat >"$dir/slurm.conf" <<CONF
ClusterName=groomlight-test
SlurmctldHost=localhost
SlurmctldPort=$(free_port)
SlurmdPort=$(free_port)
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
SchedulerType=sched/builtin
SlurmctldTimeout=10
SlurmdTimeout=10
MinJobAge=600
KillWait=5
InactiveLimit=0
NodeName=localhost CPUs=$cores State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP OverSubscribe=FORCE:4
CONF
    export SLURM_CONF="$dir/slurm.conf"
    slurmctld -i
    slurmd
    wait_for 30 sh -c "sinfo -h -o %T | grep -q -E '^(idle|mixed|allocated)'"
    echo "SLURM_CONF=$dir/slurm.conf"
}

stop() {
    for pid_file in slurmd.pid slurmctld.pid munge/munged.pid; do
        [ -f "$dir/$pid_file" ] && kill "$(cat "$dir/$pid_file")" 2>/dev/null || true
    done
    sleep 0.5
    for pid_file in slurmd.pid slurmctld.pid munge/munged.pid; do
        [ -f "$dir/$pid_file" ] && kill -9 "$(cat "$dir/$pid_file")" 2>/dev/null || true
    done
    return 0
}

case $cmd in
start) start ;;
stop) stop ;;
*) echo "slurm_cluster: '$cmd': start or stop" >&2; exit 2 ;;
esac
