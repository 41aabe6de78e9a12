"""Trajectories of the parallel env equal `intentions replay` on every fixture scenario (1e-12) and
the original 2018 code's (the fixtures' expected files, 1e-9)."""

import json

import numpy as np
import pytest

import intentions
from conftest import FIXTURES, run_json

SCENARIOS = sorted(FIXTURES.glob("scenario_*.json"))


def play(scenario: dict, continuous: bool = True) -> dict:
    env = intentions.parallel_env(N=len(scenario["agents"]), landmarks=len(scenario["landmarks"]),
                                  max_cycles=len(scenario["actions"]))
    obs, _ = env.reset(seed=0, options={"agents": scenario["agents"], "landmarks": scenario["landmarks"]})
    trajectory = {"obs0": np.stack([obs[a] for a in env.possible_agents]), "steps": []}
    for joint in scenario["actions"]:
        obs, rewards, _, _, infos = env.step(dict(zip(env.agents, (np.array(a) for a in joint))))
        world = env.world()
        trajectory["steps"].append({
            "obs": np.stack([obs[a] for a in env.possible_agents]),
            "reward": np.array([rewards[a] for a in env.possible_agents]),
            "pos": world["pos"],
            "vel": world["vel"],
            "collisions": np.array([infos[a]["collisions"] for a in env.possible_agents]),
            "min_dists": infos["agent_0"]["min_dists"],
            "occupied": infos["agent_0"]["occupied"],
        })
    return trajectory


def largest_difference(ours: dict, theirs: dict) -> float:
    worst = float(np.max(np.abs(ours["obs0"] - np.array(theirs["obs0"]))))
    assert len(ours["steps"]) == len(theirs["steps"])
    for mine, other in zip(ours["steps"], theirs["steps"]):
        for key in ("obs", "reward", "pos", "vel", "min_dists"):
            worst = max(worst, float(np.max(np.abs(np.asarray(mine[key]) - np.array(other[key])))))
        assert list(mine["collisions"]) == other["collisions"]
        assert mine["occupied"] == other["occupied"]
    return worst


def test_there_are_fixture_scenarios():
    assert len(SCENARIOS) >= 10


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_a_scenario_plays_as_intentions_replay_and_as_the_2018_code(path):
    ours = play(json.loads(path.read_text()))
    replay = run_json("replay", str(path))
    assert largest_difference(ours, replay) <= 1e-12
    expected = json.loads((FIXTURES / path.name.replace("scenario", "expected")).read_text())
    assert largest_difference(ours, expected) <= 1e-9
