"""Exercise 9 (cumulative reward, final-policy analysis), graded against rldt_course.analysis."""

import numpy as np
import pandas as pd
import pytest
from exercise_cases import graded, small_kick_table
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from rldt_course import analysis
from rldt_course.agents import QLearning, RLDT, RMax
from rldt_course.experiments import results_frame, run_comparison
from rldt_course.grading import Exercise

EXERCISE = Exercise(
    "ex09_analysis",
    may_import={"pandas": ["*"]},
    graded_reference=["rldt_course.analysis:mean_band", "rldt_course.analysis:cumulative_reward",
                      "rldt_course.analysis:kick_positions", "rldt_course.analysis:final_policies",
                      "rldt_course.analysis:final_policy_counts", "rldt_course.analysis:_per_trial"],
)

ALGORITHMS = ["RL-DT", "R-MAX", "Q-LEARNING"]


@st.composite
def results_tables(draw):
    """A results table: 1-3 algorithms x 1-5 trials x 1-15 episodes of kicks, moves and falls."""
    algorithms = draw(st.lists(st.sampled_from(ALGORITHMS), min_size=1, max_size=3, unique=True))
    n_trials, n_episodes = draw(st.integers(1, 5)), draw(st.integers(1, 15))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    rows = []
    for algorithm in algorithms:
        for trial in range(n_trials):
            favourite = rng.choice([160.0, 164.0, 168.0])
            for episode in range(1, n_episodes + 1):
                outcome = rng.choice(["goal", "miss", "fall", "truncated"], p=[0.5, 0.3, 0.1, 0.1])
                leg = favourite if rng.random() < 0.6 else rng.choice([152.0, 156.0, 160.0, 164.0, 168.0])
                rows.append({
                    "algorithm": algorithm, "trial": trial, "episode": episode, "steps": int(rng.integers(1, 8)),
                    "reward": float({"goal": 20, "miss": -2, "fall": -20, "truncated": -100}[outcome] - rng.integers(0, 6)),
                    "outcome": outcome, "final_leg_mm": leg + rng.choice([0.0, 1e-9]), "ball_offset_mm": 30.0,
                })
    frame = results_frame(rows)
    # Shuffled rows: the functions must not rely on the table's order.
    return frame.sample(frac=1.0, random_state=int(rng.integers(1000))).reset_index(drop=True) if draw(st.booleans()) else frame


@pytest.fixture(scope="module")
def kick_results():
    """The three agents learning a small kick table (best kicks: 168 mm, then 164 mm)."""
    return run_comparison([RLDT, RMax, QLearning], "rldt_course/PenaltyKickTable-v0", n_trials=3, n_episodes=30,
                          n_jobs=1, progress=False, env_kwargs={"table": small_kick_table()})


@pytest.mark.points(2)
@graded(40)
@given(values=arrays(np.float64, st.tuples(st.integers(1, 8), st.integers(1, 6)), elements=st.integers(-30, 30)),
       confidence=st.sampled_from([0.9, 0.95, 0.99]))
def test_mean_band_matches_the_reference(ex, values, confidence):
    for got, expected, name in zip(ex.mean_band(values, confidence), analysis.mean_band(values, confidence),
                                   ("mean", "lower", "upper")):
        np.testing.assert_allclose(got, expected, atol=1e-9, err_msg=name)


@pytest.mark.points(1)
@graded(30)
@given(results=results_tables())
def test_reward_table_is_trials_by_episodes(ex, results):
    for algorithm in dict.fromkeys(results["algorithm"]):
        rows = results[results["algorithm"] == algorithm].sort_values(["trial", "episode"])
        n_trials, n_episodes = rows["trial"].nunique(), rows["episode"].nunique()
        np.testing.assert_array_equal(np.asarray(ex.reward_table(results, algorithm)),
                                      rows["reward"].to_numpy().reshape(n_trials, n_episodes))


def assert_frames_match(got, expected, columns):
    assert set(columns) <= set(got.columns), f"expected the columns {list(columns)}, got {list(got.columns)}"
    got = got[list(columns)].reset_index(drop=True)
    expected = expected[list(columns)].reset_index(drop=True)
    assert len(got) == len(expected), f"{len(got)} rows, expected {len(expected)}"
    for column in columns:
        if pd.api.types.is_numeric_dtype(expected[column]):
            np.testing.assert_allclose(got[column].to_numpy(dtype=float), expected[column].to_numpy(dtype=float),
                                       atol=1e-9, err_msg=column)
        else:
            assert got[column].tolist() == expected[column].tolist(), column


@pytest.mark.points(2)
@graded(30)
@given(results=results_tables())
def test_cumulative_reward_matches_the_reference(ex, results):
    assert_frames_match(ex.cumulative_reward(results), analysis.cumulative_reward(results),
                        ["algorithm", "episode", "mean", "lower", "upper", "n_trials"])


@pytest.mark.points(2)
@graded(30)
@given(results=results_tables(), last=st.integers(1, 12))
def test_final_kick_position_matches_the_reference(ex, results, last):
    expected = analysis.kick_positions(results, last)
    for (algorithm, trial), trial_results in results.groupby(["algorithm", "trial"]):
        row = expected[(expected["algorithm"] == algorithm) & (expected["trial"] == trial)].iloc[0]
        leg, share = ex.final_kick_position(trial_results, last)
        if np.isnan(row["leg_mm"]):
            assert np.isnan(leg), f"{algorithm} trial {trial} never kicked in its last {last} episodes: expected NaN"
        else:
            assert leg == pytest.approx(row["leg_mm"]), f"{algorithm} trial {trial}"
        assert share == pytest.approx(row["share"])


@pytest.mark.points(2)
@graded(30)
@given(results=results_tables(), last=st.integers(1, 12), best=st.sampled_from([[168.0], [168.0, 164.0], [150.0]]))
def test_final_policy_counts_match_the_reference(ex, results, last, best):
    expected = analysis.final_policy_counts(analysis.final_policies(results, best, last))
    assert_frames_match(ex.final_policy_counts(results, best, last), expected, ["algorithm", "best", "trials"])


@pytest.mark.points(1)
def test_analysis_of_the_three_agents_learning_to_kick(ex, kick_results):
    assert_frames_match(ex.cumulative_reward(kick_results), analysis.cumulative_reward(kick_results),
                        ["algorithm", "episode", "mean", "lower", "upper", "n_trials"])
    best = [168.0, 164.0]
    expected = analysis.final_policy_counts(analysis.final_policies(kick_results, best, 10))
    assert_frames_match(ex.final_policy_counts(kick_results, best, 10), expected, ["algorithm", "best", "trials"])
