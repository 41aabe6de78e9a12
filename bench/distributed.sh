#!/usr/bin/env bash
# Distributed throughput on cores 0 and 1 (learner on core 0, actors and evaluator on core 1):
#   1. aggregate environment steps/s with 1, 2, 4 and 8 actors, learner idle (no updates: the
#      replay never reaches --min-replay), 20 000 episodes each; the evaluator does only its final
#      4000-episode evaluation (no probes during training, no final Sheldon grid or probes), so the wall
#      time is the actors' and the transport's;
#   2. the transport's cost per published batch against the time to produce it (from the actors' logs);
#   3. the wall time of a 60 000-episode vanilla run with 2 actors (skip with QUICK=1), beside inproc.
#   bench/distributed.sh            results in target/bench-distributed/
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
cd "$REPO"
cargo build --release --bins >/dev/null
BIN="$REPO/target/release/intentions"
OUT="$REPO/target/bench-distributed"
rm -rf "$OUT"; mkdir -p "$OUT"
for n in 1 2 4 8; do
    dir="$OUT/idle-$n"
    start=$(date +%s.%N)
    "$BIN" train --actors "$n" --episodes 20000 --min-replay 1000000 --save-every 20000 \
        --probe-every 0 --no-final-sheldon --no-final-probes --quiet --run-dir "$dir" 2> "$dir.err"
    end=$(date +%s.%N)
    steps=500000
    awk -v n="$n" -v s="$steps" -v a="$start" -v b="$end" 'BEGIN { printf "idle learner, %d actors: %.0f steps/s aggregate (wall %.2f s)\n", n, s / (b - a), b - a }'
    cat "$dir"/logs/actor-*.log | sed 's/^/    /'
done
if [ "${QUICK:-0}" != 1 ]; then
    for t in iceoryx2 inproc; do
        dir="$OUT/vanilla-60k-$t"
        start=$(date +%s.%N)
        if [ $t = inproc ]; then
            taskset -c 0 "$BIN" train --transport inproc --episodes 60000 --quiet --run-dir "$dir" 2> "$dir.err"
        else
            "$BIN" train --actors 2 --episodes 60000 --quiet --run-dir "$dir" 2> "$dir.err"
        fi
        end=$(date +%s.%N)
        awk -v t="$t" -v a="$start" -v b="$end" 'BEGIN { printf "60 000-episode vanilla run, %s: wall %.1f s\n", t, b - a }'
        tail -1 "$dir.err" | sed 's/^/    /'
        [ -f "$dir/eval-final.json" ] && sed 's/^/    /' "$dir/eval-final.json" | tr -d '\n' && echo
        cat "$dir"/logs/actor-*.log 2>/dev/null | sed 's/^/    /' || true
    done
fi
