"""The trained agents of a run, in numpy."""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _intentions
from ._checks import positive_int, real_array, seed_of


@dataclass(frozen=True)
class Activations:
    """One forward pass: ``actions`` and ``logits`` ``(..., n, 5)``, ``h1`` and ``h2`` ``(..., n, H)``
    (post-ReLU), float32."""

    actions: np.ndarray
    logits: np.ndarray
    h1: np.ndarray
    h2: np.ndarray


class Agents:
    """The acting networks of one checkpoint, acting as ``intentions evaluate`` does.

    Network ``k`` of ``n_networks`` is trainer k of the run: agent i's for vanilla and shuffle, the
    one shared network, member k mod K of agent k // K for the ensemble, learner k of a population
    run. A *seating* names the network of every slot; the default is the evaluation's without draws
    (network i in slot i; 0 everywhere for shared; member 0 of each agent for the ensemble; learner
    i mod L for a population). :meth:`seatings` gives the evaluation's per-episode seatings.
    """

    def __init__(self, core: Any) -> None:
        self._core = core
        self.agents = [f"agent_{i}" for i in range(core.n_agents)]

    path = property(lambda self: str(self._core.path), doc="The checkpoint file.")
    scheme = property(lambda self: self._core.scheme, doc="vanilla, shuffle, shared, ensemble or population.")
    n_agents = property(lambda self: self._core.n_agents, doc="Agents (slots) n.")
    n_landmarks = property(lambda self: self._core.n_landmarks, doc="Landmarks m.")
    obs_dim = property(lambda self: self._core.obs_dim, doc="Length of one observation.")
    hidden = property(lambda self: self._core.hidden, doc="Width H of h1 and h2.")
    n_networks = property(lambda self: self._core.n_networks, doc="Acting networks.")
    ensemble_size = property(lambda self: self._core.ensemble_size, doc="Members K per agent (1 unless ensemble).")
    seed = property(lambda self: self._core.seed, doc="The run's seed, the default evaluation seed.")
    episode_len = property(lambda self: self._core.episode_len, doc="Steps per episode.")
    episodes_trained = property(lambda self: self._core.episodes_trained, doc="Training episodes done.")

    @property
    def config(self) -> dict:
        """The run configuration (config.toml's ``[run]`` table) as a dict."""
        return json.loads(self._core.config_json())

    @property
    def default_seating(self) -> list[int]:
        """The network of every slot when no seating is given."""
        return self._core.default_seating()

    def __repr__(self) -> str:
        return f"Agents({self.scheme}, {self.n_networks} networks, {self.path!r})"

    def seatings(self, seed: int | None = None) -> Iterator[list[int]]:
        """The per-episode seatings of ``intentions evaluate --seed seed`` (default: the run's seed):
        the ensemble's members drawn per episode, fixed seats for the other schemes."""
        return self._core.seatings(self.seed if seed is None else seed_of(seed))

    def act(self, obs: Any, seating: Any = None) -> Any:
        """Deterministic actions softmax(logits) for ``obs``: ``(n, d)`` or ``(..., n, d)`` → ``(..., n, 5)``
        float32, or a dict ``{agent_name: obs}`` → ``{agent_name: action}``."""
        if isinstance(obs, Mapping):
            stacked = self._stack(obs)
            actions = self._forward(stacked, seating, hidden=False)["actions"]
            return {a: actions[i] for i, a in enumerate(self.agents)}
        return self._forward(obs, seating, hidden=False)["actions"]

    def forward(self, obs: Any, seating: Any = None) -> Activations:
        """Actions, logits and the hidden layers h1, h2 for ``obs`` (shapes as :meth:`act`; a dict of
        observations is stacked in agent order)."""
        if isinstance(obs, Mapping):
            obs = self._stack(obs)
        out = self._forward(obs, seating, hidden=True)
        return Activations(out["actions"], out["logits"], out["h1"], out["h2"])

    def _stack(self, obs: Mapping) -> np.ndarray:
        unknown = [a for a in obs if a not in self.agents]
        if unknown:
            raise ValueError(f"unknown agent {unknown[0]!r}: the agents are {self.agents}")
        missing = [a for a in self.agents if a not in obs]
        if missing:
            raise ValueError(f"obs: no observation for {missing}")
        return np.stack([real_array(obs[a], f"obs[{a!r}]") for a in self.agents])

    def _forward(self, obs: Any, seating: Any, hidden: bool) -> dict:
        array = real_array(obs, "obs")
        if array.ndim < 2:
            raise ValueError(
                f"obs: expected shape (..., {self.n_agents}, {self.obs_dim}), got {array.shape}"
            )
        lead = array.shape[:-2]
        batch = np.ascontiguousarray(array.reshape((-1,) + array.shape[-2:]), dtype=np.float32)
        out = self._core.forward(batch, _seating(seating), hidden)
        return {k: v.reshape(lead + v.shape[1:]) for k, v in out.items()}

    def evaluate(self, episodes: int = 4000, seed: int | None = None) -> dict:
        """``intentions evaluate PATH --episodes episodes --seed seed --json`` (default seed: the
        run's): all_covered, collisions_per_episode, mean_min_dist, exactly_one, exactly_one_episodes."""
        seed = self.seed if seed is None else seed_of(seed)
        return json.loads(self._core.evaluate_json(positive_int(episodes, "episodes"), seed))

    def params(self, network: int) -> dict[str, np.ndarray]:
        """Network ``network``'s weights: ``W1`` (H, in), ``b1`` (H,), ``W2`` (H, H), ``b2``, ``W3`` (out, H),
        ``b3``, with ``h1 = relu(W1 @ obs + b1)`` and so on."""
        if isinstance(network, bool) or not isinstance(network, (int, np.integer)) or network < 0:
            raise ValueError(f"network: expected an index in 0..{self.n_networks}, got {network!r}")
        flat, (i, h, o) = self._core.params(int(network))
        out, at = {}, 0
        for layer, (rows, cols) in enumerate([(h, i), (h, h), (o, h)], start=1):
            out[f"W{layer}"] = flat[at : at + rows * cols].reshape(cols, rows).T.copy()
            at += rows * cols
            out[f"b{layer}"] = flat[at : at + rows].copy()
            at += rows
        return out


def _seating(seating: Any) -> list[int] | None:
    if seating is None:
        return None
    try:
        values = [int(k) for k in seating]
    except (TypeError, ValueError):
        raise ValueError(f"seating: expected one network index per agent, got {seating!r}") from None
    if any(k < 0 for k in values):
        raise ValueError(f"seating: network indices are non-negative, got {values}")
    return values


def load(path: str | os.PathLike) -> Agents:
    """The agents of a checkpoint file, or of the newest checkpoint of a run directory.

    A missing path is a ``FileNotFoundError``, a file that is not a readable checkpoint a
    ``ValueError``; both name the file.
    """
    return Agents(_intentions.Agents.load(os.fspath(path)))
