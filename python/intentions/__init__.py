"""The paper-era MPE simple_spread at Rust speed, and the trained agents of `intentions`, from Python.

* :func:`parallel_env` — a PettingZoo ``ParallelEnv`` of the 2018 simple_spread (openai/multiagent-
  particle-envs at 17fd2f7, the code the paper ran on), seeded through ``reset(seed=...)``.
* :class:`VecEnv` — many such worlds stepped in one call, numpy arrays in and out, with Gymnasium's
  auto-reset convention; the GIL is released while the worlds step.
* :func:`load` — the agents of a run directory or checkpoint: ``act(obs)``, the hidden layers h1 and
  h2, and ``evaluate()``, the numbers of ``intentions evaluate --json``.
* :func:`load_metrics` and :func:`read_csv` — a run's metrics.csv, eval.csv, readout.csv and
  eval-final.json as numpy arrays and dicts.

See docs/python.md.
"""

from ._agents import Activations, Agents, load
from ._env import SimpleSpreadParallelEnv, env, parallel_env
from ._runs import RunMetrics, load_metrics, read_csv
from ._vector import VecEnv

__all__ = [
    "Activations",
    "Agents",
    "RunMetrics",
    "SimpleSpreadParallelEnv",
    "VecEnv",
    "env",
    "load",
    "load_metrics",
    "parallel_env",
    "read_csv",
]
