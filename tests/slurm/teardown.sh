#!/usr/bin/env bash
# Stops what tests/slurm/setup.sh STATE started: cancels every job, then stops slurmd, slurmctld and
# munged (by their pid files in STATE) and waits until they are gone.
set -uo pipefail
STATE="${1:?usage: tests/slurm/teardown.sh STATE_DIR}"
export SLURM_CONF="$STATE/slurm.conf"
if [ -f "$SLURM_CONF" ]; then
    scancel --full --quiet --user=root 2>/dev/null
    # the jobs' processes end before their daemons do
    for _ in $(seq 60); do
        [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break
        sleep 1
    done
fi
stop() {
    local pidfile="$1" pid
    [ -f "$pidfile" ] || return 0
    pid="$(cat "$pidfile")"
    kill -TERM "$pid" 2>/dev/null || return 0
    for _ in $(seq 100); do
        kill -0 "$pid" 2>/dev/null || return 0
        sleep 0.1
    done
    kill -KILL "$pid" 2>/dev/null
}
stop "$STATE/slurmd.pid"
stop "$STATE/slurmctld.pid"
stop "$STATE/munge/munged.pid"
exit 0
