#!/usr/bin/env bash
# Stop the daemons tests/slurm/start.sh started (by their pid files).
set -uo pipefail
DIR=${SLURM_TEST_DIR:-/tmp/shapeprint-slurm}
for p in "$DIR/slurmd.pid" "$DIR/slurmctld.pid"; do
    [ -s "$p" ] && kill "$(cat "$p")" 2>/dev/null
done
for _ in $(seq 1 50); do
    pgrep -x slurmctld >/dev/null || pgrep -x slurmd >/dev/null || exit 0
    sleep 0.1
done
echo "slurm daemons still running" >&2
