"""Exercise 9: cumulative reward and the final-policy analysis (section VI).

The experiments (``rldt_course.experiments.run_trials``) return a tidy table, one row per
algorithm x trial x episode, with the columns ``algorithm, trial, episode, reward, steps,
outcome, final_leg_mm, ball_offset_mm`` (``outcome`` is ``"goal"``, ``"miss"``, ``"fall"``, ...;
``final_leg_mm`` is where the foot was when the episode ended).  From it the paper draws:

- Figs. 5, 6 and 8: the cumulative reward per episode, averaged over the trials, with a 95 %
  confidence band of that mean (Student's t with n - 1 degrees of freedom: mean +- t * s / sqrt(n));
- the final-policy analysis: which policy each trial converged to.  "RL-DT converged to one of
  these two policies [kicking from 112 or 108 mm] in 28 of the 30 trials, Q-LEARNING in 18 of
  the 30 trials, and R-MAX in all 30 trials."  A trial's final policy is the leg position it
  kicks from most often in its last episodes.

The tests compare your functions with ``rldt_course.analysis`` on generated tables and on the
three agents learning a small penalty-kick table (``PenaltyKickTable-v0``).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

KICKED = ("goal", "miss")  # outcomes of an episode that ended with a kick


def mean_band(values: np.ndarray, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mean over axis 0 (the trials) and the ``confidence`` interval of that mean.

    Parameters
    ----------
    values : numpy.ndarray of shape (n_trials, n_episodes)
    confidence : float

    Returns
    -------
    mean, lower, upper : numpy.ndarray of shape (n_episodes,)
        lower / upper = mean -+ t * s / sqrt(n), with t = ``scipy.stats.t.ppf(0.5 + confidence / 2, n - 1)``
        and s the sample standard deviation (``ddof=1``).  With one trial, lower = upper = mean.
    """
    values = np.asarray(values, dtype=np.float64)
    ### HINT 1: Per column: the mean, and a Student-t interval on it (n - 1 degrees of freedom, the sample
    ### HINT 1: standard deviation).
    ### BEGIN SOLUTION
    n = values.shape[0]
    mean = values.mean(axis=0)
    if n < 2:
        return mean, mean.copy(), mean.copy()
    half_width = stats.t.ppf(0.5 + confidence / 2, n - 1) * values.std(axis=0, ddof=1) / np.sqrt(n)
    return mean, mean - half_width, mean + half_width
    ### END SOLUTION


def reward_table(results: pd.DataFrame, algorithm: str) -> np.ndarray:
    """One algorithm's reward per episode as an array of shape (n_trials, n_episodes).

    Rows are the trials in increasing order, columns the episodes in increasing order.

    Parameters
    ----------
    results : pandas.DataFrame
        The results table.
    algorithm : str

    Returns
    -------
    numpy.ndarray
    """
    ### HINT 1: Select the algorithm's rows, then arrange the rewards as one row per trial and one column per
    ### HINT 1: episode, both sorted.
    ### BEGIN SOLUTION
    rows = results[results["algorithm"] == algorithm]
    if rows.empty:
        raise ValueError(f"no results for {algorithm!r}")
    table = rows.pivot(index="trial", columns="episode", values="reward").sort_index().sort_index(axis=1)
    return table.to_numpy(dtype=np.float64)
    ### END SOLUTION


def cumulative_reward(results: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """Cumulative reward per episode: its mean over trials and the confidence band (Figs. 5, 6, 8).

    Parameters
    ----------
    results : pandas.DataFrame
    confidence : float

    Returns
    -------
    pandas.DataFrame
        Columns ``algorithm, episode, mean, lower, upper, n_trials``, one row per algorithm x
        episode; the algorithms in the order they first appear in ``results``, episodes ascending.
    """
    ### HINT 1: Per algorithm: cumulate each trial's rewards over the episodes, then band them with mean_band.
    ### HINT 2: Keep the algorithms in the order they first appear; one output row per (algorithm, episode).
    ### BEGIN SOLUTION
    frames = []
    for algorithm in dict.fromkeys(results["algorithm"]):
        cumulative = reward_table(results, algorithm).cumsum(axis=1)
        mean, lower, upper = mean_band(cumulative, confidence)
        episodes = np.sort(results.loc[results["algorithm"] == algorithm, "episode"].unique())
        frames.append(pd.DataFrame({
            "algorithm": algorithm, "episode": episodes, "mean": mean, "lower": lower, "upper": upper,
            "n_trials": cumulative.shape[0],
        }))
    return pd.concat(frames, ignore_index=True)
    ### END SOLUTION


def final_kick_position(trial_results: pd.DataFrame, last: int = 10) -> tuple[float, float]:
    """One trial's final policy: the leg position it kicks from most often in its last episodes.

    Parameters
    ----------
    trial_results : pandas.DataFrame
        The rows of one trial (any order).
    last : int
        How many of its final episodes to look at.

    Returns
    -------
    leg_mm : float
        The most frequent ``final_leg_mm`` (rounded to 6 decimals) among the last ``last``
        episodes that ended with a kick (outcome ``"goal"`` or ``"miss"``); the smaller position
        between equally frequent ones; NaN when none of them kicked.
    share : float
        The number of those last episodes that kicked from ``leg_mm``, divided by ``last``
        episodes looked at (``len`` of the tail; 0.0 when none kicked).
    """
    ### HINT 1: Take the trial's last episodes, keep those that ended in a kick, and find the most frequent
    ### HINT 1: final leg position and its share.
    ### BEGIN SOLUTION
    tail = trial_results.sort_values("episode").tail(last)
    kicks = tail.loc[tail["outcome"].isin(KICKED), "final_leg_mm"].round(6)
    if kicks.empty:
        return float("nan"), 0.0
    counts = kicks.value_counts()
    leg = float(min(counts.index[counts == counts.max()]))
    return leg, float((kicks == leg).sum() / len(tail))
    ### END SOLUTION


def final_policy_counts(results: pd.DataFrame, best_legs, last: int = 10) -> pd.DataFrame:
    """Per algorithm: how many trials converged to one of the best policies (the paper: 28, 18, 30 of 30).

    Parameters
    ----------
    results : pandas.DataFrame
    best_legs : sequence of float
        The leg positions of the best policies (the paper: 112 and 108 mm).
    last : int
        Episodes per trial that decide its final policy.

    Returns
    -------
    pandas.DataFrame
        Columns ``algorithm, best, trials``: the number of trials whose ``final_kick_position`` is
        (within ``np.isclose``) one of ``best_legs``, and the number of trials; algorithms in the
        order they first appear.
    """
    best_legs = np.asarray(list(best_legs), dtype=np.float64)
    ### HINT 1: Per algorithm and trial, final_kick_position; count the trials whose position is among the
    ### HINT 1: best legs.
    ### BEGIN SOLUTION
    rows = []
    for algorithm in dict.fromkeys(results["algorithm"]):
        mine = results[results["algorithm"] == algorithm]
        n_best, n_trials = 0, 0
        for _, trial_results in mine.groupby("trial"):
            leg, _ = final_kick_position(trial_results, last)
            n_trials += 1
            n_best += bool(np.isfinite(leg) and np.isclose(leg, best_legs).any())
        rows.append({"algorithm": algorithm, "best": n_best, "trials": n_trials})
    return pd.DataFrame(rows)
    ### END SOLUTION
