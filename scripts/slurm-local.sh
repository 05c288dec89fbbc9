#!/usr/bin/env bash
# Start a single-node SLURM (munge, slurmctld, slurmd) on this machine for
# the sweep's SLURM test: Debian's slurm-wlm and munge, installed with
# apt-get when missing, one node named after this host with its cores and
# memory, one partition. Needs root. Prints "ready" when the node is idle;
# exits non-zero with the reason when it cannot start.
set -euo pipefail

if [ "$(id -u)" != 0 ]; then
    echo "not root: cannot start slurmctld and slurmd" >&2
    exit 1
fi
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -qq slurm-wlm munge >/dev/null 2>&1 \
        || { apt-get update -qq && apt-get install -y -qq slurm-wlm munge >/dev/null; }
fi
if sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
    echo ready
    exit 0
fi
# Never replace a cluster's own configuration.
if [ -f /etc/slurm/slurm.conf ] && ! grep -q '^ClusterName=slmsim-local$' /etc/slurm/slurm.conf; then
    echo "/etc/slurm/slurm.conf exists and is not this script's: left alone" >&2
    exit 1
fi

host=$(hostname -s)
cpus=$(nproc)
mem_mib=$(($(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 512))
spool=/var/spool/slurm-local
mkdir -p "$spool/ctld" "$spool/d" /var/log/slurm-local /run/munge
chown -R slurm:slurm "$spool" /var/log/slurm-local
chown munge:munge /run/munge

if [ ! -s /etc/munge/munge.key ]; then
    dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
    chown munge:munge /etc/munge/munge.key
    chmod 400 /etc/munge/munge.key
fi
if ! pgrep -x munged >/dev/null; then
    runuser -u munge -- /usr/sbin/munged
fi

cat >/etc/slurm/slurm.conf <<CONF
ClusterName=slmsim-local
SlurmctldHost=$host
SlurmUser=slurm
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
StateSaveLocation=$spool/ctld
SlurmdSpoolDir=$spool/d
SlurmctldPidFile=/run/slurmctld-local.pid
SlurmdPidFile=/run/slurmd-local.pid
SlurmctldLogFile=/var/log/slurm-local/slurmctld.log
SlurmdLogFile=/var/log/slurm-local/slurmd.log
MpiDefault=none
NodeName=$host CPUs=$cpus RealMemory=$mem_mib State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF

pgrep -x slurmctld >/dev/null || /usr/sbin/slurmctld
pgrep -x slurmd >/dev/null || /usr/sbin/slurmd
for _ in $(seq 1 60); do
    if sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
        echo ready
        exit 0
    fi
    sleep 1
done
echo "the node did not come up; logs in /var/log/slurm-local" >&2
sinfo >&2 || true
exit 1
