#!/bin/bash
# Stands up a single-node Slurm cluster on this machine from Debian's packages (slurm-wlm,
# munge), submits a 4-task job array of a small render with submit.sh and its dependent
# merge, waits for them, and compares the merged image with a single-process render of the
# same samples. Needs root and starts daemons; not part of CI.
#
#   deploy/slurm/local-test.sh [SCENE] [SPP]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
scene=${1:-$root/scenes/cornell.toml}
spp=${2:-64}
work=${WORK:-/tmp/neumann-slurm}
neumann=$root/target/release/neumann

if [ "$(id -u)" != 0 ]; then
    echo "local-test.sh needs root (it installs packages and starts munged, slurmctld, slurmd)" >&2
    exit 2
fi
command -v slurmctld > /dev/null || apt-get install -y -q slurm-wlm munge
[ -x "$neumann" ] || (cd "$root" && cargo build --release)

host=$(hostname -s)
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 1024 ))
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm "$work"
cat > /etc/slurm/slurm.conf <<EOF
ClusterName=neumann-local
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF

# munge: a key, then the daemon.
if [ ! -s /etc/munge/munge.key ]; then
    dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
fi
chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
mkdir -p /run/munge && chown munge:munge /run/munge
pgrep -x munged > /dev/null || runuser -u munge -- /usr/sbin/munged
pgrep -x slurmctld > /dev/null || /usr/sbin/slurmctld
pgrep -x slurmd > /dev/null || /usr/sbin/slurmd
for _ in $(seq 30); do
    sinfo -h -o %T 2>/dev/null | grep -qE 'idle|mixed|alloc' && break
    sleep 1
done
echo "== the cluster"
sinfo

echo "== a 4-task array of $(basename "$scene") at $spp spp, and its merge"
rm -rf "$work/out" && mkdir -p "$work/out"
cd "$work"
jobs=$(NEUMANN=$neumann "$here/submit.sh" "$scene" "$spp" 4 "$work/out" "$work/merged.png" \
    --width 256 --height 192)
echo "$jobs"
merge_job=${jobs##* }
for _ in $(seq 600); do
    state=$(scontrol show job "$merge_job" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | cut -d= -f2)
    case $state in
        COMPLETED) break ;;
        FAILED | CANCELLED | TIMEOUT | NODE_FAIL | OUT_OF_MEMORY)
            echo "merge job $merge_job: $state" >&2
            cat "$work"/neumann-*.log >&2
            exit 1
            ;;
    esac
    sleep 1
done
cat "$work"/neumann-merge-*.log
ls -l "$work/out"

echo "== the same samples in one process"
"$neumann" render "$scene" --spp "$spp" --width 256 --height 192 --hdr "$work/single.exr" --quiet
"$neumann" diff "$work/merged.exr" "$work/single.exr"
