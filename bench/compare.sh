#!/usr/bin/env bash
# Side-by-side speed comparison with the reference programs of bench/reference, in one run,
# alternated ROUNDS times (default 3) so that machine noise hits both sides, then a table of
# medians and ratios (ours / reference), and the round against the core's fma peak (`bench peak`,
# the best of all rounds): its products alone at that peak, against the target of 0.8 × XLA.
# Under the table, the per-round medians of the update rounds, so that the noise can be judged, and
# the fastest repetition of each (the least disturbed by the machine).
# Then, per path of the products this CPU has (`intentions bench --isa`: avx512, avx512-tiles,
# avx2; scalar only on a CPU with neither; the list in ISAS overrides it), the one-core round,
# its share of the core's fma peak and of the path's own, and its ratio to XLA's one-core round.
# The tables also go to docs/performance.md, in the block of this kind of CPU (bench/perf_doc.py).
#   bench/compare.sh [ROUNDS]          ISAS="avx2 scalar" bench/compare.sh 1
# One core: everything pinned to core 0. Two cores: taskset -c 0,1, our round with
# --learner-threads 2, JAX with its default threading. Sets up its venv: bench/reference/setup.sh.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
ROUNDS="${1:-3}"
cd "$REPO"
cargo build --release --bin intentions >/dev/null
BIN="$REPO/target/release/intentions"
PY="$REPO/.venv-bench/bin/python"
"$HERE/reference/setup.sh" >/dev/null
OUT="$(mktemp -d)"
XLA_1CORE="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
NOBLAS=(env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1)
has() { grep -m1 '^flags' /proc/cpuinfo | grep -qw "$1"; }
if [ -z "${ISAS:-}" ]; then
    ISAS=""
    has avx512f && ISAS="avx512 avx512-tiles"
    has avx2 && has fma && ISAS="$ISAS avx2"
    # the scalar path (a round takes seconds) only where there is no vector path
    [ -n "$ISAS" ] || ISAS="scalar"
fi
LOAD_START="$(cut -d' ' -f1-3 /proc/loadavg)"
for r in $(seq 1 "$ROUNDS"); do
    echo "### round $r of $ROUNDS (load $(cut -d' ' -f1-3 /proc/loadavg))"
    taskset -c 0 "$BIN" bench env --repeats 5 --json >>"$OUT/env.jsonl"
    taskset -c 0 "$PY" "$HERE/reference/mpe2_speed.py" --steps 10000 --repeats 3 \
        | grep "parallel, discrete, pre-generated" >>"$OUT/mpe2.txt"
    taskset -c 0 "$BIN" bench update --repeats 7 --json >>"$OUT/update1.jsonl"
    XLA_FLAGS="$XLA_1CORE" taskset -c 0 "$PY" "$HERE/reference/jax_update_round.py" --rounds 100 \
        --json "$OUT/jax1-$r.json" >/dev/null
    taskset -c 0,1 "$BIN" bench update --repeats 7 --learner-threads 2 --json >>"$OUT/update2.jsonl"
    taskset -c 0,1 "$PY" "$HERE/reference/jax_update_round.py" --rounds 100 \
        --json "$OUT/jax2-$r.json" >/dev/null
    taskset -c 0 "$BIN" bench gemm --json >>"$OUT/gemm.jsonl"
    taskset -c 0 "$BIN" bench peak --json >>"$OUT/peak.jsonl"
    "${NOBLAS[@]}" taskset -c 0 "$PY" "$HERE/reference/sgemm_rate.py" >"$OUT/sgemm-$r.json"
    for isa in $ISAS; do
        taskset -c 0 "$BIN" bench update --repeats 7 --isa "$isa" --json >>"$OUT/update1-$isa.jsonl"
        taskset -c 0 "$BIN" bench peak --isa "$isa" --json >>"$OUT/peak-$isa.jsonl"
    done
done
CPU="$(lscpu | sed -n 's/^Model name: *//p')"
echo "### $CPU, $(nproc) cores; raw outputs in $OUT"
python3 - "$OUT" "$REPO/docs/performance.md" "$CPU" "$ROUNDS" "$ISAS" "$LOAD_START" \
    "$(cut -d' ' -f1-3 /proc/loadavg)" "$(git rev-parse --short HEAD)" "$HERE" <<'EOF'
import datetime, glob, json, os, re, statistics, sys
out, doc, cpu, rounds, isas, load_start, load_end, commit, here = sys.argv[1:]
sys.path.insert(0, here)
from perf_doc import cpu_kind, put_block, vector_flags
med = statistics.median
jl = lambda f: [json.loads(l) for l in open(f"{out}/{f}")]
env = med(x["env"]["steps_per_second"] for x in jl("env.jsonl"))
mpe2 = med(float(l.split("median")[1].split()[0]) for l in open(f"{out}/mpe2.txt"))
one = med(x["update"]["round_ms"] for x in jl("update1.jsonl"))
two = med(x["update"]["round_ms"] for x in jl("update2.jsonl"))
gflop = jl("update1.jsonl")[0]["update"]["gflop_per_round"]
default_isa = jl("update1.jsonl")[0]["isa"]
jax1 = med(json.load(open(f))["median_ms"] for f in glob.glob(f"{out}/jax1-*.json"))
jax2 = med(json.load(open(f))["median_ms"] for f in glob.glob(f"{out}/jax2-*.json"))
ours_gemm = med(x["gemm"]["gflops"] for x in jl("gemm.jsonl"))
def blas(f):
    r = json.load(open(f))["results"]
    # Σ flops / Σ time, as `intentions bench gemm` reports it
    flops = sum(x["gflops"] * x["us"] for x in r)
    return flops / sum(x["us"] for x in r)
