#!/usr/bin/env bash
# Run the reference Python benchmarks of this folder (copied from the team's shared/bench) with the single-core command
# lines given in their docstrings, shortened where the scripts have options for it.
#   usage: bench/reference/run.sh [mpe2|jax|sgemm]      (default: all three)
# Needs the venv from bench/reference/setup.sh.
# The machine is noisy: compare with the Rust side in the same sitting, quote ratios.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
SHARED_DIR="$HERE"
PY="$REPO/.venv-bench/bin/python"
WHAT="${1:-all}"

case "$WHAT" in all|mpe2|jax|sgemm) ;; *) echo "usage: $0 [mpe2|jax|sgemm]" >&2; exit 2 ;; esac
[ -x "$PY" ] || { echo "no venv at $PY: run bench/reference/setup.sh first" >&2; exit 1; }
[ -d "$SHARED_DIR" ] || { echo "no benchmark folder at $SHARED_DIR (set SHARED_DIR)" >&2; exit 1; }

# XLA single-threaded, as in the docstrings of jax_update_round.py and sgemm_rate.py.
XLA_1CORE="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"

banner() { echo; echo "=== $* ==="; echo "+ load: $(cut -d' ' -f1-3 /proc/loadavg)"; }

if [ "$WHAT" = all ] || [ "$WHAT" = mpe2 ]; then
    # Docstring line: <venv>/bin/python mpe2_speed.py (the script sets OMP/OPENBLAS threads to 1
    # itself and is single-threaded). --steps 10000 instead of 50000 keeps it to ~40 s.
    banner "mpe2_speed.py (simple_spread_v3 env-steps/s, one process)"
    "$PY" "$SHARED_DIR/mpe2_speed.py" --steps 10000 --repeats 3
fi

if [ "$WHAT" = all ] || [ "$WHAT" = jax ]; then
    # Docstring one-core line, as is (--rounds 100 already takes only a few seconds after compile).
    banner "jax_update_round.py (one MADDPG update round, XLA single-threaded, pinned to core 0)"
    XLA_FLAGS="$XLA_1CORE" taskset -c 0 "$PY" "$SHARED_DIR/jax_update_round.py" --rounds 100
fi

if [ "$WHAT" = all ] || [ "$WHAT" = sgemm ]; then
    # numpy/OpenBLAS: docstring line, with OPENBLAS_CORETYPE/OPENBLAS_L2_SIZE unset for this
    # command only (they force an older, slower kernel on a current numpy).
    NOBLASPIN=(env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1)
    banner "sgemm_rate.py (numpy/OpenBLAS, one thread, pinned to core 0)"
    # Which OpenBLAS kernel numpy picks under exactly this environment (needs threadpoolctl).
    "${NOBLASPIN[@]}" taskset -c 0 "$PY" -c '
import numpy, threadpoolctl
for d in threadpoolctl.threadpool_info():
    print("blas:", d.get("internal_api"), d.get("version"), "kernel", d.get("architecture"), "threads", d.get("num_threads"))
' 2>/dev/null || echo "blas: (threadpoolctl not available)"
    "${NOBLASPIN[@]}" taskset -c 0 "$PY" "$SHARED_DIR/sgemm_rate.py"

    # Same shapes through a jitted JAX dot (docstring's --jax line).
    banner "sgemm_rate.py --jax (XLA single-threaded, pinned to core 0)"
    XLA_FLAGS="$XLA_1CORE" taskset -c 0 "$PY" "$SHARED_DIR/sgemm_rate.py" --jax
fi
