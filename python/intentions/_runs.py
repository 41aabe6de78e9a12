"""A run directory's metric files as numpy arrays and dicts."""

from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class RunMetrics:
    """The metric files of one run directory; a file the run does not have is None.

    ``metrics`` (metrics.csv, the learning curve), ``eval`` (eval.csv, the periodic evaluations) and
    ``readout`` (readout.csv, the readouts during training) map each column to a numpy array;
    ``final`` is eval-final.json as a dict.
    """

    metrics: dict[str, np.ndarray] | None
    eval: dict[str, np.ndarray] | None
    readout: dict[str, np.ndarray] | None
    final: dict | None


def _column(values: list[str]) -> np.ndarray:
    """Integers if every cell is one, else floats (empty cells NaN), else strings."""
    try:
        return np.array([int(v) for v in values], dtype=np.int64)
    except ValueError:
        pass
    try:
        return np.array([float(v) if v != "" else np.nan for v in values], dtype=np.float64)
    except ValueError:
        return np.array(values, dtype=str)


def read_csv(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """A CSV file with a header row, as ``{column: array}`` (see :func:`_column` for the dtypes).

    A missing file is a ``FileNotFoundError``; a row with the wrong number of cells a ``ValueError``
    naming the file and the line.
    """
    path = Path(path)
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: empty file, expected a header row")
    header, body = rows[0], rows[1:]
    for line, row in enumerate(body, start=2):
        if len(row) != len(header):
            raise ValueError(f"{path}: line {line} has {len(row)} cells, the header has {len(header)}")
    return {name: _column([row[j] for row in body]) for j, name in enumerate(header)}


def load_metrics(run_dir: str | os.PathLike) -> RunMetrics:
    """metrics.csv, eval.csv, readout.csv and eval-final.json of ``run_dir`` (those it has)."""
    root = Path(run_dir)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such run directory")

    def table(name: str) -> dict[str, np.ndarray] | None:
        file = root / name
        return read_csv(file) if file.is_file() else None

    final = root / "eval-final.json"
    final_dict = None
    if final.is_file():
        try:
            final_dict = json.loads(final.read_text())
        except json.JSONDecodeError as e:
            raise ValueError(f"{final}: not valid JSON ({e})") from None
    return RunMetrics(table("metrics.csv"), table("eval.csv"), table("readout.csv"), final_dict)
