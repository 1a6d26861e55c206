#!/usr/bin/env bash
# Start a single-node SLURM cluster on this machine: munged, slurmctld and slurmd, each in the
# background with its PID recorded in STATE_DIR/pids/. Stop it with stop.sh STATE_DIR.
#
#   .ci/slurm/start.sh [STATE_DIR]        (default /tmp/placebench-slurm)
#
# The configuration is written to STATE_DIR/slurm.conf and to /etc/slurm/slurm.conf: the
# Snakemake SLURM executor removes SLURM_* variables (SLURM_CONF too) before its inner srun.
# Needs root. Refuses to overwrite an /etc/slurm/slurm.conf that it did not write (exit 1), or
# to start a second cluster while one is up (exit 3).
set -euo pipefail

state=$(realpath -m "${1:-/tmp/placebench-slurm}")
marker="# written by placebench .ci/slurm/start.sh"
system_conf=/etc/slurm/slurm.conf

if [ "$(id -u)" -ne 0 ]; then
    echo "slurm: start.sh needs root" >&2
    exit 1
fi
if [ -f "$system_conf" ] && ! grep -qF "$marker" "$system_conf"; then
    echo "slurm: $system_conf exists and was not written by this script; not touching a real site" >&2
    exit 1
fi
if [ -f "$system_conf" ] && timeout 5 scontrol ping 2>/dev/null | grep -q "is UP"; then
    echo "slurm: a test cluster from another start is up; stop it with .ci/slurm/stop.sh on its state folder" >&2
    exit 3
fi

mkdir -p "$state/pids" "$state/ctld" "$state/spool" "$state/munge"

# Runs "$@" in the background with its output in $state/$1.out and its PID in $state/pids/$1.pid.
launch() {
    local name=$1
    shift
    "$@" >"$state/$name.out" 2>&1 &
    echo $! >"$state/pids/$name.pid"
}

# Waits up to $1 seconds for the command after it to succeed.
wait_for() {
    local seconds=$1
    shift
    for _ in $(seq $((seconds * 4))); do
        if "$@" >/dev/null 2>&1; then
            return 0
        fi
        sleep 0.25
    done
    return 1
}

# -- a watcher: when PLACEBENCH_SLURM_OWNER_PID (e.g. a test session) ends, even killed, it stops
# the cluster with stop.sh ---------------------------------------------------------------------------
owner=${PLACEBENCH_SLURM_OWNER_PID:-}
if [ -n "$owner" ]; then
    setsid bash -c 'while kill -0 "$0" 2>/dev/null; do sleep 2; done; exec "$1" "$2"' \
        "$owner" "$(dirname "$(realpath "$0")")/stop.sh" "$state" </dev/null >"$state/watcher.out" 2>&1 &
    echo $! >"$state/pids/watcher.pid"
fi

# -- munge: the authentication daemon, run as the munge user -----------------------------------
install -d -o munge -g munge -m 0755 /run/munge
install -d -o munge -g munge -m 0700 /var/lib/munge /var/log/munge
if [ ! -s /etc/munge/munge.key ]; then
    dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
    chown munge:munge /etc/munge/munge.key
    chmod 0400 /etc/munge/munge.key
fi
if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    echo "slurm: munged already answers; using it"
else
    launch munged setpriv --reuid=munge --regid=munge --clear-groups /usr/sbin/munged --foreground
    wait_for 20 sh -c 'munge -n | unmunge' || { echo "slurm: munged did not start" >&2; cat "$state/munged.out" >&2; exit 1; }
fi

# -- configuration: this machine's topology, about 20000 MB ---------------------------------------
topology=$(slurmd -C | head -n 1 | tr ' ' '\n' | grep -E '^(CPUs|Boards|SocketsPerBoard|CoresPerSocket|ThreadsPerCore)=' | tr '\n' ' ')
detected_mb=$(slurmd -C | head -n 1 | tr ' ' '\n' | sed -n 's/^RealMemory=//p')
memory_mb=$(( detected_mb < 20000 ? detected_mb * 9 / 10 : 20000 ))

cat >"$state/slurm.conf" <<CONF
$marker
ClusterName=placebench
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/slurmctld.pidfile
SlurmdPidFile=$state/slurmd.pidfile
SlurmctldLogFile=$state/slurmctld.log
SlurmdLogFile=$state/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
# A job submitted right after others finished starts at once, not at the next scheduling pass
# (2 s apart by default): the tests' jobs are short and many.
SchedulerParameters=sched_min_interval=100000
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
DefMemPerCPU=1000
MpiDefault=none
ReturnToService=2
# Finished jobs stay visible to squeue/scontrol for 10 minutes (status polling uses squeue).
MinJobAge=600
NodeName=localhost NodeAddr=127.0.0.1 ${topology}RealMemory=$memory_mb State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
install -d /etc/slurm
cp "$state/slurm.conf" "$system_conf"
export SLURM_CONF="$system_conf"

# -- the controller and the node daemon ---------------------------------------------------------
launch slurmctld /usr/sbin/slurmctld -D -i -f "$system_conf"
wait_for 30 scontrol ping || { echo "slurm: slurmctld did not come up" >&2; cat "$state/slurmctld.out" >&2; exit 1; }
launch slurmd /usr/sbin/slurmd -D -N localhost -f "$system_conf"

idle() {
    sinfo -h -N -n localhost -o '%t' | grep -qx idle
}
if ! wait_for 60 idle; then
    echo "slurm: node localhost did not become idle:" >&2
    sinfo -N -l >&2 || true
    tail -n 20 "$state/slurmd.out" "$state/slurmd.log" >&2 || true
    exit 1
fi
echo "slurm: cluster up ($(slurmctld -V)); node localhost idle; state in $state"