ref_gemm = med(blas(f) for f in glob.glob(f"{out}/sgemm-*.json"))
# the ceiling: the best fma-chain rate of all rounds (noise only slows a loop without memory)
peak = max(x["peak"]["gflops"] for x in jl("peak.jsonl"))
rate = gflop / one * 1e3  # the one-core round's GFLOP/s
rows = [
    ("env steps/s (1 core)", f"{env:,.0f}", f"{mpe2:,.0f} (mpe2)", env / mpe2),
    ("update round ms (1 core)", f"{one:.2f}", f"{jax1:.2f} (JAX/XLA)", one / jax1),
    ("update round ms (2 cores)", f"{two:.2f}", f"{jax2:.2f} (JAX/XLA)", two / jax2),
    ("two-core / one-core round", f"{two / one:.2f}", f"{jax2 / jax1:.2f}", (two / one) / (jax2 / jax1)),
    ("SGEMM GFLOP/s (6 shapes, 1 core)", f"{ours_gemm:.1f}", f"{ref_gemm:.1f} (OpenBLAS)", ours_gemm / ref_gemm),
    ("round GFLOP/s (1 core)", f"{rate:.1f}", f"{ref_gemm:.1f} (SGEMM floor)", rate / ref_gemm),
    ("round GFLOP/s / fma peak (1 core)", f"{rate:.1f}", f"{peak:.1f} (fma peak)", rate / peak),
    ("round's products at the fma peak, ms", f"{gflop / peak * 1e3:.2f}", f"{0.8 * jax1:.2f} (0.8 × XLA)", gflop / peak * 1e3 / (0.8 * jax1)),
]
table = [f"| {'medians (products: ' + default_isa + ')':<38} | {'ours':>12} | {'reference':>22} | ours / ref |",
         f"|{'-' * 40}|{'-' * 14}|{'-' * 24}|-----------:|"]
table += [f"| {name:<38} | {a:>12} | {b:>22} | {r:>10.2f} |" for name, a, b, r in rows]
paths = [f"| {'path (1 core)':<14} | {'round ms':>9} | {'GFLOP/s':>8} | {'path peak':>9} | "
         f"{'share of path peak':>18} | {'share of core peak':>18} | {'ours / XLA':>10} |",
         f"|{'-' * 16}|{'-' * 10}:|{'-' * 9}:|{'-' * 10}:|{'-' * 19}:|{'-' * 19}:|{'-' * 11}:|"]
for isa in isas.split():
    ms = med(x["update"]["round_ms"] for x in jl(f"update1-{isa}.jsonl"))
    own = max(x["peak"]["gflops"] for x in jl(f"peak-{isa}.jsonl"))
    r = gflop / ms * 1e3
    paths.append(f"| {isa:<14} | {ms:>9.2f} | {r:>8.1f} | {own:>9.1f} | {r / own:>18.2f} | "
                 f"{r / peak:>18.2f} | {ms / jax1:>10.2f} |")
# the per-round medians in the order of the rounds (jax files by their round number)
ours_rounds = lambda f: " ".join(f'{x["update"]["round_ms"]:.2f}' for x in jl(f))
round_of = lambda f: int(re.findall(r"\d+", f)[-1])
jax_rounds = lambda pattern: " ".join(
    f'{json.load(open(f))["median_ms"]:.2f}' for f in sorted(glob.glob(f"{out}/{pattern}"), key=round_of))
noise = (f"Per-round medians, ms (the machine's noise): one core ours {ours_rounds('update1.jsonl')}, "
         f"XLA {jax_rounds('jax1-*.json')}; two cores ours {ours_rounds('update2.jsonl')}, "
         f"XLA {jax_rounds('jax2-*.json')}.")
# the least disturbed repetition of all rounds (ours: a mean of 10 rounds; XLA: one round)
fast1 = min(x["update"]["round_ms_min"] for x in jl("update1.jsonl"))
fast2 = min(x["update"]["round_ms_min"] for x in jl("update2.jsonl"))
jax_fast = lambda pattern: min(json.load(open(f))["min_ms"] for f in glob.glob(f"{out}/{pattern}"))
xfast1, xfast2 = jax_fast("jax1-*.json"), jax_fast("jax2-*.json")
fastest = (f"Fastest repetition of all rounds, ms (the least disturbed; ours a mean of 10 rounds, XLA one "
           f"round): one core ours {fast1:.2f}, XLA {xfast1:.2f}; two cores ours {fast2:.2f}, XLA "
           f"{xfast2:.2f}; two-core / one-core ours {fast2 / fast1:.2f}, XLA {xfast2 / xfast1:.2f}.")
print("\n".join(table))
print(noise)
print(fastest)
print()
print("\n".join(paths))
isa_flags = vector_flags()
date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
put_block(doc, "compare", cpu_kind(), [
    f"`bench/compare.sh {rounds}` at {commit}, {date}: {cpu}, {os.cpu_count()} cores, {isa_flags}; "
    f"load average {load_start} at the start, {load_end} at the end.",
    "",
    f"Method: {rounds} round(s) alternating ours and the reference programs of bench/reference in one "
    "run of the script, each figure the median over the rounds of per-round medians (the fma peak: the best "
    "repetition of all rounds). One core: `taskset -c 0`, XLA with one thread; two cores: "
    "`taskset -c 0,1`, `--learner-threads 2`, XLA with its default threading. The update round is "
    f"{gflop:.3f} GFLOP (vanilla, 3 agents, batch 1024, 128 units).",
    "",
    *table,
    "",
    noise,
    "",
    fastest,
    "",
    "Per path of the products (`intentions bench update --isa PATH`, one core; the path peak is "
    "`bench peak --isa PATH`, the core peak the widest path's):",
    "",
    *paths,
])
print(f"wrote {doc}")
EOF
