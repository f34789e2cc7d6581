#!/usr/bin/env bash
# Start a real one-node SLURM cluster on this machine, for tests/test_slurm.py and .ci/run.
#
# Installs Debian's slurm-wlm and munge if they are missing, writes /etc/slurm/slurm.conf
# and gres.conf for this host, starts munged, slurmctld and slurmd, and waits until
# `sinfo` shows the node idle. Idempotent: a cluster that is already up is left alone.
# tests/slurm/stop.sh stops what this script started (recorded under $STATE_DIR).
#
# The node is CPU-only but advertises one GPU (Gres=gpu:1 backed by /dev/null), so the
# shipped profile's real GPU request is scheduled as on a cluster; srun --gpus=1 then sets
# CUDA_VISIBLE_DEVICES=0. There is no accounting daemon: the test profile must query job
# status with squeue (slurm-status-command), and MinJobAge=600 keeps finished jobs visible
# to squeue long enough for the executor to see how they ended.
#
# Environment: SLURM_PARTITION (default "ci"), SLURM_WAIT_S (default 90).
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

if command -v sinfo >/dev/null && [[ "$(node_state)" =~ ^(idle|mixed|allocated)$ ]]; then
    say "cluster already up: node $NODE $(node_state)"
    exit 0
fi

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
# Cores and memory as slurmd detects them, so the node registers without a mismatch.
read -r CPUS SOCKETS CORES THREADS MEMORY < <(
    slurmd -C | awk '/^NodeName/ {
        for (i = 1; i <= NF; i++) { split($i, kv, "="); v[kv[1]] = kv[2] }
        print v["CPUs"], v["SocketsPerBoard"], v["CoresPerSocket"], v["ThreadsPerCore"], v["RealMemory"]
    }')

as_root tee "$CONF_DIR/slurm.conf" >/dev/null <<EOF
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
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=$CPUS Sockets=$SOCKETS CoresPerSocket=$CORES ThreadsPerCore=$THREADS RealMemory=$MEMORY Gres=gpu:1 State=UNKNOWN
PartitionName=$PARTITION Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
as_root tee "$CONF_DIR/gres.conf" >/dev/null <<EOF
# A CPU-only node that advertises one GPU, so GPU requests are scheduled (tests only).
Name=gpu File=/dev/null
EOF

# --- daemons -------------------------------------------------------------------------
alive() { [ -s "$1" ] && as_root kill -0 "$(cat "$1")" 2>/dev/null; }

if ! alive /run/slurm/slurmctld.pid; then
    say "starting slurmctld"
    as_root slurmctld -c   # -c: forget jobs of an earlier test cluster
    as_root touch "$STATE_DIR/slurmctld"
else
    as_root scontrol reconfigure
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
say "node $NODE idle in partition $PARTITION ($((SECONDS - t0)) s after the daemons started)"
