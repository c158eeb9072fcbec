#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, on loopback only, for tests and trying things out.
#
#   scripts/slurm-local.sh start DIR   install slurm-wlm + munge if missing (root, Debian),
#                                      write DIR/slurm.conf, start munged (unless one already
#                                      answers), slurmctld and slurmd; wait for the node to
#                                      be idle. Then: export SLURM_CONF=DIR/slurm.conf
#   scripts/slurm-local.sh stop DIR    cancel what is left of the jobs, stop the daemons this
#                                      script started, by the pids in their pid files
#   scripts/slurm-local.sh install     only install slurm-wlm + munge if missing (what `just
#                                      test` does beside its build, to overlap the two)
#
# Everything (state, spool, logs, pid files, the job completion log) lives in DIR. The node
# is called `localhost` whatever the host name; slurmctld and slurmd listen on ports
# 16817/16818 of 127.0.0.1, or the next free pair when another cluster (another DIR: a
# long grid's while `just test` starts its own) holds those. See /work/shared/notes/slurm.md
# for where each setting comes from.
set -euo pipefail
# The daemons (munged, slurmctld, slurmd) and runuser live in sbin, which a minimal PATH
# (a CI runner's, `env -i`) may lack.
export PATH="$PATH:/usr/sbin:/sbin"

cmd=${1:?usage: slurm-local.sh start|stop DIR | install}
log() { echo "slurm-local: $*" >&2; }

install_packages() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null &&
        command -v sbatch >/dev/null && command -v munged >/dev/null; then
        return
    fi
    if [ "$(id -u)" -ne 0 ]; then
        log "slurm-wlm and munge are missing and only root can install them"
        exit 1
    fi
    log "installing slurm-wlm and munge from Debian's packages"
    local t0=$SECONDS
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        slurm-wlm munge >/dev/null
    log "installed in $((SECONDS - t0)) s"
}

start_munge() {
    if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
        log "munged already answers; using it"
        return
    fi
    # munged refuses to run as root and needs /run/munge (notes/slurm.md). Its files go
    # there too (the munge user may not be able to enter DIR); the pid is copied into DIR.
    install -d -o munge -g munge -m 0755 /run/munge
    if [ ! -s /etc/munge/munge.key ]; then
        log "no /etc/munge/munge.key: creating one"
        mungekey --create --keyfile=/etc/munge/munge.key 2>/dev/null ||
            dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none
        chown munge:munge /etc/munge/munge.key
        chmod 0400 /etc/munge/munge.key
    fi
    local tag
    tag=wsrl-$(echo "$dir" | md5sum | cut -c1-8)
    mlog=/run/munge/$tag.log
    runuser -u munge -- munged --pid-file="/run/munge/$tag.pid" \
        --log-file="$mlog" --seed-file="/run/munge/$tag.seed"
    cp "/run/munge/$tag.pid" "$dir/munged.pid"
    echo "$tag" >"$dir/munged.tag"
    for _ in $(seq 50); do
        munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && return
        sleep 0.1
    done
    log "munged does not answer; its log:"
    cat "$mlog" >&2 || true
    exit 1
}

# Is something listening on 127.0.0.1 port $1?
port_taken() { (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }

write_conf() {
    local cpus mem port=16817
    while port_taken "$port" || port_taken "$((port + 1))"; do
        port=$((port + 2))
        if [ "$port" -gt 16999 ]; then
            log "no free pair of ports in 16817-17000 on 127.0.0.1"
            exit 1
        fi
    done
    [ "$port" = 16817 ] || log "ports 16817/16818 are taken (another cluster?): using $port/$((port + 1))"
    cpus=$(nproc)
    # RealMemory a bit under what is free, in MB.
    mem=$(awk '/MemAvailable/ {print int($2 / 1024 * 0.8)}' /proc/meminfo)
    mkdir -p "$dir/state" "$dir/spool" "$dir/log"
    cat >"$conf" <<EOF
# Written by scripts/slurm-local.sh: a one-node cluster on 127.0.0.1.
ClusterName=wsrl-local
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/log/jobcomp.txt
ReturnToService=2
MailProg=/bin/true
# scancel and time limits send SIGTERM, then SIGKILL this many seconds later: a run stops at
# its next epoch boundary (a second or a few here), so this is plenty.
KillWait=30
MinJobAge=300
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=1
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
}

start() {
    install_packages
    if [ -s "$dir/slurmctld.pid" ] && kill -0 "$(cat "$dir/slurmctld.pid")" 2>/dev/null; then
        log "already running in $dir"
        return
    fi
    local t0=$SECONDS
    start_munge
    write_conf
    slurmctld -i -f "$conf"
    slurmd -N localhost -f "$conf"
    for _ in $(seq 300); do
        state=$(sinfo -h -n localhost -o %t 2>/dev/null || true)
        if [ "$state" = idle ]; then
            log "up in $((SECONDS - t0)) s: node localhost idle ($dir)"
            return
        fi
        sleep 0.1
    done
    log "node not idle after 30 s (state '${state:-}'); logs:"
    tail -n 20 "$dir/log/slurmctld.log" "$dir/log/slurmd.log" >&2 || true
    exit 1
}

stop_pid_file() {
    local f=$1 name=$2 pid
    [ -s "$f" ] || return 0
    pid=$(cat "$f")
    if kill -0 "$pid" 2>/dev/null; then
        kill "$pid" 2>/dev/null || true
        for _ in $(seq 100); do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.1
        done
        if kill -0 "$pid" 2>/dev/null; then
            log "$name (pid $pid) still up after 10 s: SIGKILL"
            kill -9 "$pid" 2>/dev/null || true
        fi
    fi
    rm -f "$f"
}

stop() {
    if [ -s "$dir/slurmctld.pid" ] && kill -0 "$(cat "$dir/slurmctld.pid")" 2>/dev/null; then
        # Jobs of this private cluster only: its own queue.
        jobs=$(squeue -h -o %F 2>/dev/null | sort -u || true)
        if [ -n "$jobs" ]; then
            log "cancelling leftover jobs: $(echo $jobs)"
            # shellcheck disable=SC2086
            scancel $jobs 2>/dev/null || true
            for _ in $(seq 400); do
                [ -z "$(squeue -h 2>/dev/null || true)" ] && break
                sleep 0.1
            done
        fi
    fi
    stop_pid_file "$dir/slurmd.pid" slurmd
    stop_pid_file "$dir/slurmctld.pid" slurmctld
    stop_pid_file "$dir/munged.pid" munged
    if [ -s "$dir/munged.tag" ]; then
        local tag
        tag=$(cat "$dir/munged.tag")
        mkdir -p "$dir/log"
        mv -f "/run/munge/$tag.log" "$dir/log/munged.log" 2>/dev/null || true
        rm -f "/run/munge/$tag.pid" "/run/munge/$tag.seed" "$dir/munged.tag"
    fi
    log "stopped ($dir)"
}

if [ "$cmd" = install ]; then
    install_packages
    exit 0
fi
dir=${2:?usage: slurm-local.sh start|stop DIR | install}
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
conf=$dir/slurm.conf
export SLURM_CONF=$conf

case $cmd in
start) start ;;
stop) stop ;;
*)
    echo "usage: slurm-local.sh start|stop DIR | install" >&2
    exit 2
    ;;
esac
