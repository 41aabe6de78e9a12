"""The environment passes PettingZoo's own API and seed tests, in both action modes."""

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import intentions


@pytest.mark.parametrize("continuous", [True, False])
def test_the_parallel_env_passes_pettingzoos_parallel_api_test(continuous):
    parallel_api_test(intentions.parallel_env(continuous_actions=continuous), num_cycles=1000)


@pytest.mark.parametrize("continuous", [True, False])
def test_the_parallel_env_passes_pettingzoos_parallel_seed_test(continuous):
    parallel_seed_test(lambda: intentions.parallel_env(continuous_actions=continuous))


def test_the_aec_wrapper_passes_pettingzoos_api_test():
    api_test(intentions.env(), num_cycles=100)


def test_an_episode_has_max_cycles_steps_then_every_agent_is_truncated():
    env = intentions.parallel_env(max_cycles=7)
    env.reset(seed=3)
    for t in range(7):
        assert env.agents == ["agent_0", "agent_1", "agent_2"]
        actions = {a: env.action_space(a).sample() for a in env.agents}
        _, _, terminations, truncations, _ = env.step(actions)
        assert not any(terminations.values())
        assert all(truncations.values()) == (t == 6)
    assert env.agents == []


def test_the_same_seed_gives_the_same_episodes_and_reset_without_seed_moves_on():
    a, b = intentions.parallel_env(), intentions.parallel_env()
    first, _ = a.reset(seed=11)
    again, _ = b.reset(seed=11)
    assert all(np.array_equal(first[k], again[k]) for k in first)
    second, _ = a.reset()
    assert not np.array_equal(first["agent_0"], second["agent_0"])
    other, _ = b.reset(seed=12)
    assert not np.array_equal(first["agent_0"], other["agent_0"])


def test_spaces_are_the_reference_action_vector_or_five_discrete_actions():
    env = intentions.parallel_env()
    assert env.observation_space("agent_0").shape == (18,)
    assert env.observation_space("agent_0").dtype == np.float64
    assert env.action_space("agent_2").shape == (5,)
    assert intentions.parallel_env(continuous_actions=False).action_space("agent_1").n == 5
    assert intentions.parallel_env(dtype=np.float32).observation_space("agent_0").dtype == np.float32
    assert intentions.parallel_env(observation="paper14").observation_space("agent_0").shape == (14,)
    assert intentions.parallel_env(N=4).possible_agents == [f"agent_{i}" for i in range(4)]
