"""The section VI analyses on hand-made results tables whose answers are known."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from rldt_course.analysis import (
    KickRewards,
    best_leg_positions,
    compare_pairs,
    cumulative_reward,
    final_performance,
    final_policies,
    final_policy_counts,
    kick_positions,
    learning_episodes,
    per_episode_significance,
    policy_values,
    scoring_by_ball_position,
    significance_windows,
    welch_test,
)
from rldt_course.experiments import results_frame


def table(algorithm, rewards, outcomes=None, legs=None, balls=None):
    """A results table from a trials x episodes array of rewards (and optional per-episode columns)."""
    rewards = np.asarray(rewards, dtype=float)
    rows = []
    for trial in range(rewards.shape[0]):
        for index in range(rewards.shape[1]):
            rows.append({
                "algorithm": algorithm, "trial": trial, "episode": index + 1, "reward": rewards[trial, index],
                "steps": 1, "outcome": "goal" if outcomes is None else outcomes[trial][index],
                "final_leg_mm": math.nan if legs is None else legs[trial][index],
                "ball_offset_mm": math.nan if balls is None else balls[trial][index],
            })
    return results_frame(rows)


# --- cumulative reward -----------------------------------------------------------------------------


def test_cumulative_reward_mean_and_95_percent_band():
    results = table("RL-DT", [[1, 1], [2, 2], [3, 3]])
    curve = cumulative_reward(results)
    assert curve["episode"].tolist() == [1, 2]
    assert curve["mean"].tolist() == [2.0, 4.0]
    # Episode 1: cumulative rewards 1, 2, 3; sd 1; half width t(0.975, 2) / sqrt(3) = 4.3027 / 1.7321.
    half = 4.302652729911275 / math.sqrt(3)
    assert curve["lower"].iloc[0] == pytest.approx(2.0 - half) and curve["upper"].iloc[0] == pytest.approx(2.0 + half)
    # Episode 2: 2, 4, 6; sd 2.
    assert curve["upper"].iloc[1] == pytest.approx(4.0 + 2 * half)
    assert (curve["n_trials"] == 3).all()


def test_one_trial_has_no_band_and_algorithms_keep_their_order():
    results = pd.concat([table("R-MAX", [[5, -1]]), table("RL-DT", [[0, 0]])])
    curve = cumulative_reward(results)
    assert list(dict.fromkeys(curve["algorithm"])) == ["R-MAX", "RL-DT"]
    rmax = curve[curve["algorithm"] == "R-MAX"]
    assert rmax["mean"].tolist() == [5.0, 4.0] and rmax["lower"].tolist() == rmax["upper"].tolist() == [5.0, 4.0]


def test_incomplete_trials_are_refused():
    results = table("RL-DT", [[1, 1], [2, 2]]).iloc[:-1]
    with pytest.raises(ValueError, match="do not have all"):
        cumulative_reward(results)


def test_bad_tables_are_clear_errors():
    with pytest.raises(TypeError, match="DataFrame"):
        cumulative_reward([1, 2, 3])
    with pytest.raises(ValueError, match="lack the columns"):
        cumulative_reward(pd.DataFrame({"algorithm": ["RL-DT"]}))
    with pytest.raises(ValueError, match="empty"):
        cumulative_reward(table("RL-DT", [[1]]).iloc[:0])


# --- significance ------------------------------------------------------------------------------------


def separated_pair(n_trials=12):
    """A ahead of B at p < .0005 exactly in episodes 4-6 (and again at 9); alike elsewhere."""
    rng = np.random.default_rng(0)
    noise = rng.normal(0, 1, size=(n_trials, 10))
    a = noise.copy()
    b = noise[::-1].copy()  # the same values in another order: identical means, no difference
    a[:, 3:6] += 10.0
    a[:, 8] += 10.0
    return pd.concat([table("RL-DT", a), table("R-MAX", b)])


def test_welch_test_agrees_with_scipy_and_handles_no_spread():
    a, b = np.array([1.0, 2.0, 4.0]), np.array([0.0, 0.5, 0.2, 0.1])
    t, p = welch_test(a, b)
    reference = stats.ttest_ind(a, b, equal_var=False)
    assert t == pytest.approx(reference.statistic) and p == pytest.approx(reference.pvalue)
    assert welch_test([20, 20], [20, 20]) == (0.0, 1.0)
    assert welch_test([20, 20], [-2, -2])[1] == 0.0


def test_per_episode_significance_finds_the_episodes_that_differ():
    significance = per_episode_significance(separated_pair())
    assert set(zip(significance["algorithm_a"], significance["algorithm_b"])) == {("RL-DT", "R-MAX")}
    assert significance.loc[significance["significant"], "episode"].tolist() == [4, 5, 6, 9]
    assert (significance["p"] >= 0).all() and (significance["p"] <= 1).all()


def test_significance_windows_and_where_a_pair_stops_differing():
    windows = significance_windows(per_episode_significance(separated_pair()))
    assert windows[["first", "last", "n_episodes", "better"]].values.tolist() == [[4, 6, 3, "RL-DT"], [9, 9, 1, "RL-DT"]]
    summary = compare_pairs(separated_pair()).iloc[0]
    assert (summary["window_first"], summary["window_last"], summary["window_better"]) == (4, 6, "RL-DT")
    assert summary["n_significant"] == 4 and summary["same_from"] == 10


def test_a_window_breaks_where_the_leader_changes():
    a = np.zeros((8, 4))
    b = np.zeros((8, 4))
    a[:, 0:2] = 10 + np.arange(8)[:, None] * 0.01
    b[:, 2:4] = 10 + np.arange(8)[:, None] * 0.01
    windows = significance_windows(per_episode_significance(pd.concat([table("A", a), table("B", b)])))
    assert windows[["first", "last", "better"]].values.tolist() == [[1, 2, "A"], [3, 4, "B"]]
    assert math.isnan(compare_pairs(pd.concat([table("A", a), table("B", b)]))["same_from"].iloc[0])


def test_every_pair_is_tested_and_unknown_pairs_are_refused():
    results = pd.concat([table("RL-DT", [[1], [2]]), table("R-MAX", [[1], [3]]), table("Q-LEARNING", [[0], [1]])])
    pairs = per_episode_significance(results)[["algorithm_a", "algorithm_b"]].drop_duplicates().values.tolist()
    assert pairs == [["RL-DT", "R-MAX"], ["RL-DT", "Q-LEARNING"], ["R-MAX", "Q-LEARNING"]]
    with pytest.raises(ValueError, match="no results for"):
        per_episode_significance(results, pairs=[("RL-DT", "SARSA")])


# --- final policies -----------------------------------------------------------------------------------


KICKS = pd.DataFrame({
    "leg_mm": [96.0, 100.0, 104.0, 108.0, 112.0, 116.0],
    "goal": [0.0, 0.1, 0.3, 0.75, 0.85, 0.2],
    "miss": [1.0, 0.9, 0.7, 0.25, 0.15, 0.7],
    "fall": [0.0, 0.0, 0.0, 0.0, 0.0, 0.1],
})


def test_policy_values_by_hand():
    values = policy_values(KICKS, start_leg_mm=100.0).set_index("leg_mm")
    # Kick at once from 100: 0.1 * 20 + 0.9 * -2.
    assert values.loc[100.0, "expected_reward"] == pytest.approx(0.2)
    # Shift out 3 times to 112: -3 + 0.85 * 20 + 0.15 * -2 = 13.7.
    assert values.loc[112.0, "expected_reward"] == pytest.approx(13.7)
    assert values.loc[112.0, "shifts"] == 3 and values.loc[96.0, "shifts"] == -1
    # Shift out 4 times to 116: -4 + 0.2 * 20 + 0.7 * -2 + 0.1 * -20 = -3.4.
    assert values.loc[116.0, "expected_reward"] == pytest.approx(-3.4)
    assert values.loc[108.0, "expected_reward"] == pytest.approx(-2 + 15 - 0.5)
    assert best_leg_positions(policy_values(KICKS, 100.0)) == [112.0, 108.0]
    assert best_leg_positions(policy_values(KICKS, 100.0), n_best=1) == [112.0]


def test_policies_tied_for_second_are_both_among_the_two_best():
    tied = pd.DataFrame({"leg_mm": [96.0, 100.0, 104.0], "goal": [1.0, 1.0, 1.0], "miss": [0.0] * 3, "fall": [0.0] * 3})
    values = policy_values(tied, start_leg_mm=100.0)
    assert values["leg_mm"].iloc[0] == 100.0  # kicking at once: 20, either shift: 19
    assert sorted(best_leg_positions(values)) == [96.0, 100.0, 104.0]


def test_policy_values_count_falls_while_moving():
    kicks = KICKS.assign(move_fall=[0.5, 0.0, 0.0, 0.0, 0.0, 1.0])
    values = policy_values(kicks, start_leg_mm=100.0).set_index("leg_mm")
    # Moving into 96 falls half the time: 0.5 * -20 + 0.5 * (-1 + kick from 96 = -2).
    assert values.loc[96.0, "expected_reward"] == pytest.approx(-10 + 0.5 * (-1 - 2))
    # Moving into 116 always falls: the three moves before it, then -20.
    assert values.loc[116.0, "expected_reward"] == pytest.approx(-3 - 20)
    rewards = KickRewards(goal=10.0)
    assert policy_values(KICKS, 100.0, rewards=rewards).set_index("leg_mm").loc[112.0, "expected_reward"] == pytest.approx(-3 + 8.5 - 0.3)


def test_policy_values_errors():
    with pytest.raises(ValueError, match="lacks the columns"):
        policy_values(KICKS.drop(columns="fall"), 100.0)
    with pytest.raises(ValueError, match="sum to 1"):
        policy_values(KICKS.assign(goal=0.5), 100.0)
    with pytest.raises(ValueError, match="not a leg position"):
        policy_values(KICKS, 101.0)


def test_final_policies_from_the_kicks_of_the_last_episodes():
    # Trial 0 ends kicking from 112, trial 1 from 108 (one exploratory kick from 96), trial 2 from 116,
    # trial 3 keeps falling.
    outcomes = [["miss"] * 6 + ["goal"] * 4, ["goal"] * 10, ["goal"] * 10, ["fall"] * 10]
    legs = [[100.0] * 6 + [112.0] * 4, [108.0] * 7 + [96.0] + [108.0] * 2, [116.0] * 10, [120.0] * 10]
    results = table("RL-DT", np.zeros((4, 10)), outcomes, legs)
    positions = kick_positions(results, last=4)
    assert positions["leg_mm"].tolist()[:3] == [112.0, 108.0, 116.0] and math.isnan(positions["leg_mm"].iloc[3])
    assert positions["share"].tolist() == [1.0, 0.75, 1.0, 0.0]
    policies = final_policies(results, best_legs=[112.0, 108.0], last=4)
    assert policies["best"].tolist() == [True, True, False, False]
    counts = final_policy_counts(policies)
    assert counts.values.tolist() == [["RL-DT", 2, 4]]
    with pytest.raises(ValueError, match="best_legs is empty"):
        final_policies(results, [])


def test_learning_episode_is_where_a_good_run_starts():
    good_from = [[0, 0, 1, 1, 1, 1, 1, 1], [0, 1, 0, 1, 1, 1, 0, 1], [0] * 8]
    results = table("RL-DT", good_from)
    episodes = learning_episodes(results, lambda rows: rows["reward"] > 0, window=4, share=0.75)
    assert episodes["episode"].tolist()[:2] == [3.0, 2.0] and math.isnan(episodes["episode"].iloc[2])


# --- Fig. 7 ---------------------------------------------------------------------------------------------


def test_scoring_by_ball_position_over_the_last_episodes():
    outcomes = [["miss", "goal", "goal", "miss"], ["goal", "goal", "miss", "goal"]]
    balls = [[1.0, 2.0, 5.0, 6.0], [0.5, 80.0, 81.0, 7.9]]
    results = table("Q-LEARNING", np.zeros((2, 4)), outcomes, balls=balls)
    scoring = scoring_by_ball_position(results, last=3, bin_mm=4.0)
    # Last 3 episodes: trial 0 -> (2, goal), (5, goal), (6, miss); trial 1 -> (80, goal), (81, miss), (7.9, goal).
    assert scoring[["ball_mm", "episodes", "goals"]].values.tolist() == [[0.0, 1, 1], [4.0, 3, 2], [80.0, 2, 1]]
    assert scoring["scoring_pct"].tolist() == pytest.approx([100.0, 200 / 3, 50.0])
    with pytest.raises(ValueError, match="no ball offsets"):
        scoring_by_ball_position(table("RL-DT", [[1.0]]))


def test_final_performance():
    outcomes = [["miss", "goal", "fall"], ["goal", "goal", "goal"]]
    results = table("RL-DT", [[-2, 20, -20], [20, 20, 20]], outcomes)
    summary = final_performance(results, last=2).iloc[0]
    assert summary["mean_reward"] == pytest.approx(10.0)  # (20 - 20 + 20 + 20) / 4
    assert summary["scoring_pct"] == pytest.approx(75.0) and summary["fall_pct"] == pytest.approx(25.0)
    assert summary["cumulative_reward"] == pytest.approx((-2 + 60) / 2)
