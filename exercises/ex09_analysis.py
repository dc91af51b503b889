# Generated from solutions/ex09_analysis.py by `python -m rldt_course.grading generate`:
# in the course repository regenerate it instead of editing it.  Students: this copy is yours;
# replace each `raise NotImplementedError(...)` with your code and grade it with
# `python -m pytest --impl=exercises`.  Hints, one at a time:
# `from rldt_course.grading import hint; hint("<module>.<function>")`.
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
    # TODO: your code here (replace the raise below).  Stuck? hint('ex09_analysis.mean_band') shows hint 1 of 1.
    raise NotImplementedError("mean_band() is not written yet: see its docstring, or hint('ex09_analysis.mean_band') shows hint 1 of 1")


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
    # TODO: your code here (replace the raise below).  Stuck? hint('ex09_analysis.reward_table') shows hint 1 of 1.
    raise NotImplementedError("reward_table() is not written yet: see its docstring, or hint('ex09_analysis.reward_table') shows hint 1 of 1")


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
    # TODO: your code here (replace the raise below).  Stuck? hint('ex09_analysis.cumulative_reward') shows hint 1 of 2.
    raise NotImplementedError("cumulative_reward() is not written yet: see its docstring, or hint('ex09_analysis.cumulative_reward') shows hint 1 of 2")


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
    # TODO: your code here (replace the raise below).  Stuck? hint('ex09_analysis.final_kick_position') shows hint 1 of 1.
    raise NotImplementedError("final_kick_position() is not written yet: see its docstring, or hint('ex09_analysis.final_kick_position') shows hint 1 of 1")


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
    # TODO: your code here (replace the raise below).  Stuck? hint('ex09_analysis.final_policy_counts') shows hint 1 of 1.
    raise NotImplementedError("final_policy_counts() is not written yet: see its docstring, or hint('ex09_analysis.final_policy_counts') shows hint 1 of 1")
