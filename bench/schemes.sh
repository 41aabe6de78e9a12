#!/usr/bin/env bash
# The update round of each scheme on one core (`intentions bench update --scheme S`, taskset -c 0),
# the four schemes alternated ROUNDS times (default 3) in one run, each figure the median over the
# rounds of per-round medians, and its ratio to vanilla's. Writes its table into
# docs/performance.md, in the block of this kind of CPU (bench/perf_doc.py).
#   bench/schemes.sh [ROUNDS]
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
ROUNDS="${1:-3}"
cd "$REPO"
cargo build --release --bin intentions >/dev/null
BIN="$REPO/target/release/intentions"
OUT="$(mktemp -d)"
SCHEMES="vanilla shuffle shared ensemble"
LOAD_START="$(cut -d' ' -f1-3 /proc/loadavg)"
for r in $(seq 1 "$ROUNDS"); do
    echo "### round $r of $ROUNDS (load $(cut -d' ' -f1-3 /proc/loadavg))"
    for s in $SCHEMES; do
        taskset -c 0 "$BIN" bench update --scheme "$s" --repeats 7 --json >>"$OUT/$s.jsonl"
    done
done
CPU="$(lscpu | sed -n 's/^Model name: *//p')"
python3 - "$OUT" "$REPO/docs/performance.md" "$CPU" "$ROUNDS" "$SCHEMES" "$LOAD_START" \
    "$(cut -d' ' -f1-3 /proc/loadavg)" "$(git rev-parse --short HEAD)" "$HERE" <<'EOF'
import datetime, json, os, statistics, sys
out, doc, cpu, rounds, schemes, load_start, load_end, commit, here = sys.argv[1:]
sys.path.insert(0, here)
from perf_doc import cpu_kind, put_block
runs = {s: [json.loads(l) for l in open(f"{out}/{s}.jsonl")] for s in schemes.split()}
ms = {s: statistics.median(x["update"]["round_ms"] for x in r) for s, r in runs.items()}
isa = runs["vanilla"][0]["isa"]
rows = [f"| {'scheme':<9} | {'GFLOP a round':>13} | {'round ms':>8} | {'/ vanilla':>9} | per-round medians, ms |",
        f"|{'-' * 11}|{'-' * 14}:|{'-' * 9}:|{'-' * 10}:|{'-' * 23}|"]
for s, r in runs.items():
    each = " ".join(f'{x["update"]["round_ms"]:.2f}' for x in r)
    rows.append(f"| {s:<9} | {r[0]['update']['gflop_per_round']:>13.3f} | {ms[s]:>8.2f} | "
                f"{ms[s] / ms['vanilla']:>9.2f} | {each} |")
print("\n".join(rows))
date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
put_block(doc, "schemes", cpu_kind(), [
    f"`bench/schemes.sh {rounds}` at {commit}, {date}: {cpu}, {os.cpu_count()} cores, products "
    f"{isa}; load average {load_start} at the start, {load_end} at the end. One core "
    "(`taskset -c 0 intentions bench update --scheme S --repeats 7`), the schemes alternated "
    f"{rounds} time(s), each figure the median of the per-round medians.",
    "",
    *rows,
])
print(f"wrote {doc}")
EOF
