#!/usr/bin/env bash
# Start a single-node Slurm (slurmctld + slurmd + munged) for the Slurm tests.
#
# For a disposable test machine (CI, a container) running Debian 12 as root without
# systemd. It installs Debian's Slurm 22.05 packages when `sbatch` is absent, writes a
# minimal /etc/slurm/slurm.conf for this one node (only when that file is absent or was
# written by this script), and starts the daemons with their state under $SLURM_TEST_DIR
# (default /tmp/shapeprint-slurm). Idempotent: a second call with the daemons up returns
# at once. Stop them with tests/slurm/stop.sh.
set -euo pipefail

DIR=${SLURM_TEST_DIR:-/tmp/shapeprint-slurm}
CONF=/etc/slurm/slurm.conf
MARK="# written by shapeprint tests/slurm/start.sh"

if [ "$(id -u)" != 0 ]; then
    echo "tests/slurm/start.sh: needs root (installs packages, starts daemons); skipping" >&2
    exit 1
fi

if ! command -v sbatch >/dev/null || ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -q --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null 2>&1 \
        || { apt-get update -q >/dev/null && apt-get install -y -q --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null; }
fi

if squeue -h >/dev/null 2>&1 && sinfo -h -o %T 2>/dev/null | grep -qE 'idle|mix|alloc'; then
    echo "slurm already running"
    exit 0
fi

mkdir -p "$DIR"/{state,spool,log}

# munge: the package created the key; the daemon needs its run directory.
mkdir -p /run/munge && chown munge:munge /run/munge && chmod 755 /run/munge
if ! pgrep -x munged >/dev/null; then
    [ -s /etc/munge/munge.key ] || { runuser -u munge -- /usr/sbin/mungekey --create 2>/dev/null || true; }
    runuser -u munge -- /usr/sbin/munged
fi

HOST=$(hostname -s)
CPUS=$(nproc)
MEM=$(slurmd -C | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p')
MEM=$(( MEM * 9 / 10 ))

if [ -e "$CONF" ] && ! head -1 "$CONF" | grep -qF "$MARK"; then
    echo "tests/slurm/start.sh: $CONF exists and was not written by this script; using it as is" >&2
else
    mkdir -p /etc/slurm
    cat > "$CONF" <<CONF
$MARK
ClusterName=shapeprint-test
SlurmctldHost=$HOST
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0,sched_min_interval=0
MaxArraySize=10001
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
SlurmUser=root
InactiveLimit=0
KillWait=5
MinJobAge=300
NodeName=$HOST CPUs=$CPUS RealMemory=$MEM State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
CONF
fi

pgrep -x slurmctld >/dev/null || slurmctld -c
pgrep -x slurmd >/dev/null || slurmd

for _ in $(seq 1 100); do
    if sinfo -h -o %T 2>/dev/null | grep -qE 'idle|mix|alloc'; then
        echo "slurm up: node $HOST, $CPUS CPUs, ${MEM} MB"
        exit 0
    fi
    sleep 0.2
done
echo "tests/slurm/start.sh: the node did not become idle; logs in $DIR/log" >&2
sinfo >&2 || true
exit 1
