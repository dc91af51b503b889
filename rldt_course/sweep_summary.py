"""A sweep's numbers and its report: ``summary.md`` and a figure from ``results.csv``.

Two stages, each rerunnable alone: :func:`analyse` computes the numbers with the functions of
:mod:`rldt_course.analysis` (cumulative reward with its 95 % band, the episode each trial
learned, Welch's test per episode against the baseline point), and :func:`render` writes them as
Markdown without computing anything.  :func:`write_summary` does both and draws the figure.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import pandas as pd

from rldt_course import analysis, figures
from rldt_course.sweep import SWEEP_COLUMNS, SweepSpec, make_env

FIGURE_NAME = "cumulative_reward.png"


@dataclass(frozen=True)
class PointNumbers:
    """One point's numbers: cumulative reward at the last episode and the episode learned, each a mean
    over trials with its 95 % band; ``n_learned`` of ``n_trials`` trials learned (the episode's band is
    over those)."""

    point: str
    env: str
    n_trials: int
    cumulative_mean: float
    cumulative_lower: float
    cumulative_upper: float
    learned_mean: float
    learned_lower: float
    learned_upper: float
    n_learned: int


@dataclass(frozen=True)
class Comparison:
    """A point against its env's baseline: episodes where they differ (p < alpha) and the windows of them."""

    baseline: str
    point: str
    baseline_ahead: int  # significant episodes where the baseline has the higher mean reward
    point_ahead: int
    windows: tuple[tuple[int, int, str], ...]  # (first, last, who is ahead)


@dataclass(frozen=True)
class SweepNumbers:
    """Everything summary.md shows."""

    title: str
    trials: int
    episodes: int
    seed: int
    alpha: float
    learned_rules: dict  # env name -> text saying what "learned" means there (or None)
    points: tuple[PointNumbers, ...]
    comparisons: tuple[Comparison, ...]


def learned_rule(spec: SweepSpec, env_name: str) -> tuple[float, int, float] | None:
    """(reward_at_least, window, share) for an env, or None where the spec gives none and the env has no
    ``optimal_return``."""
    env_spec = next(env for env in spec.envs if env.name == env_name)
    rule = env_spec.learned or spec.learned
    reward = rule.reward_at_least
    if reward is None:
        env = make_env(env_spec)
        try:
            optimal = getattr(env.unwrapped, "optimal_return", None)
            reward = float(optimal()) if callable(optimal) else None
        finally:
            env.close()
    if reward is None:
        return None
    return reward, rule.window, rule.share


def analyse(results: pd.DataFrame, spec: SweepSpec) -> SweepNumbers:
    """The numbers of a sweep's ``results.csv`` (``results``) for the spec it ran."""
    missing = [c for c in SWEEP_COLUMNS if c not in results.columns]
    if missing:
        raise ValueError(f"a sweep's results need the columns {list(SWEEP_COLUMNS)}; missing {missing}")
    table = results.rename(columns={"point": "algorithm"})
    points, comparisons, rules = [], [], {}
    for env in spec.envs:
        env_points = [p for p in spec.points if p.env.name == env.name]
        names = [p.name for p in env_points]
        rows = table[table["algorithm"].isin(names)]
        curves = analysis.cumulative_reward(rows)
        rule = learned_rule(spec, env.name)
        rules[env.name] = None if rule is None else (
            f"a trial has learned from the first episode that starts {rule[1]} episodes of which at least "
            f"{rule[2]:.0%} return {rule[0]:g} or more")
        learned = None
        if rule is not None:
            threshold = rule[0]
            learned = analysis.learning_episodes(rows, lambda g: g["reward"] >= threshold - 1e-9,
                                                 window=rule[1], share=rule[2])
        for name in names:
            end = curves[curves["algorithm"] == name].iloc[-1]
            learned_stats = (math.nan, math.nan, math.nan, 0)
            if learned is not None:
                episodes = learned.loc[learned["algorithm"] == name, "episode"].dropna().to_numpy()
                if len(episodes):
                    mean, lower, upper = analysis.mean_band(episodes[:, None])
                    learned_stats = (float(mean[0]), float(lower[0]), float(upper[0]), len(episodes))
            points.append(PointNumbers(name, env.name, int(end["n_trials"]), float(end["mean"]), float(end["lower"]),
                                       float(end["upper"]), *learned_stats))
        baseline = next(p.name for p in env_points if p.agent.name == spec.baseline)
        others = [name for name in names if name != baseline]
        if not others:
            continue
        significance = analysis.per_episode_significance(rows, spec.alpha, pairs=[(baseline, o) for o in others])
        windows = analysis.significance_windows(significance)
        for other in others:
            pair = significance[significance["algorithm_b"] == other]
            significant = pair[pair["significant"]]
            pair_windows = windows[windows["algorithm_b"] == other]
            comparisons.append(Comparison(
                baseline, other, int((significant["mean_a"] > significant["mean_b"]).sum()),
                int((significant["mean_b"] > significant["mean_a"]).sum()),
                tuple((int(w.first), int(w.last), str(w.better)) for w in pair_windows.itertuples())))
    return SweepNumbers(spec.title, spec.trials, spec.episodes, spec.seed, spec.alpha, rules, tuple(points),
                        tuple(comparisons))


