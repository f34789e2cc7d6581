#!/usr/bin/env bash
# Start a real one-node SLURM cluster on this machine, for tests/test_slurm.py and .ci/run.
#
# Installs Debian's slurm-wlm and munge if they are missing, writes /etc/slurm/slurm.conf
# and gres.conf for this host, starts munged, slurmctld and slurmd, and waits until
# `sinfo` shows the node idle. Idempotent: daemons already running under the same
# configuration are left alone; a changed configuration restarts them.
# tests/slurm/stop.sh stops what this script started (recorded under $STATE_DIR).
#
# The node is CPU-only but advertises one GPU (Gres=gpu:1 backed by /dev/null), so the
# shipped profile's real GPU request is scheduled as on a cluster; srun --gpus=1 then sets
# CUDA_VISIBLE_DEVICES=0. There is no accounting daemon: the test profile must query job
# status with squeue (slurm-status-command), and MinJobAge=600 keeps finished jobs visible
# to squeue long enough for the executor to see how they ended.
#
# The node also advertises at least 16 CPUs (SlurmdParameters=config_overrides), so the
# shipped profile's CPU request (set-threads: train) is schedulable on a small machine:
# the test layer must not have to rewrite the user's resource requests.
#
# Environment: SLURM_PARTITION (default "ci"), SLURM_WAIT_S (default 90),
# SLURM_NODE_CPUS (default: the larger of 16 and the real count),
# SLURM_NODE_MEMORY_MB (default: the real memory).
set -euo pipefail

PARTITION=${SLURM_PARTITION:-ci}
WAIT_S=${SLURM_WAIT_S:-90}
STATE_DIR=/run/repro-slurm
CONF_DIR=/etc/slurm
LOG_DIR=/var/log/slurm

say() { echo "[slurm/start] $*" >&2; }

