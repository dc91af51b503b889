"""The analyses of section VI, on the results table of :mod:`rldt_course.experiments`.

Every function takes the tidy table (one row per algorithm x trial x episode) and returns a
small DataFrame, so a notebook can print it, plot it or test it:

- :func:`cumulative_reward`: cumulative reward per episode, mean and 95 % band over trials
  (Figs. 5, 6 and 8);
- :func:`per_episode_significance` and :func:`significance_windows`: Welch's t-test of the
  reward per episode between each pair of algorithms, and the windows of episodes where a pair
  differs at p < .0005 (the paper: RL-DT ahead "from episode 5 to episode 34");
- :func:`policy_values`, :func:`best_leg_positions`, :func:`final_policies`: which policy each
  trial converged to, and whether it is one of the two best (the paper: 28, 18 and 30 of 30);
- :func:`scoring_by_ball_position`: scoring percentage per ball position over the last 200
  episodes (Fig. 7).
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from rldt_course.experiments import COLUMNS

# Section VI: "significantly (p < .0005) more reward per episode".
PAPER_ALPHA = 0.0005
# Outcomes of an episode that ended with a kick (not a fall or a time limit).
KICKED = ("goal", "miss")


def _check_results(results: pd.DataFrame, needed: Iterable[str] = COLUMNS) -> None:
    if not isinstance(results, pd.DataFrame):
        raise TypeError(f"results must be the pandas DataFrame run_trials returns, got {type(results).__name__}")
    missing = [c for c in needed if c not in results.columns]
    if missing:
        raise ValueError(f"results lack the columns {missing}; pass the table run_trials or load_results returns")
    if results.empty:
        raise ValueError("results is empty: run some trials first")


def algorithms_in(results: pd.DataFrame) -> list[str]:
    """The algorithms of a results table, in the order they first appear."""
    return list(dict.fromkeys(results["algorithm"]))


# --- Figs. 5, 6, 8: cumulative reward --------------------------------------------------------------


def mean_band(values: np.ndarray, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over axis 0 and the ``confidence`` interval of that mean (Student's t, n - 1 degrees of freedom).

    With one trial the band collapses onto the mean.
    """
    values = np.asarray(values, dtype=float)
    n = values.shape[0]
    mean = values.mean(axis=0)
    if n < 2:
        return mean, mean.copy(), mean.copy()
    half = stats.t.ppf(0.5 + confidence / 2, n - 1) * values.std(axis=0, ddof=1) / np.sqrt(n)
    return mean, mean - half, mean + half


