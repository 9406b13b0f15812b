#!/usr/bin/env bash
# A single-node SLURM on localhost for `make test-slurm`, from Debian's packages.
#
#   tests/slurm/cluster.sh up          # use a reachable controller, or start one
#   tests/slurm/cluster.sh down        # stop only the daemons `up` started, by PID
#   tests/slurm/cluster.sh status      # exit 0 iff a controller answers
#   tests/slurm/cluster.sh run CMD...  # up, CMD, then down if (and only if) up started it
#
# Needs root (it installs packages, writes /etc/slurm/slurm.conf and runs the
# daemons as root). If `scontrol ping` already finds a controller, nothing is
# installed, written or started, and `down` leaves that cluster alone.
#
# What the layout has to respect:
# - job steps (`srun`, which the Snakemake plugin runs inside every job) read
#   /etc/slurm/slurm.conf, not $SLURM_CONF, so the config lives there;
# - there is no accounting database, so `sacct` knows nothing: the profile's
#   users pass `--slurm-status-command squeue`, and MinJobAge keeps finished
#   jobs visible in squeue (the plugin wants >= 3x its first status delay);
# - the node's CPUs and RealMemory are exactly what `slurmd -C` reports.
set -euo pipefail

STATE=${COAL_SLURM_STATE:-/run/coal-slurm}  # PIDs of the daemons this script started
CONF=/etc/slurm/slurm.conf
MARK="# written by coal tests/slurm/cluster.sh"
LOGDIR=/var/log/coal-slurm

log() { echo "cluster.sh: $*" >&2; }

munge_ok() {
    munge -n -t 5 2>/dev/null | unmunge >/dev/null 2>&1
}

controller_up() {
    command -v scontrol >/dev/null 2>&1 && timeout 10 scontrol ping 2>/dev/null | grep -q " is UP"
}

node_idle() {
    sinfo -h -N -o '%T' 2>/dev/null | grep -Eq '^(idle|mixed|allocated)'
}

install_packages() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null \
        && command -v munged >/dev/null && command -v sbatch >/dev/null; then
        return
    fi
    log "installing slurm-wlm and munge from Debian"
    # Packages must not start services of their own: only daemons started
    # below (and recorded by PID) may run.
    local policy=/usr/sbin/policy-rc.d created_policy=0
    if [[ ! -e $policy ]]; then
        printf '#!/bin/sh\nexit 101\n' >"$policy"
        chmod 755 "$policy"
        created_policy=1
    fi
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
    if ((created_policy)); then rm -f "$policy"; fi
}

write_config() {
    local node
    # `slurmd -C` prints the node line (NodeName=... CPUs=... RealMemory=...)
    # as slurmd sees the hardware; using it verbatim keeps slurmd from
    # draining the node for a mismatch.
    node=$(slurmd -C | head -n1)
    [[ $node == NodeName=* ]] || { log "unexpected slurmd -C output: $node"; exit 1; }
    local host=${node#NodeName=}
    host=${host%% *}
    mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd "$LOGDIR"
    if [[ -e $CONF ]] && ! grep -qF "$MARK" "$CONF"; then
        cp -p "$CONF" "$STATE/slurm.conf.before"
        log "saved the existing $CONF to $STATE/slurm.conf.before"
    fi
    cat >"$CONF" <<EOF
$MARK
ClusterName=coal
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
MpiDefault=none
# No cgroups: the test machine may be a container or a VM without delegation.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
# Every CPU (hardware thread) and MB is a consumable: two 1-CPU jobs run side by side.
SelectTypeParameters=CR_CPU_Memory
ReturnToService=2
# Finished jobs stay in squeue for an hour: the plugin's status source.
MinJobAge=3600
KillWait=5
InactiveLimit=0
SlurmctldPidFile=$STATE/slurmctld.pidfile
SlurmdPidFile=$STATE/slurmd.pidfile
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldLogFile=$LOGDIR/slurmctld.log
SlurmdLogFile=$LOGDIR/slurmd.log
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
}

munge_key() {
    local key=/etc/munge/munge.key
    if [[ ! -s $key ]]; then
        log "creating a munge key"
        mkdir -p /etc/munge
        dd if=/dev/urandom of="$key" bs=1 count=1024 status=none
    fi
    chown munge:munge "$key"
    chmod 0400 "$key"
    mkdir -p /run/munge /var/lib/munge /var/log/munge
    chown munge:munge /run/munge /var/lib/munge /var/log/munge
}

# Start "$@" in the background, detached from this shell, and record its PID.
start() {
    local name=$1
    shift
    setsid "$@" >"$LOGDIR/$name.out" 2>&1 </dev/null &
    echo $! >"$STATE/$name.pid"
    log "started $name (pid $!)"
}

wait_for() {
    local what=$1 seconds=$2
    shift 2
    for ((i = 0; i < seconds * 2; i++)); do
        if "$@"; then return 0; fi
        sleep 0.5
    done
    log "timed out after ${seconds}s waiting for $what"
    return 1
}

up() {
    if controller_up; then
        log "a SLURM controller is already reachable; using it, starting nothing"
        return 0
    fi
    if [[ -e $STATE/started ]]; then
        log "$STATE/started exists but no controller answers: run '$0 down' first"
        exit 1
    fi
    [[ $(id -u) == 0 ]] || { log "bringing up a local SLURM needs root"; exit 1; }
    install_packages
    mkdir -p "$STATE" "$LOGDIR"
    write_config
    munge_key
    # The munge daemon runs as the munge user (it refuses to run as root),
    # in the foreground so that its PID is the one recorded.
    start munged setpriv --reuid=munge --regid=munge --init-groups /usr/sbin/munged -F
    wait_for "munged" 20 munge_ok
    start slurmctld slurmctld -D
    wait_for "slurmctld" 60 controller_up
    start slurmd slurmd -D
    touch "$STATE/started"
    if ! wait_for "the node to become idle" 60 node_idle; then
        sinfo -N -l >&2 || true
        exit 1
    fi
    log "single-node SLURM is up: $(sinfo -h -N -o '%N %c CPUs %m MB %T')"
}

down() {
    if [[ ! -e $STATE/started ]]; then
        log "no daemons of ours are recorded in $STATE; leaving SLURM alone"
        return 0
    fi
    local name pid
    for name in slurmd slurmctld munged; do
        [[ -e $STATE/$name.pid ]] || continue
        pid=$(<"$STATE/$name.pid")
        if kill -0 "$pid" 2>/dev/null; then
            kill -TERM "$pid"
            for ((i = 0; i < 40; i++)); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
            if kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid"; fi
            log "stopped $name (pid $pid)"
        fi
        rm -f "$STATE/$name.pid"
    done
    if [[ -e $STATE/slurm.conf.before ]]; then
        mv "$STATE/slurm.conf.before" "$CONF"
        log "restored the previous $CONF"
    fi
    rm -f "$STATE/started"
}

case ${1:-} in
up) up ;;
down) down ;;
status) controller_up ;;
run)
    shift
    [[ $# -gt 0 ]] || { log "usage: $0 run CMD..."; exit 2; }
    mine=0
    if ! controller_up; then mine=1; fi
    up
    if ((mine)); then trap down EXIT; fi
    "$@"
    ;;
*)
    echo "usage: $0 up|down|status|run CMD..." >&2
    exit 2
    ;;
esac
