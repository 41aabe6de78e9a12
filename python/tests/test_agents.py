"""Trained agents from Python: episodes played with `act` in Python give exactly the numbers of
`intentions evaluate --json`, for every scheme; h1 and h2 are the networks' hidden layers."""

import numpy as np
import pytest

import intentions
from conftest import POPULATION_RUNS, RUNS, run_json

RUN_DIRS = [RUNS / "vanilla-1", RUNS / "shuffle-2", RUNS / "shared-1", RUNS / "ensemble-1",
            POPULATION_RUNS / "population-1"]
EPISODES, SEED = 21, 5


def evaluate_in_python(agents: intentions.Agents, episodes: int, seed: int, worlds: int) -> dict:
    """The evaluation of evaluator/src/evaluate.rs, played through VecEnv and `act`, its sums taken
    in episode order as the Rust tally takes them."""
    n, m, steps = agents.n_agents, agents.n_landmarks, agents.episode_len
    env = intentions.VecEnv(worlds, seed=seed, max_cycles=steps)
    seatings = agents.seatings(seed)
    played = []
    obs, _ = env.reset(seed=seed)
    while len(played) < episodes:
        lanes = min(worlds, episodes - len(played))
        seats = [next(seatings) for _ in range(lanes)] + [agents.default_seating] * (worlds - lanes)
        record = [{"collisions": [], "min_dists": []} for _ in range(lanes)]
        for _ in range(steps):
            actions = np.stack([agents.act(obs[w], seats[w]) for w in range(worlds)])
            obs, _, _, truncated, info = env.step(actions)
            for w in range(lanes):
                record[w]["collisions"].append(info["collisions"][w])
                record[w]["min_dists"].append(info["min_dists"][w])
        assert truncated.all()
        for w in range(lanes):
            record[w]["occupied"] = info["occupied"][w]
            record[w]["cover"] = info["cover"][w]
        played.extend(record)
        obs, *_ = env.step(actions)  # the next-step auto-reset starts the next episodes
    collisions = min_dist = 0.0
    covered = perfect = 0
    preference = np.zeros((n, m), np.int64)
    for episode in played:
        for hits, dist in zip(episode["collisions"], episode["min_dists"]):
            collisions += (float(sum(int(h) for h in hits)) - n) / 2.0
            min_dist += float(dist) / m
        everything = int(episode["occupied"]) == m
        covered += everything
        rows = episode["cover"]
        if everything and all(row.sum() == 1 for row in rows):
            perfect += 1
            for j, row in enumerate(rows):
                preference[j, int(np.argmax(row))] += 1
    e = float(episodes)
    return {
        "episodes": episodes,
        "all_covered": covered / e,
        "collisions_per_episode": collisions / e,
        "mean_min_dist": min_dist / (e * steps),
        "exactly_one": [[(c / perfect if perfect else 0.0) for c in row] for row in preference.tolist()],
        "exactly_one_episodes": perfect,
    }


@pytest.mark.parametrize("run", RUN_DIRS, ids=lambda p: p.name)
def test_episodes_played_in_python_give_exactly_intentions_evaluate_json(run):
    agents = intentions.load(run)
    expected = run_json("evaluate", str(run), "--episodes", str(EPISODES), "--seed", str(SEED), "--json")
    assert agents.evaluate(EPISODES, seed=SEED) == expected
    for worlds in (1, 8):
        assert evaluate_in_python(agents, EPISODES, SEED, worlds) == expected


def test_the_default_evaluation_seed_is_the_runs_seed():
    run = RUNS / "shared-1"
    agents = intentions.load(run)
    assert agents.evaluate(6) == run_json("evaluate", str(run), "--episodes", "6", "--json")


def test_runs_of_every_scheme_load_with_their_networks_and_seatings():
    expected = {"vanilla-1": (3, [0, 1, 2]), "shuffle-2": (3, [0, 1, 2]), "shared-1": (1, [0, 0, 0]),
                "ensemble-1": (9, [0, 3, 6]), "population-1": (1, [0, 0, 0])}
    for run in RUN_DIRS:
        agents = intentions.load(run)
        networks, seating = expected[run.name]
        assert (agents.n_networks, agents.default_seating) == (networks, seating), run.name
    ensemble = intentions.load(RUNS / "ensemble-1")
    drawn = [next(ensemble.seatings(3)) for _ in range(2)]
    assert drawn[0] == drawn[1]
    members = {tuple(s) for _, s in zip(range(50), ensemble.seatings(3))}
    assert len(members) > 1 and all(s[i] // 3 == i for s in members for i in range(3))


def test_h1_h2_and_the_actions_are_the_networks_forward_pass():
    agents = intentions.load(RUNS / "vanilla-1")
    env = intentions.VecEnv(6, seed=1)
    obs, _ = env.reset(seed=1)
    out = agents.forward(obs)
    assert out.h1.shape == (6, 3, 128) and out.actions.shape == (6, 3, 5)
    for i in range(3):
        p = agents.params(i)
        x = obs[:, i].astype(np.float32)
        h1 = np.maximum(x @ p["W1"].T + p["b1"], 0)
        h2 = np.maximum(h1 @ p["W2"].T + p["b2"], 0)
        logits = h2 @ p["W3"].T + p["b3"]
        assert np.allclose(out.h1[:, i], h1, atol=1e-5)
        assert np.allclose(out.h2[:, i], h2, atol=1e-5)
        assert np.allclose(out.logits[:, i], logits, atol=1e-4)
    softmax = np.exp(out.logits - out.logits.max(-1, keepdims=True))
    assert np.allclose(out.actions, softmax / softmax.sum(-1, keepdims=True), atol=1e-6)
    assert np.array_equal(agents.act(obs), out.actions)
    single = agents.act(obs[0])
    assert np.array_equal(single, out.actions[0])


def test_act_takes_and_returns_the_parallel_envs_dicts():
    agents = intentions.load(RUNS / "vanilla-1")
    env = intentions.parallel_env()
    obs, _ = env.reset(seed=4)
    actions = agents.act(obs)
    assert set(actions) == set(env.agents)
    stacked = agents.act(np.stack([obs[a] for a in env.agents]))
    assert all(np.array_equal(actions[a], stacked[i]) for i, a in enumerate(env.agents))
    env.step(actions)