def _band(mean: float, lower: float, upper: float, digits: int = 1) -> str:
    if not math.isfinite(mean):
        return "—"
    return f"{mean:.{digits}f} [{lower:.{digits}f}, {upper:.{digits}f}]"


def _table(headers: list[str], rows: list[list]) -> list[str]:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return lines


def _windows_text(comparison: Comparison) -> str:
    if not comparison.windows:
        return "none"
    parts = []
    for first, last, better in comparison.windows:
        who = "baseline" if better == comparison.baseline else "point"
        parts.append(f"{first}-{last} ({who})" if first != last else f"{first} ({who})")
    return ", ".join(parts)


def render(numbers: SweepNumbers, figure: str | None = FIGURE_NAME, command: str | None = None) -> str:
    """summary.md's Markdown for a sweep's numbers (nothing is computed here)."""
    lines = [f"# {numbers.title}", "",
             f"{numbers.trials} trials x {numbers.episodes} episodes per point, seed {numbers.seed}. "
             "Means over trials with their 95 % bands (Student's t).", ""]
    if command:
        lines += [f"Produced by `{command}`.", ""]
    if figure:
        lines += [f"![cumulative reward]({figure})", ""]
    for env in dict.fromkeys(p.env for p in numbers.points):
        rows = [p for p in numbers.points if p.env == env]
        lines += [f"## {env}", ""]
        rule = numbers.learned_rules.get(env)
        lines += [f"Learned: {rule}." if rule else
                  "Learned: this env has no optimal return and the spec gives no [learned] rule, so no episode is given.",
                  ""]
        lines += _table(
            ["Point", f"Cumulative reward at episode {numbers.episodes}", "Episode learned (trials that learned)",
             "Trials learned"],
            [[p.point, _band(p.cumulative_mean, p.cumulative_lower, p.cumulative_upper),
              _band(p.learned_mean, p.learned_lower, p.learned_upper), f"{p.n_learned}/{p.n_trials}"] for p in rows])
        lines.append("")
        comparisons = [c for c in numbers.comparisons if c.point in {p.point for p in rows}]
        if comparisons:
            lines += [f"Against the baseline {comparisons[0].baseline!r}: Welch's t-test of the reward per episode, "
                      f"p < {numbers.alpha:g}.", ""]
            lines += _table(["Point", "Episodes the baseline is ahead", "Episodes the point is ahead",
                             "Windows of consecutive episodes (who is ahead)"],
                            [[c.point, c.baseline_ahead, c.point_ahead, _windows_text(c)] for c in comparisons])
            lines.append("")
    return "\n".join(lines)


def draw(results: pd.DataFrame, spec: SweepSpec):
    """The figure: cumulative reward per point with 95 % bands, one panel per env."""
    import matplotlib.pyplot as plt

    table = results.rename(columns={"point": "algorithm"})
    n_envs = len(spec.envs)
    figure, axes = plt.subplots(1, n_envs, figsize=(6.4 * n_envs, 4.2), constrained_layout=True, squeeze=False)
    for ax, env in zip(axes[0], spec.envs):
        # In a panel per env, the agents' names alone (the title names the env), in the figures' own colours.
        agents = {p.name: p.agent.name for p in spec.points if p.env.name == env.name}
        rows = table[table["algorithm"].isin(agents)].assign(algorithm=lambda t: t["algorithm"].map(agents))
        figures.plot_cumulative_reward(rows, ax=ax, title=env.name if n_envs > 1 else spec.title)
    return figure


def write_summary(results: pd.DataFrame, spec: SweepSpec, out_dir: str | os.PathLike,
                  command: str | None = None) -> Path:
    """Write ``out_dir/summary.md`` and ``out_dir/cumulative_reward.png``; returns the summary's path."""
    out_dir = Path(out_dir)
    numbers = analyse(results, spec)
    figures.save_figure(draw(results, spec), out_dir / FIGURE_NAME)
    import matplotlib.pyplot as plt

    plt.close("all")
    path = out_dir / "summary.md"
    path.write_text(render(numbers, FIGURE_NAME, command) + "\n")
    return path


def numbers_frame(numbers: SweepNumbers) -> pd.DataFrame:
    """The per-point numbers as a DataFrame (for notebooks)."""
    return pd.DataFrame([asdict(p) for p in numbers.points])
