#!/usr/bin/env bash
# Stop the daemons that start.sh started (and its watcher), by the PIDs it recorded in STATE_DIR/pids/.
#
#   .ci/slurm/stop.sh [STATE_DIR]         (default /tmp/placebench-slurm)
set -uo pipefail

state=$(realpath -m "${1:-/tmp/placebench-slurm}")
# Node daemon first, then the controller, then munge.
for name in slurmd slurmctld munged; do
    pidfile="$state/pids/$name.pid"
    [ -f "$pidfile" ] || continue
    pid=$(cat "$pidfile")
    # Only a live process that is still the daemon we started (PIDs get reused).
    if [ -r "/proc/$pid/cmdline" ] && tr '\0' ' ' <"/proc/$pid/cmdline" | grep -q "$name"; then
        kill -TERM "$pid" 2>/dev/null
        for _ in $(seq 40); do
            [ -d "/proc/$pid" ] || break
            sleep 0.25
        done
        if [ -d "/proc/$pid" ]; then
            echo "slurm: $name ($pid) ignored SIGTERM; SIGKILL" >&2
            kill -KILL "$pid" 2>/dev/null
        fi
        echo "slurm: stopped $name ($pid)"
    fi
    rm -f "$pidfile"
done
# The watcher of the owner process, unless this is the watcher itself (it execs stop.sh).
pidfile="$state/pids/watcher.pid"
if [ -f "$pidfile" ]; then
    pid=$(cat "$pidfile")
    if [ "$pid" != "$$" ] && [ -r "/proc/$pid/cmdline" ] && tr '\0' ' ' <"/proc/$pid/cmdline" | grep -q "stop.sh"; then
        kill -TERM "$pid" 2>/dev/null && echo "slurm: stopped the watcher ($pid)"
    fi
    rm -f "$pidfile"
fi
# The system-wide copy goes only if it is still the one this start wrote.
if [ -f "$state/slurm.conf" ] && cmp -s "$state/slurm.conf" /etc/slurm/slurm.conf; then
    rm -f /etc/slurm/slurm.conf
fi
