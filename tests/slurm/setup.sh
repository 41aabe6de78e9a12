#!/usr/bin/env bash
# A one-node Slurm cluster on localhost for the tests: installs Debian's slurm-wlm and munge (when
# missing), writes a slurm.conf and a munge key into STATE, and starts munged, slurmctld and slurmd
# from there (nothing under /etc is changed). Needs root.
#   tests/slurm/setup.sh STATE       then   export SLURM_CONF=STATE/slurm.conf
# tests/slurm/teardown.sh STATE cancels every job and stops the three daemons again.
set -euo pipefail
STATE="${1:?usage: tests/slurm/setup.sh STATE_DIR}"
if [ "$(id -u)" -ne 0 ]; then
    echo "tests/slurm/setup.sh: needs root (to install slurm-wlm and munge and run slurmd)" >&2
    exit 77
fi
"$(dirname "$0")/../apt-install.sh" --no-install-recommends slurm-wlm munge >/dev/null
mkdir -p "$STATE"
STATE="$(cd "$STATE" && pwd)"
mkdir -p "$STATE/munge" "$STATE/ctld" "$STATE/spool"
chmod 700 "$STATE/munge"
# munged refuses keys and sockets others may write; it runs as root here (--force), its own key
dd if=/dev/urandom of="$STATE/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$STATE/munge/munge.key"
/usr/sbin/munged --force --key-file="$STATE/munge/munge.key" \
    --socket="$STATE/munge/munge.socket" --pid-file="$STATE/munge/munged.pid" \
    --log-file="$STATE/munge/munged.log" --seed-file="$STATE/munge/munged.seed"
HOST="$(hostname -s)"
# the node as slurmd sees it (sockets, cores, threads, memory), less some memory for the system
NODE="$(/usr/sbin/slurmd -C | head -n 1 | sed -E 's/ UpTime=.*//')"
MEM="$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$NODE")"
NODE="$(sed -E "s/RealMemory=[0-9]+/RealMemory=$(( MEM * 9 / 10 ))/" <<<"$NODE")"
cat >"$STATE/slurm.conf" <<CONF
ClusterName=intentions-test
SlurmctldHost=$HOST(127.0.0.1)
SlurmUser=root
SlurmctldPort=${SLURMCTLD_PORT:-16817}
SlurmdPort=${SLURMD_PORT:-16818}
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$STATE/munge/munge.socket
StateSaveLocation=$STATE/ctld
SlurmdSpoolDir=$STATE/spool
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
SlurmctldLogFile=$STATE/slurmctld.log
SlurmdLogFile=$STATE/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/affinity
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
KillWait=30
MinJobAge=600
SlurmctldTimeout=30
SlurmdTimeout=30
$NODE NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=test Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$STATE/slurm.conf"
/usr/sbin/slurmctld -f "$SLURM_CONF"
/usr/sbin/slurmd -f "$SLURM_CONF"
# the node is up once sinfo says idle
for _ in $(seq 60); do
    if sinfo -h -o %t 2>/dev/null | grep -q '^idle'; then
        echo "slurm: one node ($HOST) up; export SLURM_CONF=$SLURM_CONF"
        exit 0
    fi
    sleep 1
done
echo "tests/slurm/setup.sh: the node never came up; see $STATE/slurmctld.log and $STATE/slurmd.log" >&2
sinfo >&2 || true
exit 1
