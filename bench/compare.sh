#!/usr/bin/env bash
# Side-by-side speed comparison with the reference programs of shared/bench, in one sitting, each
# pinned to core 0, alternated ROUNDS times (default 2) so that machine noise hits both sides.
#   bench/compare.sh [ROUNDS]
# Needs the reference venv: bench/reference/setup.sh (PyPI only). Prints raw outputs; the README
# quotes the medians.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
ROUNDS="${1:-2}"
cd "$REPO"
cargo build --release --bin intentions >/dev/null
BIN="$REPO/target/release/intentions"
"$HERE/reference/setup.sh" >/dev/null
for r in $(seq 1 "$ROUNDS"); do
    echo "### round $r"
    echo "--- intentions bench env (core 0)"
    taskset -c 0 "$BIN" bench env --repeats 5
    echo "--- mpe2 (core 0)"
    taskset -c 0 "$HERE/reference/run.sh" mpe2 2>&1 | grep -E "parallel|core|AEC" || true
    echo "--- intentions bench update (core 0)"
    taskset -c 0 "$BIN" bench update --repeats 7
    echo "--- jax update round (core 0)"
    "$HERE/reference/run.sh" jax 2>&1 | grep -iE "median|round|GFLOP" | head -5 || true
done
echo "### SGEMM floor (numpy/OpenBLAS, core 0)"
"$HERE/reference/run.sh" sgemm 2>&1 | grep -E "GFLOP|blas|fwd|dW|dX" | head -16 || true
