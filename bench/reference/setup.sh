#!/usr/bin/env bash
# Create the Python venv used by bench/reference/run.sh: $REPO/.venv-bench with the
# reference packages (mpe2 + pettingzoo for the env benchmark, CPU jax for the update
# round, numpy for SGEMM, threadpoolctl to report the OpenBLAS kernel). PyPI only.
# Idempotent: if the venv already imports everything, it exits at once.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
VENV="$REPO/.venv-bench"
PY="$VENV/bin/python"
# mpe2 < 1.2: 1.2.0 renamed simple_spread_v3 (the env the project times against) to simple_spread_v4.
PKGS=("mpe2<1.2" pettingzoo numpy jax threadpoolctl)

# Fast path: venv exists and every package imports.
if [ -x "$PY" ] && "$PY" -c "import pettingzoo, numpy, jax, threadpoolctl; from mpe2 import simple_spread_v3" 2>/dev/null; then
    echo "setup.sh: $VENV already has ${PKGS[*]}; nothing to do"
    exit 0
fi

[ -x "$PY" ] || python3 -m venv "$VENV"
"$PY" -m pip install --upgrade pip
# Plain `jax` from PyPI pulls in the CPU-only jaxlib.
"$PY" -m pip install "${PKGS[@]}"

"$PY" -c "import mpe2, pettingzoo, numpy, jax, threadpoolctl; \
print('setup.sh: ok: numpy', numpy.__version__, 'jax', jax.__version__, 'pettingzoo', pettingzoo.__version__)"
