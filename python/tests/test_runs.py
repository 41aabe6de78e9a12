"""A run's metric files load as numpy arrays and dicts."""

import json

import numpy as np

import intentions
from conftest import RUNS


def test_a_committed_runs_metrics_load_as_columns_and_its_final_evaluation_as_a_dict():
    run = RUNS / "vanilla-1"
    m = intentions.load_metrics(run)
    assert m.metrics["episodes"].dtype == np.int64 and m.metrics["episodes"][-1] == 100000
    assert np.isnan(m.metrics["critic_loss"][0]) and m.metrics["critic_loss"].dtype == np.float64
    assert m.eval["all_covered"].shape == m.eval["episodes"].shape
    assert set(np.unique(m.readout["feature"])) >= {"obs", "h1", "h2"}
    assert m.final == json.loads((run / "eval-final.json").read_text())
    first = (run / "metrics.csv").read_text().splitlines()[1].split(",")
    assert m.metrics["mean_agent_reward"][0] == float(first[3])


def test_a_run_without_some_files_gives_none_for_them(tmp_path):
    (tmp_path / "eval.csv").write_text("episodes,all_covered\n1000,0.5\n")
    m = intentions.load_metrics(tmp_path)
    assert m.metrics is None and m.readout is None and m.final is None
    assert m.eval["all_covered"].tolist() == [0.5]
