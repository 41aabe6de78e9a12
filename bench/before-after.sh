#!/usr/bin/env bash
# The distributed system before and after a change, measured in one run: REV (a commit) is built in a
# worktree under target/, then
#   1. idle learner (no updates: the replay never reaches --min-replay), 1, 2, 4 and 8 actors,
#      20 000 episodes, REV and HEAD alternated ROUNDS times: aggregate steps/s, and from the actors'
#      logs the producing rate and the transport's cost per batch;
#   2. vanilla seed 1 for EPISODES episodes, REV on one core and HEAD on the other at the same time,
#      then the cores swapped, ROUNDS times: inproc, and lockstep through the processes (learner, one
#      actor and the evaluator on one core); the training wall time is the last metrics.csv row's.
#   bench/before-after.sh REV [ROUNDS=3] [EPISODES=10000]     results in target/before-after/
# HEAD's idle runs skip the evaluator's probes and final Sheldon grid (flags REV may not have), so that
# both sides' evaluators do only their periodic and final evaluations.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
REV="${1:?usage: bench/before-after.sh REV [ROUNDS] [EPISODES]}"
ROUNDS="${2:-3}"
EPISODES="${3:-10000}"
cd "$REPO"
SHORT="$(git rev-parse --short "$REV")"
TREE="$REPO/target/before-$SHORT"
[ -d "$TREE" ] || git worktree add --detach "$TREE" "$SHORT" >/dev/null
(cd "$TREE" && cargo build --release --bins >/dev/null)
cargo build --release --bins >/dev/null
BEFORE="$TREE/target/release/intentions"
AFTER="$REPO/target/release/intentions"
OUT="$REPO/target/before-after"
rm -rf "$OUT"; mkdir -p "$OUT"
bin() { if [ "$1" = before ]; then echo "$BEFORE"; else echo "$AFTER"; fi; }
echo "### $SHORT (before) against HEAD $(git rev-parse --short HEAD) (after); $(lscpu | sed -n 's/^Model name: *//p')"
for r in $(seq 1 "$ROUNDS"); do
    for side in before after; do
        extra=()
        [ "$side" = after ] && extra=(--probe-every 0 --no-final-sheldon --no-final-probes)
        for n in 1 2 4 8; do
            dir="$OUT/idle-$side-$n-$r"
            start=$(date +%s.%N)
            "$(bin $side)" train --actors "$n" --episodes 20000 --min-replay 1000000 --save-every 20000 \
                "${extra[@]}" --quiet --run-dir "$dir" 2> "$dir.err"
            end=$(date +%s.%N)
            awk -v s="$side" -v n="$n" -v r="$r" -v a="$start" -v b="$end" \
                'BEGIN { printf "idle %s, %d actors, round %d: %.0f steps/s aggregate\n", s, n, r, 500000 / (b - a) }'
        done
    done
done
for side in before after; do
    for n in 1 2 4 8; do
        cat "$OUT"/idle-$side-$n-*/logs/actor-*.log | python3 -c "
import re, statistics as st, sys
rate, us, pct = [], [], []
for line in sys.stdin:
    m = re.search(r'(\d+) steps in \d+ batches; producing ([\d.]+) s, transport [\d.]+ s \(([\d.]+) % of producing, ([\d.]+) µs', line)
    if m:
        rate.append(int(m[1]) / float(m[2])); pct.append(float(m[3])); us.append(float(m[4]))
print(f'idle $side, $n actors: per actor {st.median(rate) / 1e3:.0f} k steps/s producing, transport {st.median(us):.1f} µs a batch ({st.median(pct):.2f} % of producing); medians of {len(us)} actor logs')
"
    done
done
train() { # side core mode dir
    if [ "$3" = inproc ]; then
        "$(bin "$1")" train --transport inproc --cores "$2" --episodes "$EPISODES" --seed 1 --quiet --run-dir "$4" 2> "$4.err"
    else
        "$(bin "$1")" train --actors 1 --lockstep --cores "$2" --episodes "$EPISODES" --seed 1 --quiet --run-dir "$4" 2> "$4.err"
    fi
}
wall() { tail -1 "$1/metrics.csv" | awk -F, '{ print $NF }'; }
for r in $(seq 1 "$ROUNDS"); do
    for mode in lockstep inproc; do
        for c in 0 1; do
            o=$((1 - c))
            train before "$c" "$mode" "$OUT/b-$mode-$c-$r" &
            train after "$o" "$mode" "$OUT/a-$mode-$o-$r"
            wait
            b=$(wall "$OUT/b-$mode-$c-$r"); a=$(wall "$OUT/a-$mode-$o-$r")
            awk -v m="$mode" -v r="$r" -v c="$c" -v o="$o" -v b="$b" -v a="$a" \
                'BEGIN { printf "%s, round %d: before on core %d %.1f s, after on core %d %.1f s, after/before %.3f\n", m, r, c, b, o, a, a / b }'
            echo "$mode $b $a" >> "$OUT/pairs.txt"
        done
    done
done
python3 - "$OUT/pairs.txt" <<'EOF'
import statistics as st, sys
rows = [line.split() for line in open(sys.argv[1])]
mean = lambda mode, i: st.mean(float(r[i]) for r in rows if r[0] == mode)
for side, i in (("before", 1), ("after", 2)):
    print(f"{side}: lockstep {mean('lockstep', i):.1f} s, inproc {mean('inproc', i):.1f} s, "
          f"processes / inproc {mean('lockstep', i) / mean('inproc', i):.3f}")
EOF
