#!/usr/bin/env bash
# Makes $REPO/.venv-python: a venv with the package `intentions` built from ./python by maturin
# (its Rust crate compiled into $REPO/target/python, apart from the workspace's target/release, so
# that this can run while `cargo test` holds that build directory), plus pytest, pettingzoo and
# numpy for its tests. PyPI only. Rerunning it rebuilds only what changed.
#
#   python/setup-venv.sh            # then: .venv-python/bin/python -m pytest python/tests
#
# PYTHON picks the interpreter the venv is made from (default python3; 3.10 or newer).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
VENV="$REPO/.venv-python"
PY="$VENV/bin/python"
PYTHON="${PYTHON:-python3}"

if [ ! -x "$PY" ]; then
    if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 10))' 2>/dev/null; then
        echo "setup-venv.sh: $PYTHON is not Python 3.10 or newer; set PYTHON=/path/to/python3.x" >&2
        exit 1
    fi
    "$PYTHON" -m venv "$VENV"
fi
if ! "$PY" -c 'import maturin, numpy, pettingzoo, pytest' 2>/dev/null; then
    "$PY" -m pip install --quiet --upgrade pip
    "$PY" -m pip install --quiet "maturin>=1.9.4,<2" numpy pettingzoo pytest
fi
# maturin's pip backend runs the `maturin` executable of the venv.
export PATH="$VENV/bin:$PATH"
export CARGO_TARGET_DIR="$REPO/target/python"
"$PY" -m pip install --quiet --no-build-isolation --no-deps --force-reinstall "$HERE"
"$PY" -c 'import intentions; print("setup-venv.sh: intentions installed in", __import__("sys").prefix)'
