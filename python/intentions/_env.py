"""The PettingZoo ParallelEnv of the paper-era simple_spread."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from ._checks import dtype_of, real_array, seed_of
from ._vector import VecEnv


class SimpleSpreadParallelEnv(ParallelEnv):
    """simple_spread as the 2018 code computes it (reference §1), behind PettingZoo's parallel API.

    Agents ``agent_0 … agent_{N-1}``; every agent observes ``obs_dim`` values (18 for three agents:
    own velocity, own position, each landmark relative to it, each other agent relative to it, and
    the other agents' always-zero communication). Actions are the reference's 5-vector (no-op, +x,
    −x, +y, −y; force = 5·(a₁ − a₂, a₃ − a₄), used as given, never clipped) as a ``Box(0, 1, (5,))``,
    or with ``continuous_actions=False`` an index in ``Discrete(5)`` (the one-hot vector). An episode
    is truncated after ``max_cycles`` steps (25, as in training); nothing terminates.

    ``reset(seed=s)`` starts the reset stream of ``intentions evaluate --seed s``; ``reset()`` takes
    the next reset of the stream. ``reset(options={"agents": [[x, y], ...], "landmarks": [[x, y],
    ...]})`` starts from that state instead (agents at rest), as a fixture scenario does; other
    option keys are ignored.
    """

    metadata = {"name": "simple_spread_paper_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(
        self,
        N: int = 3,
        landmarks: int | None = None,
        max_cycles: int = 25,
        continuous_actions: bool = True,
        dtype: Any = np.float64,
        observation: str = "code18",
        shared_reward: bool = False,
        self_collision: bool = True,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode: this environment does not render (got {render_mode!r})")
        self.render_mode = None
        self.max_cycles = int(max_cycles)
        if self.max_cycles < 1:
            raise ValueError(f"max_cycles: expected a positive integer, got {max_cycles!r}")
        self.continuous_actions = bool(continuous_actions)
        self._worlds = VecEnv(
            1,
            N=N,
            landmarks=landmarks,
            max_cycles=self.max_cycles,
            autoreset_mode="disabled",
            dtype=dtype_of(dtype),
            observation=observation,
            shared_reward=shared_reward,
            self_collision=self_collision,
        )
        self._seeded = False
        self._steps = 0
        self._joint = np.zeros((1, self._worlds.n_agents, 5), np.float64)
        self.possible_agents = list(self._worlds.agents)
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        d, dt = self._worlds.obs_dim, self._worlds.dtype
        self.observation_spaces = {a: spaces.Box(-np.inf, np.inf, (d,), dt) for a in self.possible_agents}
        if self.continuous_actions:
            self.action_spaces = {a: spaces.Box(0.0, 1.0, (5,), np.float32) for a in self.possible_agents}
        else:
            self.action_spaces = {a: spaces.Discrete(5) for a in self.possible_agents}
        n, m = self._worlds.n_agents, self._worlds.n_landmarks
        self.state_space = spaces.Box(-np.inf, np.inf, (4 * n + 2 * m,), np.float64)

    def _agent(self, agent: Any) -> int:
        try:
            return self._index[agent]
        except (KeyError, TypeError):
            raise ValueError(f"unknown agent {agent!r}: the agents are {self.possible_agents}") from None

    def observation_space(self, agent: Any) -> spaces.Space:
        """The observation space of ``agent``: ``Box(-inf, inf, (obs_dim,))``."""
        return self.observation_spaces[self.possible_agents[self._agent(agent)]]

    def action_space(self, agent: Any) -> spaces.Space:
        """The action space of ``agent``: ``Box(0, 1, (5,))`` or ``Discrete(5)``."""
        return self.action_spaces[self.possible_agents[self._agent(agent)]]

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """A new episode: the next reset of the stream, a fresh stream for ``seed``, or ``options``' state."""
        if seed is not None or not self._seeded:
            obs, _ = self._worlds.reset(seed=seed_of(seed))
            self._seeded = True
        else:
            obs, _ = self._worlds.reset()
        if options and ("agents" in options or "landmarks" in options):
            if "agents" not in options or "landmarks" not in options:
                raise ValueError("options: a start state needs both 'agents' and 'landmarks'")
            self._worlds.set_state(0, options["agents"], options["landmarks"])
            obs = self._worlds.observe()
        self._steps = 0
        self.agents = list(self.possible_agents)
        return {a: obs[0, i] for i, a in enumerate(self.agents)}, {a: {} for a in self.agents}

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        """One step with one action per live agent."""
        if not self.agents:
            raise ValueError("step: the episode is over (every agent is truncated); call reset() first")
        if not isinstance(actions, dict):
            raise ValueError(f"actions: expected a dict from agent name to action, got {type(actions).__name__}")
        for agent in actions:
            if agent not in self._index or agent not in self.agents:
                raise ValueError(f"unknown agent {agent!r}: the live agents are {self.agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions: no action for {missing}")
        self._joint[:] = 0.0
        for agent, action in actions.items():
            self._joint[0, self._index[agent]] = self._action(agent, action)
        obs, rewards, _, _, info = self._worlds.step(self._joint)
        self._steps += 1
        truncated = self._steps >= self.max_cycles
        agents = self.agents
        out = (
            {a: obs[0, i] for i, a in enumerate(agents)},
            {a: float(rewards[0, i]) for i, a in enumerate(agents)},
            {a: False for a in agents},
            {a: truncated for a in agents},
            {
                a: {
                    "collisions": int(info["collisions"][0, i]),
                    "min_dists": float(info["min_dists"][0]),
                    "occupied": int(info["occupied"][0]),
                    "cover": info["cover"][0, i],
                }
                for i, a in enumerate(agents)
            },
        )
        if truncated:
            self.agents = []
        return out

    def _action(self, agent: str, action: Any) -> np.ndarray:
        if self.continuous_actions:
            a = real_array(action, f"actions[{agent!r}]")
            if a.shape != (5,):
                raise ValueError(f"actions[{agent!r}]: expected 5 numbers, got shape {a.shape}")
            return a.astype(np.float64)
        a = real_array(action, f"actions[{agent!r}]")
        if a.shape != () or a.dtype.kind not in "iu" or not 0 <= int(a) < 5:
            raise ValueError(f"actions[{agent!r}]: expected an integer in 0..5, got {action!r}")
        one_hot = np.zeros(5)
        one_hot[int(a)] = 1.0
        return one_hot

    def world(self) -> dict[str, np.ndarray]:
        """``pos`` and ``vel`` of the agents, ``(n, 2)``, and ``landmarks``, ``(m, 2)``."""
        return {k: v[0] for k, v in self._worlds.world().items()}

    def state(self) -> np.ndarray:
        """The global state: agent positions, agent velocities, landmark positions, flattened."""
        w = self.world()
        return np.concatenate([w["pos"].ravel(), w["vel"].ravel(), w["landmarks"].ravel()])

    def close(self) -> None:
        """Nothing to release."""


def parallel_env(**kwargs: Any) -> SimpleSpreadParallelEnv:
    """The paper-era simple_spread as a PettingZoo ParallelEnv (keywords of
    :class:`SimpleSpreadParallelEnv`: ``N``, ``landmarks``, ``max_cycles``, ``continuous_actions``,
    ``dtype``, ``observation``, ``shared_reward``, ``self_collision``)."""
    return SimpleSpreadParallelEnv(**kwargs)


def env(**kwargs: Any):
    """The same environment behind PettingZoo's AEC API (``parallel_to_aec``)."""
    return parallel_to_aec(parallel_env(**kwargs))