def cumulative_reward(results: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """Cumulative reward per episode: its mean over trials and the ``confidence`` band of that mean.

    Returns
    -------
    pandas.DataFrame
        Columns ``algorithm, episode, mean, lower, upper, n_trials``; one row per algorithm x episode.
    """
    _check_results(results, ("algorithm", "trial", "episode", "reward"))
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence={confidence} must be in (0, 1), e.g. 0.95")
    frames = []
    for algorithm in algorithms_in(results):
        table = _per_trial(results, algorithm, "reward")  # trials x episodes
        cumulative = table.to_numpy().cumsum(axis=1)
        mean, lower, upper = mean_band(cumulative, confidence)
        frames.append(pd.DataFrame({
            "algorithm": algorithm, "episode": table.columns.to_numpy(), "mean": mean, "lower": lower,
            "upper": upper, "n_trials": len(table),
        }))
    return pd.concat(frames, ignore_index=True)


def _per_trial(results: pd.DataFrame, algorithm: str, column: str) -> pd.DataFrame:
    """One algorithm's ``column`` as a trials x episodes table (every trial must have every episode)."""
    rows = results[results["algorithm"] == algorithm]
    table = rows.pivot(index="trial", columns="episode", values=column).sort_index(axis=1)
    if table.isna().any().any():
        short = table.index[table.isna().any(axis=1)].tolist()
        raise ValueError(
            f"{algorithm}: trials {short} do not have all {table.shape[1]} episodes; "
            "analyse complete trials (rerun run_trials with the same out_dir to finish them)"
        )
    return table


# --- significance (section VI) --------------------------------------------------------------------


def welch_test(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Welch's t-test of two samples: (t, two-sided p).

    Where both samples have no spread, scipy's t is undefined; then two equal means are not
    different (p = 1) and two different ones are as different as can be (p = 0).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.var() == 0.0 and b.var() == 0.0:
        if a.mean() == b.mean():
            return 0.0, 1.0
        return float(np.sign(a.mean() - b.mean()) * np.inf), 0.0
    with warnings.catch_warnings():
        # Nearly constant samples (every trial scored) make scipy warn about precision; the p-value stands.
        warnings.simplefilter("ignore", RuntimeWarning)
        result = stats.ttest_ind(a, b, equal_var=False)
    return float(result.statistic), float(result.pvalue)


def per_episode_significance(results: pd.DataFrame, alpha: float = PAPER_ALPHA,
                             pairs: Iterable[tuple[str, str]] | None = None) -> pd.DataFrame:
    """Welch's t-test of the reward per episode between two algorithms, at every episode.

    Parameters
    ----------
    results : pandas.DataFrame
        The results table.
    alpha : float
        Significance level (the paper: .0005).
    pairs : iterable of (str, str), optional
        Which pairs to test (default: every pair, in the order the algorithms appear).

    Returns
    -------
    pandas.DataFrame
        Columns ``algorithm_a, algorithm_b, episode, mean_a, mean_b, t, p, significant``.
    """
    _check_results(results, ("algorithm", "trial", "episode", "reward"))
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha={alpha} must be in (0, 1), e.g. 0.0005")
    names = algorithms_in(results)
    pairs = list(itertools.combinations(names, 2) if pairs is None else pairs)
    for pair in pairs:
        unknown = [name for name in pair if name not in names]
        if unknown:
            raise ValueError(f"no results for {unknown}; the table holds {names}")
    frames = []
    for first, second in pairs:
        table_a, table_b = _per_trial(results, first, "reward"), _per_trial(results, second, "reward")
        episodes = table_a.columns.intersection(table_b.columns)
        tests = [welch_test(table_a[e].to_numpy(), table_b[e].to_numpy()) for e in episodes]
        t_values = np.array([t for t, _ in tests])
        p_values = np.array([p for _, p in tests])
        frames.append(pd.DataFrame({
            "algorithm_a": first, "algorithm_b": second, "episode": episodes.to_numpy(),
            "mean_a": table_a[episodes].mean().to_numpy(), "mean_b": table_b[episodes].mean().to_numpy(),
            "t": t_values, "p": p_values, "significant": p_values < alpha,
        }))
    return pd.concat(frames, ignore_index=True)


def significance_windows(significance: pd.DataFrame) -> pd.DataFrame:
    """The runs of consecutive episodes where a pair differs significantly.

    Parameters
    ----------
    significance : pandas.DataFrame
        What :func:`per_episode_significance` returns.

    Returns
    -------
    pandas.DataFrame
        Columns ``algorithm_a, algorithm_b, first, last, n_episodes, better``: one row per maximal
        run of consecutive significant episodes in which the same algorithm (``better``) has the
        higher mean reward.
    """
    rows = []
    for (first_name, second_name), group in significance.groupby(["algorithm_a", "algorithm_b"], sort=False):
        group = group.sort_values("episode")
        current = None
        for episode, significant, mean_a, mean_b in zip(group["episode"], group["significant"],
                                                        group["mean_a"], group["mean_b"]):
            better = first_name if mean_a > mean_b else second_name
            if significant and current is not None and current["better"] == better and episode == current["last"] + 1:
                current["last"] = episode
                continue
            if current is not None:
                rows.append(current)
                current = None
            if significant:
                current = {"algorithm_a": first_name, "algorithm_b": second_name, "first": int(episode),
                           "last": int(episode), "better": better}
        if current is not None:
            rows.append(current)
    frame = pd.DataFrame(rows, columns=["algorithm_a", "algorithm_b", "first", "last", "better"])
    frame["n_episodes"] = frame["last"] - frame["first"] + 1
    return frame[["algorithm_a", "algorithm_b", "first", "last", "n_episodes", "better"]]


def compare_pairs(results: pd.DataFrame, alpha: float = PAPER_ALPHA) -> pd.DataFrame:
    """One line per pair of algorithms: where they differ, and from which episode on they no longer do.

    Returns
    -------
    pandas.DataFrame
        Columns ``algorithm_a, algorithm_b, n_significant`` (episodes that differ),
        ``window_first, window_last, window_better`` (the longest run of consecutive significant
        episodes and who is ahead in it; NaN / None if there is none) and ``same_from`` (the first
        episode after which no episode differs; NaN if the last episode still differs, 1 if none does).
    """
    significance = per_episode_significance(results, alpha)
    windows = significance_windows(significance)
    rows = []
    for (first_name, second_name), group in significance.groupby(["algorithm_a", "algorithm_b"], sort=False):
        pair_windows = windows[(windows["algorithm_a"] == first_name) & (windows["algorithm_b"] == second_name)]
        significant_episodes = group.loc[group["significant"], "episode"]
        row = {"algorithm_a": first_name, "algorithm_b": second_name, "n_significant": int(len(significant_episodes)),
               "window_first": np.nan, "window_last": np.nan, "window_better": None, "same_from": 1.0}
        if len(pair_windows):
            longest = pair_windows.sort_values(["n_episodes", "first"], ascending=[False, True]).iloc[0]
            row.update(window_first=float(longest["first"]), window_last=float(longest["last"]),
                       window_better=longest["better"])
        if len(significant_episodes):
            last = int(significant_episodes.max())
            row["same_from"] = float(last + 1) if last < group["episode"].max() else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


# --- final policies (section VI) ------------------------------------------------------------------


@dataclass(frozen=True)
class KickRewards:
    """The penalty kick's rewards (section V): -1 a MOVE, -20 a fall, +20 a goal, -2 a kick that misses."""

    move: float = -1.0
    fall: float = -20.0
    goal: float = 20.0
    miss: float = -2.0


def kick_values(kick_outcomes: pd.DataFrame, rewards: KickRewards = KickRewards()) -> pd.Series:
    """The expected reward of one KICK from each leg position: goal, miss and fall weighted by their rewards.

    ``kick_outcomes`` is :func:`kick_outcomes`'s table; the result is indexed by ``leg_mm``.
    """
    value = kick_outcomes["goal"] * rewards.goal + kick_outcomes["miss"] * rewards.miss + kick_outcomes["fall"] * rewards.fall
    return pd.Series(value.to_numpy(dtype=float), index=kick_outcomes["leg_mm"].to_numpy(dtype=float), name="kick_value")


def policy_values(kick_outcomes: pd.DataFrame, start_leg_mm: float,
                  rewards: KickRewards = KickRewards()) -> pd.DataFrame:
    """Expected reward per episode of each policy "shift the leg k times, then kick".

    Parameters
    ----------
    kick_outcomes : pandas.DataFrame
        For the episode's ball position, one row per leg position, neighbouring positions one
        MOVE (4 mm) apart: ``leg_mm`` and the probabilities ``goal``, ``miss``, ``fall`` of a kick
        from there (they sum to 1); optionally ``move_fall``, the probability that the MOVE *into*
        that position tips the robot over.  Moving beyond the first or last row is not considered.
    start_leg_mm : float
        The leg position every episode starts from (one of the rows).
    rewards : KickRewards
        The rewards of the task.

    Returns
    -------
    pandas.DataFrame
        Columns ``leg_mm, shifts, scoring_rate, expected_reward``, best first (between equal
        values, fewer moves first).  ``shifts`` is positive for MOVE-OUT, negative for MOVE-IN.
    """
    needed = ("leg_mm", "goal", "miss", "fall")
    missing = [c for c in needed if c not in kick_outcomes.columns]
    if missing:
        raise ValueError(f"kick_outcomes lacks the columns {missing}: it needs {list(needed)} (and optionally move_fall)")
    table = kick_outcomes.sort_values("leg_mm").reset_index(drop=True)
    totals = table[["goal", "miss", "fall"]].sum(axis=1)
    if not np.allclose(totals, 1.0, atol=1e-6):
        raise ValueError(
            f"the outcome probabilities goal + miss + fall must sum to 1 at every leg position; got {totals.tolist()}"
        )
    legs = table["leg_mm"].to_numpy(dtype=float)
    move_fall = table["move_fall"].to_numpy(dtype=float) if "move_fall" in table.columns else np.zeros(len(table))
    starts = np.flatnonzero(np.isclose(legs, start_leg_mm))
    if starts.size == 0:
        raise ValueError(f"start_leg_mm={start_leg_mm} is not a leg position of the table ({legs.tolist()})")
    start = int(starts[0])
    kick_value = kick_values(table, rewards).to_numpy()
    rows = []
    for direction in (+1, -1):
        survive, moving_reward = 1.0, 0.0  # P(no fall on the way), expected reward of the moves so far
        index = start
        while 0 <= index < len(table):
            if direction == +1 or index != start:  # kicking at once is listed once
                rows.append({"leg_mm": float(legs[index]), "shifts": index - start,
                             "scoring_rate": float(table["goal"].iloc[index]),
                             "expected_reward": float(moving_reward + survive * kick_value[index])})
            index += direction
            if 0 <= index < len(table):
                fall = move_fall[index]
                moving_reward += survive * (fall * rewards.fall + (1.0 - fall) * rewards.move)
                survive *= 1.0 - fall
    frame = pd.DataFrame(rows)
    order = np.lexsort((np.abs(frame["shifts"].to_numpy()), -frame["expected_reward"].to_numpy()))
    return frame.iloc[order].reset_index(drop=True)


def kick_outcomes(table, ball_offset_mm: float) -> pd.DataFrame:
    """The kick table's outcome frequencies at one ball offset, as :func:`policy_values` reads them.

    This is what ``PenaltyKickTable-v0`` samples: an offset between two calibrated offsets uses
    one of them per episode, with probability proportional to closeness, so its frequencies are
    the two rows mixed with those weights; a cell never kicked from pools the two nearest
    calibrated offsets that were; falls on arriving at a leg position are pooled over offsets
    (the ball does not change how the robot stands), and a position never arrived at upright is
    a fall.

    Parameters
    ----------
    table : rldt_course.envs.kick_table.KickTable
        The physics-calibrated kick table (``env.unwrapped.table`` of ``PenaltyKickTable-v0``).
    ball_offset_mm : float
        A ball offset within the table's calibrated range.

    Returns
    -------
    pandas.DataFrame
        Columns ``leg_mm, goal, miss, fall, move_fall``, one row per leg position.
    """
    offsets = np.asarray(table.offsets_mm, dtype=float)
    offset = float(ball_offset_mm)
    if not offsets[0] - 1e-9 <= offset <= offsets[-1] + 1e-9:
        raise ValueError(
            f"ball offset {offset} mm is outside the kick table's calibrated range {offsets[0]:g}..{offsets[-1]:g} mm"
        )
    exact = np.flatnonzero(np.isclose(offsets, offset, atol=1e-6))
    if exact.size:
        weights = {int(exact[0]): 1.0}
    else:
        upper = int(np.searchsorted(offsets, offset))
        share = (offset - offsets[upper - 1]) / (offsets[upper] - offsets[upper - 1])
        weights = {upper - 1: 1.0 - share, upper: share}
    n_legs = len(table.foot_shifts_mm)
    goal, fall = np.zeros(n_legs), np.zeros(n_legs)
    for row, weight in weights.items():
        for leg in range(n_legs):
            rows = [row]
            if table.kicks[row, leg] == 0:
                kicked = np.flatnonzero(table.kicks[:, leg] > 0)
                rows = kicked[np.argsort(np.abs(kicked - row), kind="stable")[:2]].tolist()
            kicks = float(table.kicks[rows, leg].sum())
            goal[leg] += weight * (table.goals[rows, leg].sum() / kicks if kicks else 0.0)
            fall[leg] += weight * (table.kick_falls[rows, leg].sum() / kicks if kicks else 1.0)
    arrivals, move_falls = table.arrivals.sum(axis=0), table.move_falls.sum(axis=0)
    move_fall = np.where(arrivals > 0, move_falls / np.maximum(arrivals, 1), 1.0)
    move_fall[table.start_index] = 0.0
    return pd.DataFrame({"leg_mm": table.foot_shifts_mm.astype(float), "goal": goal, "miss": 1.0 - goal - fall,
                         "fall": fall, "move_fall": move_fall})


def best_leg_positions(values: pd.DataFrame, n_best: int = 2) -> list[float]:
    """The leg positions of the ``n_best`` policies with the highest expected reward (the paper: 112 and 108 mm).

    Policies tied with the ``n_best``-th are included (two positions equally good for second place
    are both "one of the two best"), best first.
    """
    if n_best < 1:
        raise ValueError(f"n_best={n_best} must be at least 1")
    ordered = values.sort_values("expected_reward", ascending=False, kind="stable")
    threshold = ordered["expected_reward"].iloc[min(n_best, len(ordered)) - 1]
    return ordered.loc[ordered["expected_reward"] >= threshold - 1e-9, "leg_mm"].astype(float).tolist()


def kick_positions(results: pd.DataFrame, last: int = 10) -> pd.DataFrame:
    """The leg position each trial kicks from in its last ``last`` episodes (its final policy, for a fixed ball).

    Returns
    -------
    pandas.DataFrame
        Columns ``algorithm, trial, leg_mm`` (the most frequent kicking position; NaN if the trial
        never kicked in those episodes), ``share`` (the fraction of the last episodes that kicked
        from there) and ``mean_reward`` (over the last episodes).
    """
    _check_results(results, ("algorithm", "trial", "episode", "reward", "outcome", "final_leg_mm"))
    if last < 1:
        raise ValueError(f"last={last} must be a positive number of episodes")
    rows = []
    for (algorithm, trial), group in results.groupby(["algorithm", "trial"], sort=False):
        tail = group.sort_values("episode").tail(last)
        kicks = tail.loc[tail["outcome"].isin(KICKED), "final_leg_mm"].round(6)
        if len(kicks):
            counts = kicks.value_counts()
            # The most frequent position; ties go to the smaller shift, so the answer is deterministic.
            leg = float(min(counts.index[counts == counts.max()]))
            share = float((kicks == leg).sum() / len(tail))
        else:
            leg, share = np.nan, 0.0
        rows.append({"algorithm": algorithm, "trial": int(trial), "leg_mm": leg, "share": share,
                     "mean_reward": float(tail["reward"].mean())})
    return pd.DataFrame(rows)


def final_policies(results: pd.DataFrame, best_legs: Iterable[float], last: int = 10) -> pd.DataFrame:
    """Which policy each trial converged to and whether it is one of the best (section VI).

    Returns
    -------
    pandas.DataFrame
        :func:`kick_positions` plus a bool column ``best``: the trial kicks from one of ``best_legs``.
    """
    best = np.asarray(list(best_legs), dtype=float)
    if best.size == 0:
        raise ValueError("best_legs is empty: pass the best leg positions, e.g. best_leg_positions(policy_values(...))")
    positions = kick_positions(results, last)
    positions["best"] = [bool(np.isclose(leg, best).any()) if np.isfinite(leg) else False for leg in positions["leg_mm"]]
    return positions


def final_policy_counts(policies: pd.DataFrame) -> pd.DataFrame:
    """Per algorithm: how many trials converged to one of the best policies, of how many (the paper: 28/30, 18/30, 30/30)."""
    grouped = policies.groupby("algorithm", sort=False)
    return pd.DataFrame({"best": grouped["best"].sum().astype(int), "trials": grouped.size()}).reset_index()


# --- learning speed ---------------------------------------------------------------------------------


def learning_episodes(results: pd.DataFrame, good: Callable[[pd.DataFrame], pd.Series], window: int = 10,
                      share: float = 0.8) -> pd.DataFrame:
    """The episode from which each trial has learned: the first good episode that starts a run of
    ``window`` episodes of which at least ``share`` are good.

    Parameters
    ----------
    good : callable
        ``good(rows) -> bool Series``: which episodes count as done right (e.g. a kick from one
        of the best leg positions, or the gridworld's optimal return).

    Returns
    -------
    pandas.DataFrame
        Columns ``algorithm, trial, episode`` (NaN where the trial never got there).
    """
    _check_results(results, ("algorithm", "trial", "episode"))
    if window < 1 or not 0.0 < share <= 1.0:
        raise ValueError(f"window={window} must be >= 1 and share={share} in (0, 1]")
    rows = []
    for (algorithm, trial), group in results.groupby(["algorithm", "trial"], sort=False):
        group = group.sort_values("episode")
        flags = np.asarray(good(group), dtype=float)
        episode = np.nan
        if len(flags) >= window:
            runs = np.convolve(flags, np.ones(window), mode="valid")  # good episodes in each window
            hits = np.flatnonzero((runs >= share * window - 1e-9) & (flags[: len(runs)] > 0))
            if hits.size:
                episode = float(group["episode"].iloc[hits[0]])
        rows.append({"algorithm": algorithm, "trial": int(trial), "episode": episode})
    return pd.DataFrame(rows)


# --- Fig. 7: scoring per ball position ----------------------------------------------------------------


def scoring_by_ball_position(results: pd.DataFrame, last: int = 200, bin_mm: float = 4.0) -> pd.DataFrame:
    """Percentage of goals per ball position over each trial's last ``last`` episodes (Fig. 7).

    Ball offsets are grouped into bins ``[k * bin_mm, (k + 1) * bin_mm)``.

    Returns
    -------
    pandas.DataFrame
        Columns ``algorithm, ball_mm`` (the bin's lower edge), ``episodes, goals, scoring_pct``.
    """
    _check_results(results, ("algorithm", "trial", "episode", "outcome", "ball_offset_mm"))
    if last < 1 or bin_mm <= 0:
        raise ValueError(f"last={last} must be >= 1 and bin_mm={bin_mm} > 0")
    ordered = results.sort_values(["algorithm", "trial", "episode"])
    tail = ordered.groupby(["algorithm", "trial"], sort=False).tail(last)
    tail = tail[np.isfinite(tail["ball_offset_mm"])]
    if tail.empty:
        raise ValueError("the results have no ball offsets (ball_offset_mm is NaN): run a penalty-kick env")
    binned = tail.assign(ball_mm=np.floor(tail["ball_offset_mm"] / bin_mm + 1e-9) * bin_mm,
                         goal=tail["outcome"] == "goal")
    frames = []
    for algorithm in algorithms_in(results):
        rows = binned[binned["algorithm"] == algorithm]
        grouped = rows.groupby("ball_mm")["goal"]
        frames.append(pd.DataFrame({
            "algorithm": algorithm, "ball_mm": grouped.size().index.to_numpy(dtype=float),
            "episodes": grouped.size().to_numpy(), "goals": grouped.sum().to_numpy().astype(int),
        }))
    frame = pd.concat(frames, ignore_index=True)
    frame["scoring_pct"] = 100.0 * frame["goals"] / frame["episodes"]
    return frame


def final_performance(results: pd.DataFrame, last: int) -> pd.DataFrame:
    """Per algorithm over each trial's last ``last`` episodes: mean reward per episode and goal percentage;
    plus the mean cumulative reward at the last episode."""
    _check_results(results, ("algorithm", "trial", "episode", "reward", "outcome"))
    ordered = results.sort_values(["algorithm", "trial", "episode"])
    tail = ordered.groupby(["algorithm", "trial"], sort=False).tail(last)
    totals = ordered.groupby(["algorithm", "trial"], sort=False)["reward"].sum().groupby("algorithm", sort=False)
    rows = []
    for algorithm in algorithms_in(results):
        rows_tail = tail[tail["algorithm"] == algorithm]
        rows.append({
            "algorithm": algorithm, "mean_reward": float(rows_tail["reward"].mean()),
            "scoring_pct": float(100.0 * (rows_tail["outcome"] == "goal").mean()),
            "fall_pct": float(100.0 * (rows_tail["outcome"] == "fall").mean()),
            "cumulative_reward": float(totals.get_group(algorithm).mean()),
        })
    return pd.DataFrame(rows)
