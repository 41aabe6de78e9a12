#!/usr/bin/env bash
# Steps per second from Python: intentions' VecEnv (1, 64 and 1024 worlds per call) and
# parallel_env against mpe2's simple_spread_v3, on one core (taskset -c CORE), in one run.
# Writes its table into docs/performance.md between <!-- python-bench:begin --> and
# <!-- python-bench:end --> (the file is created with just that block if it does not exist).
#
#   bench/python-env.sh [--core N] [--seconds S]
#
# Uses .venv-python (python/setup-venv.sh) with mpe2 < 1.2 added to it (1.2 renamed simple_spread_v3).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
CORE=0
ARGS=()
while [ $# -gt 0 ]; do
    case "$1" in
        --core) CORE="$2"; shift 2 ;;
        *) ARGS+=("$1"); shift ;;
    esac
done

"$REPO/python/setup-venv.sh"
PY="$REPO/.venv-python/bin/python"
"$PY" -c 'from mpe2 import simple_spread_v3' 2>/dev/null || "$PY" -m pip install --quiet "mpe2<1.2"

cd "$REPO"
OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 taskset -c "$CORE" "$PY" "$HERE/python_env_speed.py" \
    --core "$CORE" --out "$REPO/docs/performance.md" "${ARGS[@]+"${ARGS[@]}"}"
