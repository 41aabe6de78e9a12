"""Bad input is a Python exception with a message that names the problem, never a Rust panic."""

import shutil

import numpy as np
import pytest

import intentions
from conftest import RUNS


def test_wrong_action_shapes_and_dtypes_are_value_errors():
    vec = intentions.VecEnv(2, seed=0)
    with pytest.raises(ValueError, match=r"expected shape \(2, 3, 5\)"):
        vec.step(np.zeros((2, 3, 4)))
    with pytest.raises(ValueError, match="expected real numbers"):
        vec.step(np.zeros((2, 3, 5), dtype=complex))
    with pytest.raises(ValueError, match="expected real numbers"):
        vec.step([["a"] * 5] * 3)
    discrete = intentions.VecEnv(2, seed=0, continuous_actions=False)
    with pytest.raises(ValueError, match=r"discrete action 7 of env 1, agent 2"):
        discrete.step(np.array([[0, 0, 0], [0, 0, 7]]))
    with pytest.raises(ValueError, match="integers"):
        discrete.step(np.zeros((2, 3)))


def test_the_parallel_env_refuses_unknown_agents_missing_actions_and_bad_shapes():
    env = intentions.parallel_env()
    env.reset(seed=0)
    ok = {a: np.zeros(5, np.float32) for a in env.agents}
    with pytest.raises(ValueError, match="unknown agent 'agent_9'"):
        env.step({**ok, "agent_9": np.zeros(5)})
    with pytest.raises(ValueError, match=r"no action for \['agent_2'\]"):
        env.step({a: ok[a] for a in ["agent_0", "agent_1"]})
    with pytest.raises(ValueError, match="expected 5 numbers"):
        env.step({**ok, "agent_1": np.zeros(3)})
    with pytest.raises(ValueError, match="unknown agent"):
        env.observation_space("nobody")
    discrete = intentions.parallel_env(continuous_actions=False)
    discrete.reset(seed=0)
    with pytest.raises(ValueError, match="integer in 0..5"):
        discrete.step({"agent_0": 5, "agent_1": 0, "agent_2": 0})
    short = intentions.parallel_env(max_cycles=1)
    short.reset(seed=0)
    short.step(ok)
    with pytest.raises(ValueError, match="episode is over"):
        short.step(ok)


def test_bad_options_and_arguments_are_value_errors():
    with pytest.raises(ValueError, match="autoreset_mode"):
        intentions.VecEnv(1, autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="num_envs"):
        intentions.VecEnv(0)
    with pytest.raises(ValueError, match="dtype"):
        intentions.VecEnv(1, dtype=np.int32)
    with pytest.raises(ValueError, match="observation"):
        intentions.VecEnv(1, observation="pixels")
    with pytest.raises(ValueError, match="seed"):
        intentions.VecEnv(1, seed=-1)
    with pytest.raises(ValueError, match="both 'agents' and 'landmarks'"):
        intentions.parallel_env().reset(options={"agents": [[0, 0]] * 3})
    with pytest.raises(ValueError, match="agents: expected 6 values"):
        intentions.parallel_env().reset(options={"agents": [[0, 0]] * 2, "landmarks": [[0, 0]] * 3})


def test_agents_refuse_wrong_observations_seatings_and_agent_names():
    agents = intentions.load(RUNS / "vanilla-1")
    with pytest.raises(ValueError, match=r"expected shape \(\.\.\., 3, 18\)"):
        agents.act(np.zeros((3, 17)))
    with pytest.raises(ValueError, match="expected shape"):
        agents.act(np.zeros(18))
    with pytest.raises(ValueError, match="expected real numbers"):
        agents.act(np.full((3, 18), "x"))
    with pytest.raises(ValueError, match="network 3 does not exist"):
        agents.act(np.zeros((3, 18)), seating=[0, 1, 3])
    with pytest.raises(ValueError, match="one network per agent"):
        agents.act(np.zeros((3, 18)), seating=[0, 1])
    with pytest.raises(ValueError, match="unknown agent 'agent_7'"):
        agents.act({"agent_0": np.zeros(18), "agent_1": np.zeros(18), "agent_7": np.zeros(18)})
    with pytest.raises(ValueError, match="episodes"):
        agents.evaluate(0)
    with pytest.raises(ValueError, match="network"):
        agents.params(5)


def test_a_missing_checkpoint_or_run_directory_is_a_file_not_found_error_naming_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="no-such-run: no such checkpoint file or run directory"):
        intentions.load(tmp_path / "no-such-run")
    (tmp_path / "empty-run").mkdir()
    with pytest.raises(FileNotFoundError, match="empty-run: no checkpoint in"):
        intentions.load(tmp_path / "empty-run")


def test_a_corrupt_or_truncated_checkpoint_is_a_value_error_naming_the_file(tmp_path):
    real = next((RUNS / "vanilla-1" / "checkpoints").glob("ckpt-*.bin")).read_bytes()
    garbage = tmp_path / "garbage.bin"
    garbage.write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match=r"garbage\.bin: not an intentions checkpoint"):
        intentions.load(garbage)
    truncated = tmp_path / "truncated.bin"
    truncated.write_bytes(real[: len(real) // 2])
    with pytest.raises(ValueError, match=r"truncated\.bin: truncated"):
        intentions.load(truncated)
    flipped = bytearray(real)
    flipped[len(real) // 2] ^= 0xFF
    corrupt = tmp_path / "corrupt.bin"
    corrupt.write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match=r"corrupt\.bin: corrupt"):
        intentions.load(corrupt)
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    shutil.copy(garbage, run / "checkpoints" / "ckpt-000000010.bin")
    with pytest.raises(ValueError, match=r"ckpt-000000010\.bin: not an intentions checkpoint"):
        intentions.load(run)


def test_an_unreadable_checkpoint_is_an_os_error(tmp_path):
    directory_named_like_a_file = tmp_path / "run" / "checkpoints" / "ckpt-000000001.bin"
    directory_named_like_a_file.mkdir(parents=True)
    with pytest.raises(OSError, match="ckpt-000000001.bin"):
        intentions.load(tmp_path / "run")


def test_malformed_metric_files_are_value_errors_naming_the_file(tmp_path):
    bad = tmp_path / "metrics.csv"
    bad.write_text("episodes,steps\n1,2\n3\n")
    with pytest.raises(ValueError, match=r"metrics\.csv: line 3 has 1 cells"):
        intentions.read_csv(bad)
    (tmp_path / "eval-final.json").write_text("{")
    with pytest.raises(ValueError, match=r"eval-final\.json: not valid JSON"):
        intentions.load_metrics(tmp_path)
    with pytest.raises(FileNotFoundError):
        intentions.load_metrics(tmp_path / "absent")
