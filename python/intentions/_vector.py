"""Many worlds at once: numpy arrays in and out, one call per step for every world."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from . import _intentions
from ._checks import dtype_of, positive_int, real_array, seed_of

AUTORESET_MODES = ("next_step", "same_step", "disabled")


class VecEnv:
    """``num_envs`` paper-era simple_spread worlds stepped together.

    Arrays (E = ``num_envs``, n agents, m landmarks, d = ``obs_dim``):

    * ``reset()`` → ``(obs (E, n, d), info {})``
    * ``step(actions)`` with ``actions`` of shape ``(E, n, 5)`` (real numbers; the reference's
      action vector: no-op, +x, −x, +y, −y) or, with ``continuous_actions=False``, ``(E, n)``
      integers in 0..5 → ``(obs, rewards (E, n), terminations (E,), truncations (E,), info)``;
      ``info`` holds ``collisions`` (E, n), ``min_dists`` (E,), ``occupied`` (E,) and ``cover``
      (E, n, m) of the step (zeros for a world that was just reset).

    Auto-reset (Gymnasium's ``AutoresetMode``): ``"next_step"`` (the default, as Gymnasium ≥ 1.0):
    the step after a truncation resets that world, ignores its actions, and returns its first
    observation with reward 0; ``"same_step"``: the truncating step returns the next episode's first
    observation and the last one in ``info["final_obs"]`` (where ``info["_final_obs"]``);
    ``"disabled"``: worlds are only reset by ``reset()``.

    Seeding: every reset draws from one stream, in world order; ``reset(seed=s)`` restarts it. The
    k-th reset after ``reset(seed=s)`` is the start of the k-th episode of ``intentions evaluate
    --seed s``.
    """

    def __init__(
        self,
        num_envs: int,
        *,
        seed: int | None = None,
        N: int = 3,
        landmarks: int | None = None,
        max_cycles: int = 25,
        continuous_actions: bool = True,
        autoreset_mode: str = "next_step",
        dtype: Any = np.float64,
        observation: str = "code18",
        shared_reward: bool = False,
        self_collision: bool = True,
    ) -> None:
        if autoreset_mode not in AUTORESET_MODES:
            raise ValueError(f"autoreset_mode: expected one of {AUTORESET_MODES}, got {autoreset_mode!r}")
        self.dtype = dtype_of(dtype)
        self.continuous_actions = bool(continuous_actions)
        self.autoreset_mode = autoreset_mode
        n = positive_int(N, "N")
        m = n if landmarks is None else positive_int(landmarks, "landmarks")
        self._core = _intentions.VecEnv(
            positive_int(num_envs, "num_envs"),
            seed_of(seed),
            n_agents=n,
            n_landmarks=m,
            max_cycles=positive_int(max_cycles, "max_cycles"),
            autoreset=autoreset_mode,
            observation=observation,
            shared_reward=bool(shared_reward),
            self_collision=bool(self_collision),
            float32=self.dtype == np.float32,
        )
        self.agents = [f"agent_{i}" for i in range(n)]
        d = self._core.obs_dim
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (n, d), self.dtype)
        if self.continuous_actions:
            self.single_action_space: spaces.Space = spaces.Box(0.0, 1.0, (n, 5), np.float32)
        else:
            self.single_action_space = spaces.MultiDiscrete([5] * n)
        e = self._core.num_envs
        self.observation_space = spaces.Box(-np.inf, np.inf, (e, n, d), self.dtype)
        if self.continuous_actions:
            self.action_space: spaces.Space = spaces.Box(0.0, 1.0, (e, n, 5), np.float32)
        else:
            self.action_space = spaces.MultiDiscrete(np.full((e, n), 5))

    @property
    def num_envs(self) -> int:
        """Worlds E."""
        return self._core.num_envs

    @property
    def n_agents(self) -> int:
        """Agents per world."""
        return self._core.n_agents

    @property
    def n_landmarks(self) -> int:
        """Landmarks per world."""
        return self._core.n_landmarks

    @property
    def obs_dim(self) -> int:
        """Length of one agent's observation (18 for three agents)."""
        return self._core.obs_dim

    @property
    def max_cycles(self) -> int:
        """Steps after which an episode is truncated."""
        return self._core.max_cycles

    @property
    def steps(self) -> list[int]:
        """Steps taken in each world's current episode."""
        return self._core.steps

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Resets every world (from the stream of ``seed``, or from where the stream is)."""
        obs = self._core.reset(None if seed is None else seed_of(seed))
        return obs, {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """One step of every world; see the class documentation for the shapes."""
        return self._core.step(self._actions(actions))

    def _actions(self, actions: Any) -> np.ndarray:
        array = real_array(actions, "actions")
        if self.continuous_actions:
            if array.dtype not in (np.float32, np.float64):
                array = array.astype(np.float64)
            return np.ascontiguousarray(array)
        if array.dtype.kind not in "iu":
            raise ValueError(f"actions: discrete actions are integers in 0..5, got dtype {array.dtype}")
        return np.ascontiguousarray(array, dtype=np.int64)

    def set_state(self, env: int, agents: Any, landmarks: Any) -> None:
        """Places world ``env``'s agents (at rest) and landmarks, ``[[x, y], ...]`` each."""
        agents = real_array(agents, "agents").astype(np.float64)
        landmarks = real_array(landmarks, "landmarks").astype(np.float64)
        for what, a in (("agents", agents), ("landmarks", landmarks)):
            if a.ndim != 2 or a.shape[1] != 2:
                raise ValueError(f"{what}: expected a list of [x, y] points, got shape {a.shape}")
        self._core.set_state(int(env), agents.tolist(), landmarks.tolist())

    def observe(self) -> np.ndarray:
        """The current observations, ``(E, n, d)``."""
        return self._core.observe()

    def world(self) -> dict[str, np.ndarray]:
        """``pos`` and ``vel`` of the agents, ``(E, n, 2)``, and ``landmarks``, ``(E, m, 2)``."""
        return self._core.world()

    def close(self) -> None:
        """Nothing to release."""
