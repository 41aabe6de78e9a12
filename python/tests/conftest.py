"""Shared paths of the package's tests: the repository, its fixtures and committed runs, and the
`intentions` binary the Rust test runner built (INTENTIONS_BIN, else target/release/intentions)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FIXTURES = REPO / "tests" / "fixtures" / "mpe_paper"
RUNS = REPO / "results" / "paper" / "runs"
POPULATION_RUNS = REPO / "results" / "beyond" / "runs"


def intentions_bin() -> Path:
    path = Path(os.environ.get("INTENTIONS_BIN", REPO / "target" / "release" / "intentions"))
    if not path.is_file():
        pytest.fail(f"{path}: the intentions binary is not built (cargo build --release, or set INTENTIONS_BIN)")
    return path


def run_json(*args: str) -> dict:
    """Runs `intentions ARGS` and parses its stdout as JSON."""
    done = subprocess.run([str(intentions_bin()), *args], capture_output=True, text=True, cwd=REPO)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)
