"""The section VI pipeline's pieces: one experiment-1 task for every notebook, R-MAX's M in the run record,
the ±4 mm check's sources, and reasons that are computed from the numbers."""

import numpy as np
import pandas as pd
import pytest

from rldt_course import analysis
from rldt_course.agents import RMax
from rldt_course.envs.kick_table import load_kick_table
from rldt_course.experiments import run_trials
from rldt_course.section_vi import analyse, claims, config, render


def test_experiment_1_values_are_the_fixed_ball_tables_policies():
    table = load_kick_table(config.EXPERIMENT_1_TABLE)
    expected = analysis.policy_values(analysis.kick_outcomes(table, 30.0), float(table.foot_shifts_mm[table.start_index]))
    pd.testing.assert_frame_equal(analyse.experiment_1_values(), expected)
    pd.testing.assert_frame_equal(analyse.experiment_1_values(table), expected)


def test_a_run_folder_of_another_m_is_not_resumed(tmp_path):
    options = dict(n_trials=1, n_episodes=3, n_jobs=1, progress=False, out_dir=tmp_path,
                   env_kwargs={"table": config.EXPERIMENT_1_TABLE, "ball_offset_mm": 30.0})
    run_trials(config.AgentSetup(RMax, {"known_threshold": 1}), "rldt_course/PenaltyKickTable-v0", **options)
    with pytest.raises(ValueError, match="agent_kwargs"):
        run_trials(config.AgentSetup(RMax, {"known_threshold": 3}), "rldt_course/PenaltyKickTable-v0", **options)


def test_the_setup_builds_rmax_with_its_m():
    import gymnasium as gym

    env = gym.make("rldt_course/PenaltyKickTable-v0", table=config.EXPERIMENT_1_TABLE, ball_offset_mm=30.0)
    agent = config.agents(5)[1](env, seed=0)
    assert isinstance(agent, RMax) and agent.known_threshold == 5 and agent.rmax == env.unwrapped.max_reward


def test_ball_sensitivity_reads_the_first_table_that_covers_the_offsets_and_mixes_as_the_env_does():
    best = analysis.best_leg_positions(analyse.experiment_1_values(), 1)[0]
    rows = analyse.ball_sensitivity(best)
    covering = [name for name in (config.EXPERIMENT_1_TABLE, config.EXPERIMENT_2_TABLE)
                if load_kick_table(name).offsets_mm.min() <= 26 and load_kick_table(name).offsets_mm.max() >= 34][0]
    table = load_kick_table(covering)
    assert rows["ball_offset_mm"].tolist() == [26.0, 30.0, 34.0]
    for row in rows.itertuples():
        outcomes = analysis.kick_outcomes(table, row.ball_offset_mm)
        assert row.goals_pct == pytest.approx(100 * outcomes.loc[np.isclose(outcomes["leg_mm"], best), "goal"].iloc[0])
        weights = [float(part.split(" x ")[1]) for part in row.mixes.split(" + ")]
        assert sum(weights) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="none of the tables"):
        analyse.ball_sensitivity(best, shift_mm=400.0)


def test_reasons_follow_the_numbers_not_the_prose():
    """Change the task's numbers and the reason's words change with them."""
    task = analyse.task_numbers(config.EXPERIMENT_1_TABLE, config.EXPERIMENT_2_TABLE)
    numbers = {"episodes": 100, "pairs": {}, "summaries": {
        "RL-DT": {"mean": 1.0, "n_trials": 30, "best": 20, "learned_median": 3.0, "found_best_mean": 1700.0,
                  "found_best_range": [1600.0, 1750.0], "where": {f"{task['values'][0]['leg_mm']:g}": 20}},
        "R-MAX": {"mean": 0.5, "n_trials": 30, "best": 30, "learned_median": 40.0, "total_range": [1.0, 2.0]}}}
    reasons = claims.experiment_1_reasons(task, numbers)
    text = " ".join(render.REASONS["window"](reasons["window"]))
    n = sum(row["scoring_rate"] >= 0.75 - 1e-9 for row in task["values"])
    assert f"{n} positions score at least 75 %" in text
    changed = dict(task, values=[dict(row, scoring_rate=0.0) for row in task["values"]])
    assert "0 positions score at least 75 %" in " ".join(render.REASONS["window"](claims.experiment_1_reasons(changed, numbers)["window"]))
    assert render.REASONS["settled"](reasons["settled"])[-1].startswith("The 20 RL-DT trials that found one of the two best")
