"""The vectorised env: its worlds are the parallel env's, reset in world order from one stream, with
Gymnasium's auto-reset conventions."""

import numpy as np
import pytest

import intentions


def random_actions(rng, shape):
    return rng.random(shape, dtype=np.float32)


def test_each_world_plays_what_the_parallel_env_plays_from_the_same_stream():
    rng = np.random.default_rng(0)
    vec = intentions.VecEnv(4, seed=21, autoreset_mode="disabled")
    obs, _ = vec.reset(seed=21)
    actions = [random_actions(rng, (4, 3, 5)) for _ in range(25)]
    steps = [vec.step(a) for a in actions]
    single = intentions.parallel_env()
    for world in range(4):
        o, _ = single.reset(seed=21) if world == 0 else single.reset()
        assert np.array_equal(np.stack(list(o.values())), obs[world])
        for t, a in enumerate(actions):
            o, r, _, _, _ = single.step({f"agent_{i}": a[world, i] for i in range(3)})
            assert np.array_equal(np.stack(list(o.values())), steps[t][0][world])
            assert np.array_equal(np.array(list(r.values())), steps[t][1][world])


def test_next_step_autoreset_returns_the_first_observation_the_step_after_the_truncation():
    vec = intentions.VecEnv(3, seed=5, max_cycles=4)
    reference = intentions.VecEnv(3, seed=5, max_cycles=4, autoreset_mode="disabled")
    vec.reset(seed=5)
    a = np.full((3, 3, 5), 0.2, np.float32)
    for t in range(4):
        _, _, term, trunc, _ = vec.step(a)
        assert not term.any() and trunc.all() == (t == 3)
    obs, rewards, term, trunc, info = vec.step(a)
    assert not trunc.any() and not term.any()
    assert np.all(rewards == 0.0) and np.all(info["collisions"] == 0)
    reference.reset(seed=5)
    second, _ = reference.reset()
    assert np.array_equal(obs, second)
    assert vec.steps == [0, 0, 0]


def test_same_step_autoreset_puts_the_last_observation_in_final_obs():
    vec = intentions.VecEnv(2, seed=8, max_cycles=3, autoreset_mode="same_step")
    reference = intentions.VecEnv(2, seed=8, max_cycles=3, autoreset_mode="disabled")
    vec.reset(seed=8)
    reference.reset(seed=8)
    a = np.full((2, 3, 5), 0.7)
    for _ in range(3):
        obs, _, _, trunc, info = vec.step(a)
        last, *_ = reference.step(a)
    assert trunc.all() and info["_final_obs"].all()
    assert np.array_equal(info["final_obs"], last)
    second, _ = reference.reset()
    assert np.array_equal(obs, second)


def test_discrete_actions_are_their_one_hot_vectors():
    rng = np.random.default_rng(1)
    discrete = intentions.VecEnv(5, seed=2, continuous_actions=False)
    continuous = intentions.VecEnv(5, seed=2)
    discrete.reset(seed=2)
    continuous.reset(seed=2)
    for _ in range(10):
        k = rng.integers(0, 5, (5, 3))
        a = discrete.step(k)
        b = continuous.step(np.eye(5)[k])
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_float32_observations_are_the_float64_ones_rounded():
    wide = intentions.VecEnv(2, seed=4)
    narrow = intentions.VecEnv(2, seed=4, dtype=np.float32)
    a = np.full((2, 3, 5), 0.3)
    for _ in range(5):
        assert np.array_equal(wide.step(a)[0].astype(np.float32), narrow.step(a)[0])


def test_info_holds_the_benchmark_values_of_the_step():
    vec = intentions.VecEnv(1, seed=0)
    vec.set_state(0, [[0.0, 0.0], [0.29, 0.0], [0.9, 0.9]], [[0.0, 0.0], [1.0, 1.0], [0.92, 0.9]])
    _, rewards, _, _, info = vec.step(np.array([[[0, 1, 0, 0, 0], [0, 0, 1, 0, 0], [0, 0, 0, 0, 0]]]))
    world = vec.world()
    pos, landmarks = world["pos"][0], world["landmarks"][0]
    apart = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    assert info["collisions"][0].tolist() == (apart < 0.3).sum(1).tolist()
    assert info["collisions"][0].tolist()[:2] == [2, 2]
    near = np.linalg.norm(pos[:, None] - landmarks[None], axis=-1)
    assert info["cover"][0].tolist() == (near < 0.1).tolist()
    assert info["occupied"][0] == (near.min(0) < 0.1).sum() == 2
    assert info["min_dists"][0] == pytest.approx(near.min(0).sum(), abs=1e-12)
    assert rewards[0].tolist() == pytest.approx((-near.min(0).sum() - (apart < 0.3).sum(1)).tolist(), abs=1e-12)