as_root() {
    if [ "$(id -u)" -eq 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else
        say "need root (or sudo) to $*"; exit 1
    fi
}

node_state() { sinfo -h -N -n "$NODE" -o %T 2>/dev/null | head -n1; }
node_is_idle() { [ "$(node_state)" = idle ]; }

NODE=$(hostname -s)

# --- install -------------------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
    || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    say "installing slurm-wlm and munge"
    t0=$SECONDS
    as_root env DEBIAN_FRONTEND=noninteractive apt-get update -qq
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        slurm-wlm munge >/dev/null
    say "installed in $((SECONDS - t0)) s"
fi

as_root mkdir -p "$STATE_DIR" "$CONF_DIR" "$LOG_DIR" /var/spool/slurmctld /var/spool/slurmd /run/slurm

# --- munge ---------------------------------------------------------------------------
KEY=/etc/munge/munge.key
if [ ! -s "$KEY" ] || [ "$(as_root stat -c %s "$KEY")" -ne 1024 ]; then
    say "writing a 1024-byte munge key"
    as_root mkdir -p /etc/munge
    as_root dd if=/dev/urandom of="$KEY" bs=1024 count=1 status=none
fi
as_root chown munge:munge /etc/munge "$KEY"
as_root chmod 0700 /etc/munge
as_root chmod 0400 "$KEY"
as_root mkdir -p /run/munge /var/lib/munge /var/log/munge
as_root chown munge:munge /run/munge /var/lib/munge /var/log/munge

if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    say "starting munged"
    as_root runuser -u munge -- /usr/sbin/munged
    as_root touch "$STATE_DIR/munged"
    for _ in $(seq 50); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.1; done
    munge -n | unmunge >/dev/null || { say "munged does not answer"; exit 1; }
fi

# --- configuration -------------------------------------------------------------------
# Memory as slurmd detects it; CPUs at least 16 (one socket, one thread per core).
read -r REAL_CPUS REAL_MEMORY < <(
    slurmd -C | awk '/^NodeName/ {
        for (i = 1; i <= NF; i++) { split($i, kv, "="); v[kv[1]] = kv[2] }
        print v["CPUs"], v["RealMemory"]
    }')
CPUS=${SLURM_NODE_CPUS:-$(( REAL_CPUS > 16 ? REAL_CPUS : 16 ))}
MEMORY=${SLURM_NODE_MEMORY_MB:-$REAL_MEMORY}

NEW_CONF=$(mktemp)
NEW_GRES=$(mktemp)
trap 'rm -f "$NEW_CONF" "$NEW_GRES"' EXIT
cat >"$NEW_CONF" <<EOF
# Written by tests/slurm/start.sh: a one-node test cluster on $NODE.
ClusterName=repro-ci
SlurmctldHost=$NODE(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
# Trust the node line below over what slurmd detects (it advertises more CPUs than exist).
SlurmdParameters=config_overrides
GresTypes=gpu
SchedulerType=sched/backfill
ReturnToService=2
MinJobAge=600
KillWait=5
# No accounting daemon (sacct has nothing to report: profiles must use squeue).
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurm/slurmctld.pid
SlurmdPidFile=/run/slurm/slurmd.pid
SlurmctldLogFile=$LOG_DIR/slurmctld.log
SlurmdLogFile=$LOG_DIR/slurmd.log
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=$CPUS Sockets=1 CoresPerSocket=$CPUS ThreadsPerCore=1 RealMemory=$MEMORY Gres=gpu:1 State=UNKNOWN
PartitionName=$PARTITION Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
cat >"$NEW_GRES" <<EOF
# A CPU-only node that advertises one GPU, so GPU requests are scheduled (tests only).
Name=gpu File=/dev/null
EOF

# --- daemons -------------------------------------------------------------------------
alive() { [ -s "$1" ] && as_root kill -0 "$(cat "$1")" 2>/dev/null; }

stop_daemon() {  # stop_daemon NAME: SIGTERM by pid file, wait up to 15 s
    local pidfile=/run/slurm/$1.pid pid
    alive "$pidfile" || return 0
    pid=$(cat "$pidfile")
    say "stopping $1 (configuration changed)"
    as_root kill -TERM "$pid"
    for _ in $(seq 150); do as_root kill -0 "$pid" 2>/dev/null || return 0; sleep 0.1; done
    as_root kill -KILL "$pid" 2>/dev/null || true
}

if ! cmp -s "$NEW_CONF" "$CONF_DIR/slurm.conf" || ! cmp -s "$NEW_GRES" "$CONF_DIR/gres.conf"; then
    stop_daemon slurmd
    stop_daemon slurmctld
    as_root cp "$NEW_CONF" "$CONF_DIR/slurm.conf"
    as_root cp "$NEW_GRES" "$CONF_DIR/gres.conf"
    as_root chmod 0644 "$CONF_DIR/slurm.conf" "$CONF_DIR/gres.conf"
fi

if ! alive /run/slurm/slurmctld.pid; then
    say "starting slurmctld"
    as_root slurmctld -c   # -c: forget jobs of an earlier test cluster
    as_root touch "$STATE_DIR/slurmctld"
fi
if ! alive /run/slurm/slurmd.pid; then
    say "starting slurmd"
    as_root slurmd
    as_root touch "$STATE_DIR/slurmd"
fi

t0=$SECONDS
until node_is_idle; do
    if [ $((SECONDS - t0)) -ge "$WAIT_S" ]; then
        say "node $NODE not idle after $WAIT_S s:"
        sinfo -N -l >&2 || true
        as_root tail -n 20 "$LOG_DIR/slurmctld.log" "$LOG_DIR/slurmd.log" >&2 || true
        exit 1
    fi
    case "$(node_state)" in
        down*|drain*) as_root scontrol update NodeName="$NODE" State=RESUME 2>/dev/null || true ;;
    esac
    sleep 1
done
say "node $NODE idle in partition $PARTITION (CPUs=$CPUS, RealMemory=$MEMORY MB, gpu:1)"
