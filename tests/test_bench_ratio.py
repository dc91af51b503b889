"""The speed ratio's benchmark (issue 12): it reports what it measured, the ratio of the medians and each round's."""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/ is not part of the package
from benchmarks import bench_experiments  # noqa: E402


def test_the_ratio_is_that_of_the_medians_with_each_rounds_ratio_beside_it(monkeypatch, capsys):
    # CPU seconds each run takes, round by round (20 steps a run): RL-DT's 3rd round is disturbed.
    cost = {"RL-DT": [0.10, 0.12, 0.50], "Q-LEARNING": [0.02, 0.04, 0.02]}
    clock, calls = [0.0], []

    def fake_run_trial(agent, env_id, trial, n_episodes, env_kwargs):
        calls.append((agent.name, n_episodes, env_kwargs["ball_offset_mm"]))
        if n_episodes != 7:  # the warm-up run
            return pd.DataFrame({"steps": [1]})
        measured_before = sum(name == agent.name and episodes == 7 for name, episodes, _ in calls[:-1])
        clock[0] += cost[agent.name][measured_before]
        return pd.DataFrame({"steps": [12, 8]})

    monkeypatch.setattr(bench_experiments, "run_trial", fake_run_trial)
    monkeypatch.setattr(bench_experiments.time, "process_time", lambda: clock[0])
    figures = bench_experiments.step_ratio(repeats=3, n_episodes=7)

    # RL-DT's warm-up, then the rounds, RL-DT first in even rounds and Q-learning first in odd ones.
    assert [name for name, *_ in calls] == ["RL-DT", "RL-DT", "Q-LEARNING", "Q-LEARNING", "RL-DT", "RL-DT",
                                            "Q-LEARNING"]
    assert all(ball is None for *_, ball in calls)  # experiment 2's random ball
    assert figures["RL-DT"] == pytest.approx(0.12 / 20)
    assert figures["Q-LEARNING"] == pytest.approx(0.02 / 20)
    assert figures["ratio"] == pytest.approx(6.0)
    assert figures["round_ratios"] == pytest.approx([5.0, 3.0, 25.0])
    printed = capsys.readouterr().out
    for line, value in [("lowest", "3.000 x"), ("median", "5.000 x"), ("highest", "25.000 x"),
                        ("RL-DT / Q-LEARNING CPU per step", "6.000 x")]:
        assert any(line in row and value in row for row in printed.splitlines()), (line, printed)
