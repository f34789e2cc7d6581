#!/usr/bin/env bash
# Stop the test cluster that tests/slurm/start.sh started: only the daemons it recorded as
# started by itself (a cluster that was already running before it is left alone).
set -uo pipefail

STATE_DIR=/run/repro-slurm
say() { echo "[slurm/stop] $*" >&2; }
as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }

# Stop one daemon by its pid file: SIGTERM, then wait up to 15 s, then SIGKILL.
stop_pid() {
    local name=$1 pidfile=$2 pid
    [ -e "$STATE_DIR/$name" ] || return 0
    if [ -s "$pidfile" ] && pid=$(cat "$pidfile") && as_root kill -0 "$pid" 2>/dev/null; then
        say "stopping $name (pid $pid)"
        as_root kill -TERM "$pid"
        for _ in $(seq 150); do as_root kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        if as_root kill -0 "$pid" 2>/dev/null; then
            say "$name still alive: SIGKILL"
            as_root kill -KILL "$pid"
        fi
    fi
    as_root rm -f "$STATE_DIR/$name"
}

# Jobs first, so no job step outlives the cluster; then the daemons.
if [ -e "$STATE_DIR/slurmctld" ] && command -v scancel >/dev/null; then
    as_root scancel --user="$(id -un)" --quiet 2>/dev/null || true
fi
stop_pid slurmd /run/slurm/slurmd.pid
stop_pid slurmctld /run/slurm/slurmctld.pid
stop_pid munged /run/munge/munged.pid
say "done"
