"""The paper's figures (section VI) drawn with matplotlib from the results table.

- :func:`plot_cumulative_reward`: cumulative reward per episode, mean and 95 % band per
  algorithm (Fig. 5 with the ball fixed, Fig. 6 with a random ball);
- :func:`plot_scoring_by_ball_position`: goal percentage per ball position over the last 200
  episodes, one bar per algorithm (Fig. 7);
- :func:`plot_simulator_and_robot`: RL-DT's simulator average beside a real robot's trial (Fig. 8).

Each function draws on ``ax`` if given (for a notebook's own layout) and returns the figure;
:func:`save_figure` writes a PNG.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib.pyplot as plt  # with no display matplotlib falls back to Agg by itself
import numpy as np
import pandas as pd

from rldt_course.analysis import algorithms_in, cumulative_reward, scoring_by_ball_position

# One colour and line style per algorithm, the same in every figure.
STYLES = {
    "RL-DT": {"color": "#1f4e9c", "linestyle": "-"},
    "R-MAX": {"color": "#c0392b", "linestyle": "--"},
    "Q-LEARNING": {"color": "#2e8b57", "linestyle": ":"},
}
_FALLBACK_COLOURS = ("#7f3c8d", "#e68310", "#3969ac", "#80ba5a")


def style_of(algorithm: str, index: int = 0) -> dict:
    """The colour and line style an algorithm is drawn with."""
    return STYLES.get(algorithm, {"color": _FALLBACK_COLOURS[index % len(_FALLBACK_COLOURS)], "linestyle": "-."})


def _axes(ax, figsize=(6.4, 4.2)):
    if ax is None:
        figure, ax = plt.subplots(figsize=figsize, constrained_layout=True)
        return figure, ax
    return ax.figure, ax


def _curves(results_or_curves: pd.DataFrame, confidence: float) -> pd.DataFrame:
    # A table that already has the mean and its band (what analysis.cumulative_reward returns) is drawn as it is.
    if "mean" in results_or_curves.columns:
        return results_or_curves
    return cumulative_reward(results_or_curves, confidence)


def plot_cumulative_reward(results: pd.DataFrame, *, title: str | None = None, ax=None, confidence: float = 0.95):
    """Cumulative reward per episode: the mean over trials as a line, its ``confidence`` band shaded (Figs. 5, 6).

    Parameters
    ----------
    results : pandas.DataFrame
        The results table (any number of algorithms), or what
        :func:`rldt_course.analysis.cumulative_reward` returned for it.
    title : str, optional
        The axes' title.
    ax : matplotlib.axes.Axes, optional
        Draw here instead of on a new figure.
    confidence : float
        The band's confidence level.

    Returns
    -------
    matplotlib.figure.Figure
    """
    figure, ax = _axes(ax)
    curves = _curves(results, confidence)
    for index, algorithm in enumerate(algorithms_in(curves)):
        curve = curves[curves["algorithm"] == algorithm]
        style = style_of(algorithm, index)
        n_trials = int(curve["n_trials"].iloc[0])
        ax.plot(curve["episode"], curve["mean"], label=f"{algorithm} ({n_trials} trials)", linewidth=1.8, **style)
        ax.fill_between(curve["episode"], curve["lower"], curve["upper"], color=style["color"], alpha=0.18,
                        linewidth=0)
    ax.axhline(0.0, color="0.6", linewidth=0.8)
    ax.set_xlabel("Episode number")
    ax.set_ylabel("Cumulative reward")
    ax.set_xlim(curves["episode"].min() - 1, curves["episode"].max())
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", title=f"mean and {confidence:.0%} band", fontsize=9, title_fontsize=9)
    if title:
        ax.set_title(title)
    return figure


def plot_scoring_by_ball_position(results_or_table: pd.DataFrame, *, last: int = 200, bin_mm: float = 4.0,
                                  unscoreable: list[tuple[float, float]] | None = None,
                                  best: pd.DataFrame | None = None, title: str | None = None, ax=None):
    """Goal percentage per ball position over the last ``last`` episodes, grouped bars per algorithm (Fig. 7).

    Parameters
    ----------
    results_or_table : pandas.DataFrame
        The results table, or what :func:`rldt_course.analysis.scoring_by_ball_position` returned.
    last, bin_mm : see :func:`rldt_course.analysis.scoring_by_ball_position`.
    unscoreable : list of (low, high), optional
        Ball offsets the ball is never placed at because no kick scores from there (the paper:
        34-74 mm); drawn as a grey band.
    best : pandas.DataFrame, optional
        Columns ``offset_mm, best_scoring_pct``: the scoring rate of the best policy at each
        calibrated offset (what a perfect learner would score), drawn as black dots.

    Returns
    -------
    matplotlib.figure.Figure
    """
    table = results_or_table
    if "scoring_pct" not in table.columns:
        table = scoring_by_ball_position(table, last=last, bin_mm=bin_mm)
    figure, ax = _axes(ax, figsize=(9.0, 4.2))
    names = list(dict.fromkeys(table["algorithm"]))
    width = bin_mm * 0.8 / max(len(names), 1)
    for index, algorithm in enumerate(names):
        rows = table[table["algorithm"] == algorithm]
        offset = (index - (len(names) - 1) / 2) * width
        ax.bar(rows["ball_mm"] + bin_mm / 2 + offset, rows["scoring_pct"], width=width, label=algorithm,
               color=style_of(algorithm, index)["color"], edgecolor="none")
    if best is not None and not best.empty:
        ax.plot(best["offset_mm"], best["best_scoring_pct"], linestyle="none", marker=".", color="black",
                markersize=4, label="best policy (kick table)")
    for low, high in unscoreable or []:
        ax.axvspan(low, high, color="0.85", zorder=0)
        ax.text((low + high) / 2, 50, "never placed here:\nno kick scores", ha="center", va="center", fontsize=8,
                color="0.35")
    ax.set_xlabel(f"Ball offset left of the penalty mark (mm, {bin_mm:g} mm bins)")
    ax.set_ylabel(f"Goals in the last {last} episodes (%)")
    ax.set_ylim(0, 105)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=4, fontsize=9, frameon=False)
    if title:
        ax.set_title(title)
    return figure


def plot_simulator_and_robot(simulator: pd.DataFrame, robot: pd.DataFrame | None = None, *,
                             algorithm: str = "RL-DT", title: str | None = None, ax=None):
    """RL-DT's cumulative reward averaged over the simulator's trials, beside one real robot trial (Fig. 8).

    Parameters
    ----------
    simulator : pandas.DataFrame
        The results table of the simulator runs (only ``algorithm``'s rows are drawn), or its
        :func:`rldt_course.analysis.cumulative_reward`.
    robot : pandas.DataFrame, optional
        A real robot's episode log in the same table format (the hardware driver writes it), or
        one with a ``cumulative`` column already summed; each trial in it is drawn as its own
        line.  Without it only the simulator half is drawn.

    Returns
    -------
    matplotlib.figure.Figure
    """
    rows = simulator[simulator["algorithm"] == algorithm]
    if rows.empty:
        raise ValueError(f"the simulator results hold no {algorithm} rows; they hold {algorithms_in(simulator)}")
    figure, ax = _axes(ax)
    curve = _curves(rows, 0.95)
    style = style_of(algorithm)
    n_trials = int(curve["n_trials"].iloc[0])
    ax.plot(curve["episode"], curve["mean"], label=f"{algorithm}, simulator (mean of {n_trials} trials)",
            linewidth=1.8, **style)
    ax.fill_between(curve["episode"], curve["lower"], curve["upper"], color=style["color"], alpha=0.18, linewidth=0)
    if robot is not None and not robot.empty:
        for trial, group in robot.groupby("trial"):
            group = group.sort_values("episode")
            episodes = np.arange(1, len(group) + 1)  # a log may count from 0; draw it from episode 1
            cumulative = group["cumulative"] if "cumulative" in group.columns else group["reward"].cumsum()
            ax.plot(episodes, cumulative, color="black", linewidth=1.6, marker="o", markersize=2.5,
                    label=f"{algorithm}, real robot (trial {trial})")
    else:
        ax.text(0.02, 0.95, "no real-robot log given: simulator half only", transform=ax.transAxes, fontsize=8,
                va="top", color="0.35")
    ax.axhline(0.0, color="0.6", linewidth=0.8)
    ax.set_xlabel("Episode number")
    ax.set_ylabel("Cumulative reward")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=9)
    if title:
        ax.set_title(title)
    return figure


def save_figure(figure, path: str | os.PathLike, dpi: int = 130) -> Path:
    """Write ``figure`` as a PNG (creating the directory) and close it; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=dpi)
    plt.close(figure)
    return path
