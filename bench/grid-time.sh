#!/usr/bin/env bash
# The wall time of the paper's whole grid (4 schemes × 5 seeds × 100 000 episodes, `reproduce`'s
# defaults) on two cores of the machine it runs on, from a sample of it: `intentions reproduce --seeds 2
# --cores 0,1 --one-core-per-run` into OUT (8 runs, two side by side as in a two-core grid: ensemble 1–2, vanilla 1–2, shuffle 1–2, shared 1–2), then
# bench/grid-makespan.py packs the measured per-run times of each scheme (training + final
# evaluation) as `reproduce` queues the 20 runs of the grid (longest scheme first, each run to the
# first free core) and prints the grid's makespan. Resumable like `reproduce` (finished runs are
# kept, so an interrupted sample can be continued; the times of a resumed run then do not count).
#   bench/grid-time.sh [OUT=target/grid-time] [EPISODES=100000]    (fewer EPISODES: a smoke test)
# With the results of a full grid, bench/grid-makespan.py OUT gives the same packing of its 20 runs.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
OUT="${1:-$REPO/target/grid-time}"
EPISODES="${2:-100000}"
cd "$REPO"
cargo build --release --bins >/dev/null
echo "### $(lscpu | sed -n 's/^Model name: *//p'), $(nproc) cores, $(date -u '+%F %H:%M UTC')"
start=$(date +%s)
"$REPO/target/release/intentions" reproduce --out "$OUT" --seeds 2 --episodes "$EPISODES" \
    --cores 0,1 --one-core-per-run
echo "### the sample took $(( $(date +%s) - start )) s"
python3 "$HERE/grid-makespan.py" "$OUT" --seeds 5 --cores 2
