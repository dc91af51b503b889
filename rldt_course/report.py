"""``python -m rldt_course reproduce``: the experiments of section VI, their figures and a Markdown report.

:func:`reproduce` runs

1. experiment 1: the ball 30 mm left of the penalty mark, 30 trials x 100 episodes per agent
   (Fig. 5 and the final-policy analysis);
2. experiment 2: a random ball from the scoreable offsets, 30 trials x 1500 episodes (Figs. 6, 7);
3. the simulator half of Fig. 8 (RL-DT's average of experiment 1), with a real robot's trial
   beside it if its episode log is given;

and writes to ``out_dir`` the PNGs, the results (one CSV per trial, so a rerun resumes), the
analysis tables and ``report.md``.  The report puts the paper's numbers (quoted from its text,
section VI) and the measured ones in separately labelled columns, and says where they disagree.
``report.md`` holds no timings and no dates, so the same seed gives the same report; the run's
timings go to ``timings.json``.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from rldt_course import analysis, figures
from rldt_course.experiments import load_results, lock_folder, prepare_folder, results_frame, run_trials

GRIDWORLD_ID = "rldt_course/GridWorld-v0"
ENVIRONMENTS = {
    "table": "rldt_course/PenaltyKickTable-v0",
    "pybullet": "rldt_course/NaoPenaltyKick-v0",
    "gridworld": GRIDWORLD_ID,
}

# The paper's numbers, quoted from section VI (never printed as measured ones).
PAPER = {
    "fixed_ball_mm": 30.0,
    "best": {"leg_mm": 112, "shifts": 4, "scoring_pct": 85, "expected_reward": 12.7},
    "second": {"leg_mm": 108, "shifts": 3, "scoring_pct": 75, "expected_reward": 11.5},
    "window": (5, 34),  # RL-DT significantly ahead of both others, p < .0005
    "rmax_same_from": 35,
    "final_best": {"RL-DT": 28, "R-MAX": 30, "Q-LEARNING": 18},
    "trials": 30,
    "episodes_fixed": 100,
    "episodes_random": 1500,
    "scoreable": "0-34 mm and 74-130 mm",
    "hard_band_mm": (74.0, 84.0),
}
ALGORITHMS = ("RL-DT", "R-MAX", "Q-LEARNING")
# A measured share of trials "agrees" with the paper's if it is this close (30 trials: +-4.5 trials).
SHARE_TOLERANCE = 0.15


@dataclass(frozen=True)
class Sizes:
    """Trials and episodes of the two experiments."""

    trials: int
    episodes_fixed: int
    episodes_random: int


FULL = Sizes(trials=30, episodes_fixed=100, episodes_random=1500)
QUICK = Sizes(trials=10, episodes_fixed=100, episodes_random=200)
GRIDWORLD_FULL = Sizes(trials=30, episodes_fixed=60, episodes_random=0)
GRIDWORLD_QUICK = Sizes(trials=8, episodes_fixed=40, episodes_random=0)


def _agents():
    from rldt_course.agents import QLearning, RLDT, RMax

    return [RLDT, RMax, QLearning]


# --- Markdown helpers ----------------------------------------------------------------------------------


def _markdown_table(headers: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def _number(value, digits: int = 1, suffix: str = "") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.{digits}f}{suffix}"


def _episode(value) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return str(int(value))


def _verdict(agrees: bool | None) -> str:
    return {True: "agrees", False: "**differs**", None: "—"}[agrees]


# --- the pieces of the analysis ------------------------------------------------------------------------


def _curve_end(curves: pd.DataFrame, algorithm: str, episode: int | None = None) -> tuple[float, float, float]:
    rows = curves[curves["algorithm"] == algorithm]
    row = rows.iloc[-1] if episode is None else rows[rows["episode"] == episode].iloc[0]
    return float(row["mean"]), float(row["lower"]), float(row["upper"])


def _pair(comparison: pd.DataFrame, first: str, second: str) -> pd.Series | None:
    rows = comparison[((comparison["algorithm_a"] == first) & (comparison["algorithm_b"] == second))
                      | ((comparison["algorithm_a"] == second) & (comparison["algorithm_b"] == first))]
    return None if rows.empty else rows.iloc[0]


def _window_ahead(results: pd.DataFrame, leader: str, other: str, alpha: float) -> tuple[float, float]:
    """The longest run of episodes where ``leader`` has significantly more reward than ``other``."""
    significance = analysis.per_episode_significance(results, alpha, pairs=[(leader, other)])
    windows = analysis.significance_windows(significance)
    windows = windows[windows["better"] == leader]
    if windows.empty:
        return math.nan, math.nan
    longest = windows.sort_values(["n_episodes", "first"], ascending=[False, True]).iloc[0]
    return float(longest["first"]), float(longest["last"])


def _table_env(env_kwargs: dict):
    import gymnasium as gym

    return gym.make(ENVIRONMENTS["table"], disable_env_checker=True, **env_kwargs).unwrapped


def _best_policy_per_offset(table, start_leg_mm: float, offsets) -> pd.DataFrame:
    rows = []
    for offset in offsets:
        values = analysis.policy_values(analysis.kick_outcomes(table, offset), start_leg_mm)
        best = values.iloc[0]
        rows.append({"offset_mm": float(offset), "best_leg_mm": best["leg_mm"], "best_shifts": int(best["shifts"]),
                     "best_scoring_pct": 100 * best["scoring_rate"], "best_expected_reward": best["expected_reward"]})
    return pd.DataFrame(rows)


def _nearest(grid: np.ndarray, values: np.ndarray) -> np.ndarray:
    return grid[np.abs(values[:, None] - grid[None, :]).argmin(axis=1)]


# --- reproduce ---------------------------------------------------------------------------------------------


def reproduce(out_dir: str | Path = "results", *, env: str = "table", quick: bool = False, trials: int | None = None,
              seed: int = 0, jobs: int = -1, fixed_episodes: int | None = None, random_episodes: int | None = None,
              robot_log: str | Path | None = None, kick_table: str | Path | None = None,
              fixed_ball_table: str | Path | None = None, progress: bool = True, command: str | None = None) -> Path:
    """Run the section VI experiments, draw the figures and write ``report.md``; returns its path.

    Parameters
    ----------
    out_dir : path
        Where the figures, results, tables and the report go (a rerun with the same set-up
        resumes the trials already there).
    env : {"table", "pybullet", "gridworld"}
        The penalty kick from the physics-calibrated table (default, fast), the PyBullet Nao
        itself (slow), or the Fig. 2 gridworld (a demonstration of the pipeline on the three agents).
    quick : bool
        Fewer trials and episodes (see ``QUICK``); the report says so.
    trials, fixed_episodes, random_episodes : int, optional
        Override the number of trials and the episodes of experiments 1 and 2.
    seed : int
        The experiments' seed (trial t of each experiment is seeded from (seed, t)).
    jobs : int
        joblib workers (-1: every core).
    robot_log : path, optional
        A real robot's episode log (the hardware driver's CSV) to draw in Fig. 8.
    kick_table : path, optional
        Another kick table for the table env and the policy analysis (default: the shipped one).
        Given alone, it serves both experiments.
    fixed_ball_table : path, optional
        The kick table of experiment 1 (default: the shipped ``"fixed_ball"`` table, the ball
        placed exactly 30 mm left as in the paper's simulator; with ``kick_table`` given, that one).
        On ``env="pybullet"`` experiment 1 places the ball without noise instead.
    progress : bool
        Progress bars.
    command : str, optional
        The command line to quote in the report.

    Raises
    ------
    ValueError
        For a bad argument (sizes below 1, an ``out_dir`` that is not a folder, a damaged kick table).
    rldt_course.experiments.FolderInUseError
        If another run is using ``out_dir`` (the folder is locked while a run writes to it).
    """
    if env not in ENVIRONMENTS:
        raise ValueError(f"env={env!r} is not one of {sorted(ENVIRONMENTS)}: use 'table' (default), 'pybullet' or 'gridworld'")
    sizes = _run_sizes(env, quick, trials, fixed_episodes, random_episodes)
    robot = None
    if robot_log is not None:
        robot = _read_robot_log(robot_log)
    with lock_folder(prepare_folder(out_dir, "--out")) as out_dir:  # a second run on this folder is told it is in use
        return _reproduce_in(out_dir, env, quick, sizes, seed, jobs, robot, kick_table, fixed_ball_table, progress,
                             command)


def _run_sizes(env: str, quick: bool, trials, fixed_episodes, random_episodes) -> Sizes:
    """The run's sizes: the defaults of ``env`` and ``quick``, overridden by the arguments that are given (not None)."""
    if env == "gridworld":
        sizes = GRIDWORLD_QUICK if quick else GRIDWORLD_FULL
    else:
        sizes = QUICK if quick else FULL
    given = {"trials": trials, "fixed_episodes": fixed_episodes, "random_episodes": random_episodes}
    for label, value in given.items():
        # 0 is a mistake to report, not a request for the default.
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1):
            raise ValueError(f"{label}={value!r} must be a positive whole number (or None for the default)")
    return Sizes(trials=sizes.trials if trials is None else int(trials),
                 episodes_fixed=sizes.episodes_fixed if fixed_episodes is None else int(fixed_episodes),
                 episodes_random=sizes.episodes_random if random_episodes is None else int(random_episodes))


def _reproduce_in(out_dir: Path, env: str, quick: bool, sizes: Sizes, seed: int, jobs: int, robot, kick_table,
                  fixed_ball_table, progress: bool, command: str | None) -> Path:
    options = {"seed": seed, "n_jobs": jobs, "progress": progress, "n_trials": sizes.trials}
    run = {"env": env, "env_id": ENVIRONMENTS[env], "quick": quick, "sizes": sizes, "seed": seed,
           "command": command or "python -m rldt_course reproduce", "out_dir": out_dir}
    if env == "gridworld":
        text, timings = _reproduce_gridworld(run, options)
    else:
        text, timings = _reproduce_penalty_kick(run, options, robot, kick_table, fixed_ball_table)
    report = out_dir / "report.md"
    report.write_text(text)
    (out_dir / "timings.json").write_text(json.dumps(timings, indent=2) + "\n")
    return report


def _read_robot_log(path) -> pd.DataFrame:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no robot log at {path}: pass the episode CSV the hardware driver wrote")
    if path.suffix in (".jsonl", ".json"):
        from rldt_course.hardware.recording import read_episode_log

        return read_episode_log(path)
    return load_results(path)


def _run_experiment(timings: dict, name: str, agents, env_id: str, **options) -> pd.DataFrame:
    """:func:`run_trials` for each agent, timing each (seconds in ``timings[name]``)."""
    frames, seconds = [], {}
    for agent in agents:
        started = time.perf_counter()
        frames.append(run_trials(agent, env_id, **options))
        seconds[agent.name] = round(time.perf_counter() - started, 2)
    seconds["total"] = round(sum(seconds.values()), 2)
    timings[name] = seconds
    return results_frame(pd.concat(frames, ignore_index=True))


def _header(run: dict, title: str, sizes_text: str) -> list[str]:
    lines = [f"# {title}", ""]
    lines.append(f"Command: `{run['command']}`  ")
    lines.append(f"Environment: `{run['env_id']}` (`--env {run['env']}`), seed {run['seed']}.  ")
    lines.append(sizes_text)
    lines.append("")
    if run["quick"]:
        lines += [
            "> **Quick mode.** This run used fewer trials and episodes than the full run (see above), to finish",
            "> in about two minutes. With fewer trials, p < .0005 is harder to reach and the windows of",
            "> significance shrink" + ("" if run["env"] == "gridworld" else
                                        "; the shorter random-ball run has not converged") + ".",
            "> Run without `--quick` for the paper's sizes.",
            "",
        ]
    lines += [
        "Columns headed **Paper** quote the paper's text (Hester, Quinlan and Stone, ICRA 2010, section VI);",
        "columns headed **Measured** come from this run. A dash means the paper gives no number (only a",
        "figure) or the quantity was not measured.",
        "",
    ]
    return lines


def _check_kick_table(out_dir: Path, *table_paths: Path) -> None:
    """Refuse to resume trials that were run on different kick tables (e.g. before a recalibration)."""
    digests = [hashlib.sha256(path.read_bytes()).hexdigest() for path in table_paths]
    digest = digests[0] if len(set(digests)) == 1 else hashlib.sha256(" ".join(digests).encode()).hexdigest()
    record = out_dir / "kick_table.sha256"
    if record.exists() and record.read_text().strip() != digest:
        raise ValueError(
            f"{out_dir} holds results made with another kick table than "
            f"{' and '.join(str(path) for path in dict.fromkeys(table_paths))}; "
            "use another --out directory, or delete the old one to rerun on this table"
        )
    record.write_text(digest + "\n")


def _reproduce_penalty_kick(run: dict, options: dict, robot: pd.DataFrame | None, kick_table,
                            fixed_ball_table=None) -> tuple[str, dict]:
    from rldt_course.envs.kick_table import FIXED_BALL_TABLE, kick_table_path, load_kick_table

    sizes: Sizes = run["sizes"]
    out_dir: Path = run["out_dir"]
    env_id = run["env_id"]

    table_path = kick_table_path(kick_table).resolve()
    table = load_kick_table(table_path)  # a clear FileNotFoundError if it is missing
    # Experiment 1: the paper's simulator placed the ball exactly ("every episode began with this exact
    # setup"), so it gets its own table, calibrated without placement noise.
    if fixed_ball_table is not None:
        fixed_path = kick_table_path(fixed_ball_table).resolve()
    else:
        fixed_path = table_path if kick_table is not None else FIXED_BALL_TABLE.resolve()
    fixed_table = load_kick_table(fixed_path)
    fixed_table.offset_index(PAPER["fixed_ball_mm"])  # a ValueError naming its grid if 30 mm is not on it
    # The workers load the tables from their paths (cheap), and the paths are what the run records.
    if run["env"] == "table":
        # The shipped tables go by name (a run folder then resumes from any checkout), others by path.
        env_kwargs = {"table": str(table_path)} if kick_table is not None else {}
        fixed_kwargs = ({"table": str(fixed_path)} if kick_table is not None or fixed_ball_table is not None
                        else {"table": "fixed_ball"})
    else:
        env_kwargs, fixed_kwargs = {}, {"ball_jitter_mm": 0.0}
    _check_kick_table(out_dir, table_path, fixed_path)
    table_env = _table_env({"table": table})
    start_leg_mm = float(table.foot_shifts_mm[table.start_index])
    timings: dict = {}
    agents = _agents()

    fixed = _run_experiment(timings, "experiment_1", agents, env_id, n_episodes=sizes.episodes_fixed,
                            env_kwargs={**fixed_kwargs, "ball_offset_mm": PAPER["fixed_ball_mm"]},
                            out_dir=out_dir / "experiment1", **options)
    random_ball = _run_experiment(timings, "experiment_2", agents, env_id, n_episodes=sizes.episodes_random,
                                  env_kwargs={**env_kwargs, "ball_offset_mm": None}, out_dir=out_dir / "experiment2",
                                  **options)

    started = time.perf_counter()
    tables_dir = out_dir / "tables"
    tables_dir.mkdir(exist_ok=True)
    # The task as calibrated: the value of every "shift k times, then kick" policy at 30 mm.
    fixed_start_mm = float(fixed_table.foot_shifts_mm[fixed_table.start_index])
    values = analysis.policy_values(analysis.kick_outcomes(fixed_table, PAPER["fixed_ball_mm"]), fixed_start_mm)
    values.to_csv(tables_dir / "policy_values_30mm.csv", index=False)
    best_legs = analysis.best_leg_positions(values, 2)

    # Experiment 1.
    curves_fixed = analysis.cumulative_reward(fixed)
    curves_fixed.to_csv(tables_dir / "cumulative_reward_experiment1.csv", index=False)
    alpha = analysis.PAPER_ALPHA
    comparison_fixed = analysis.compare_pairs(fixed, alpha)
    comparison_fixed.to_csv(tables_dir / "significance_experiment1.csv", index=False)
    last_fixed = min(10, max(1, sizes.episodes_fixed // 2))
    legs = fixed_table.foot_shifts_mm.astype(float)
    snapped = fixed.assign(final_leg_mm=_nearest(legs, fixed["final_leg_mm"].to_numpy(dtype=float)))
    policies = analysis.final_policies(snapped, best_legs, last=last_fixed)
    policies.to_csv(tables_dir / "final_policies_experiment1.csv", index=False)
    counts = analysis.final_policy_counts(policies).set_index("algorithm")
    learned = analysis.learning_episodes(
        snapped, lambda rows: rows["outcome"].isin(analysis.KICKED) & np.isclose(
            rows["final_leg_mm"].to_numpy()[:, None], np.asarray(best_legs)[None, :]).any(axis=1),
        window=10, share=0.8)
    figure = figures.plot_cumulative_reward(
        fixed, title=f"Fig. 5: ball {PAPER['fixed_ball_mm']:g} mm left ({sizes.trials} trials)")
    figures.save_figure(figure, out_dir / "fig5_cumulative_reward_fixed_ball.png")

    # Experiment 2.
    curves_random = analysis.cumulative_reward(random_ball)
    curves_random.to_csv(tables_dir / "cumulative_reward_experiment2.csv", index=False)
    last_random = min(200, max(1, sizes.episodes_random // 2))
    scoring = analysis.scoring_by_ball_position(random_ball, last=last_random, bin_mm=4.0)
    grid = table.offsets_mm.astype(float)
    scoreable = table_env.scoreable_ranges
    in_ranges = np.zeros(len(grid), dtype=bool)
    for low, high in scoreable:
        in_ranges |= (grid >= low - 1e-9) & (grid <= high + 1e-9)
    per_offset = _best_policy_per_offset(table, start_leg_mm, grid[in_ranges])
    per_offset.to_csv(tables_dir / "best_policy_per_ball_offset.csv", index=False)
    scoring.to_csv(tables_dir / "scoring_by_ball_position_experiment2.csv", index=False)
    gaps = [(scoreable[k][1], scoreable[k + 1][0]) for k in range(len(scoreable) - 1)]
    figure = figures.plot_scoring_by_ball_position(
        scoring, last=last_random, bin_mm=4.0, unscoreable=gaps, best=per_offset,
        title=f"Fig. 7: goals per ball position, last {last_random} episodes ({sizes.trials} trials)")
    figures.save_figure(figure, out_dir / "fig7_scoring_by_ball_position.png")
    figure = figures.plot_cumulative_reward(random_ball, title=f"Fig. 6: random ball ({sizes.trials} trials)")
    figures.save_figure(figure, out_dir / "fig6_cumulative_reward_random_ball.png")
    tail = random_ball.sort_values(["algorithm", "trial", "episode"]).groupby(["algorithm", "trial"]).tail(last_random)
    nearest = _nearest(per_offset["offset_mm"].to_numpy(), tail["ball_offset_mm"].to_numpy(dtype=float))
    shifts_needed = per_offset.set_index("offset_mm")["best_shifts"].reindex(nearest).to_numpy()
    tail = tail.assign(no_shift=shifts_needed == 0,
                       hard=(tail["ball_offset_mm"] >= PAPER["hard_band_mm"][0]) & (tail["ball_offset_mm"] <= PAPER["hard_band_mm"][1]))
    performance = analysis.final_performance(random_ball, last_random).set_index("algorithm")

    # Fig. 8: the simulator half, and a real robot's trial if given.
    figure = figures.plot_simulator_and_robot(fixed, robot, title="Fig. 8: RL-DT, simulator average and real robot")
    figures.save_figure(figure, out_dir / "fig8_simulator_and_robot.png")
    timings["analysis_s"] = round(time.perf_counter() - started, 2)

    # --- the report -----------------------------------------------------------------------------------
    names = [name for name in ALGORITHMS if name in set(fixed["algorithm"])]
    lines = _header(run, "Reproducing section VI: learning to score penalty kicks",
                    f"Sizes: experiment 1 {sizes.trials} trials x {sizes.episodes_fixed} episodes, experiment 2 "
                    f"{sizes.trials} trials x {sizes.episodes_random} episodes per algorithm (paper: "
                    f"{PAPER['trials']} x {PAPER['episodes_fixed']} and {PAPER['trials']} x {PAPER['episodes_random']}).")
    claims = []

    lines += ["## The task as calibrated: the best policies with the ball 30 mm left", ""]
    kicks_at_30 = int(fixed_table.kicks[fixed_table.offset_index(PAPER["fixed_ball_mm"])].max())
    jitter = fixed_table.metadata.get("ball_jitter_mm")
    placement = ("the ball placed exactly, without placement noise, as in the paper's simulator (\"every episode "
                 "began with this exact setup\")" if jitter == 0 else
                 f"the ball placed with {jitter:g} mm of noise" if jitter is not None else "the ball's placement noise not recorded")
    source = ("the kick table experiment 1 samples" if run["env"] == "table" else
              "the fixed-ball kick table (this run kicked the PyBullet Nao itself, the ball placed exactly; "
              "the table is its calibration)")
    lines += [f"Measured from {source}: `{fixed_path.name}`, calibrated by kicking the PyBullet Nao "
              f"{kicks_at_30} times from each leg position with {placement}. "
              f"Every episode starts with the foot {fixed_start_mm:g} mm from the hip; the expected reward per episode "
              "of 'shift k times, then kick' counts the -1 per MOVE, falls on the way, and the kick's outcome. "
              f"Experiment 2 samples `{table_path.name}` (every ball offset, the ball placed by hand"
              + (f" with {table.metadata['ball_jitter_mm']:g} mm of noise" if table.metadata.get("ball_jitter_mm") else "")
              + ").", ""]
    rows = []
    for rank, key in enumerate(("best", "second")):
        paper, measured = PAPER[key], values.iloc[rank]
        rows.append([("best" if rank == 0 else "second best"), paper["leg_mm"], paper["shifts"], f"{paper['scoring_pct']} %",
                     paper["expected_reward"], _number(measured["leg_mm"], 0), int(measured["shifts"]),
                     _number(100 * measured["scoring_rate"], 0, " %"), _number(measured["expected_reward"], 2)])
    lines += [_markdown_table(["Policy", "Paper: leg (mm)", "Paper: shifts", "Paper: scoring", "Paper: reward/episode",
                               "Measured: leg (mm)", "Measured: shifts", "Measured: scoring", "Measured: reward/episode"],
                              rows), ""]
    claims.append(["Ball 30 mm left: the best policy shifts the leg out 3 or 4 times", "4 (112 mm), 85 %",
                   f"{int(values.iloc[0]['shifts'])} ({values.iloc[0]['leg_mm']:g} mm), {100 * values.iloc[0]['scoring_rate']:.0f} %",
                   _verdict(values.iloc[0]["shifts"] in (3, 4))])
    lines += ["<details><summary>Every policy at 30 mm (measured)</summary>", "",
              _markdown_table(["leg (mm)", "shifts", "scoring", "reward/episode"],
                              [[_number(r.leg_mm, 0), int(r.shifts), _number(100 * r.scoring_rate, 0, " %"),
                                _number(r.expected_reward, 2)] for r in values.sort_values("leg_mm").itertuples()]),
              "", "</details>", ""]

    # Experiment 1.
    lines += [f"## Experiment 1: ball 30 mm left (Fig. 5)", "",
              "![Fig. 5](fig5_cumulative_reward_fixed_ball.png)", ""]
    rows = []
    for name in names:
        mean, lower, upper = _curve_end(curves_fixed, name)
        learned_episodes = learned.loc[learned["algorithm"] == name, "episode"]
        n_learned = int(learned_episodes.notna().sum())
        median = float(learned_episodes.median()) if n_learned else math.nan
        count = counts.loc[name] if name in counts.index else None
        paper_count = PAPER["final_best"].get(name)
        rows.append([name, f"{mean:.1f} [{lower:.1f}, {upper:.1f}]", _number(median, 0) + f" ({n_learned}/{sizes.trials} trials)",
                     "—", f"{paper_count}/{PAPER['trials']}" if paper_count is not None else "—",
                     f"{int(count['best'])}/{int(count['trials'])}" if count is not None else "—"])
    lines += [_markdown_table(
        [f"Algorithm", f"Measured: cumulative reward at episode {sizes.episodes_fixed} (mean [95 % band])",
         "Measured: episode learned (median)", "Paper: cumulative reward", "Paper: final policy one of the two best",
         f"Measured: final policy one of the two best ({', '.join(f'{leg:g}' for leg in best_legs)} mm)"], rows), ""]
    lines += [f"*Episode learned*: the first episode that starts a run of 10 in which at least 8 kick from one of "
              f"the two best leg positions. *Final policy*: the leg position a trial kicks from most often in its "
              f"last {last_fixed} episodes.", ""]
    lines += _final_policy_section(policies, values, analysis.kick_outcomes(fixed_table, PAPER["fixed_ball_mm"]),
                                   best_legs, names, last_fixed, _n_states_seen(fixed_table, PAPER["fixed_ball_mm"]))
    rl_learned = learned.loc[learned["algorithm"] == "RL-DT", "episode"]
    rl_median = float(rl_learned.median()) if rl_learned.notna().any() else math.nan
    claims.append(["RL-DT learns the fixed-ball task within the first 5-10 episodes", "5-10",
                   f"median episode {_number(rl_median, 0)}", _verdict(math.isfinite(rl_median) and rl_median <= 10)])

    rows = []
    for other in ("R-MAX", "Q-LEARNING"):
        if other not in names:
            continue
        first, last = _window_ahead(fixed, "RL-DT", other, alpha)
        pair = _pair(comparison_fixed, "RL-DT", other)
        same_from = float(pair["same_from"]) if pair is not None else math.nan
        paper_same = str(PAPER["rmax_same_from"]) if other == "R-MAX" else "—"
        rows.append([f"RL-DT vs {other}", f"{PAPER['window'][0]}-{PAPER['window'][1]}",
                     f"{_episode(first)}-{_episode(last)}" if math.isfinite(first) else "none",
                     paper_same, ("never differed" if pair is not None and pair["n_significant"] == 0 else
                                  _episode(same_from) if math.isfinite(same_from) else f"still differs at {sizes.episodes_fixed}"),
                     int(pair["n_significant"]) if pair is not None else "—"])
        claims.append([f"RL-DT has significantly more reward per episode than {other} early (p < .0005)",
                       f"episodes {PAPER['window'][0]}-{PAPER['window'][1]}",
                       f"episodes {_episode(first)}-{_episode(last)}" if math.isfinite(first) else "no such episode",
                       _verdict(math.isfinite(first) and first <= 10)])
        if other == "R-MAX":
            if not math.isfinite(first):
                caught_up, verdict = "RL-DT was never significantly ahead", None
            elif math.isfinite(same_from):
                caught_up, verdict = f"from episode {_episode(same_from)}", True
            else:
                caught_up, verdict = "still differs at the end", False
            claims.append(["R-MAX catches up: no longer significantly different from RL-DT", "from episode 35",
                           caught_up, _verdict(verdict)])
    rmax_q = _pair(comparison_fixed, "R-MAX", "Q-LEARNING")
    lines += ["Per-episode Welch t-tests of the reward per episode over trials, p < .0005:", "",
              _markdown_table(["Pair", "Paper: RL-DT ahead in episodes", "Measured: RL-DT ahead in episodes (longest run)",
                               "Paper: no longer different from episode", "Measured: no longer different from episode",
                               "Measured: episodes that differ"], rows), ""]
    if rmax_q is not None:
        lines += [f"(R-MAX vs Q-LEARNING, measured: {int(rmax_q['n_significant'])} episodes differ.)", ""]
    order = sorted(names, key=lambda n: -_curve_end(curves_fixed, n)[0])
    claims.append(["RL-DT has the highest cumulative reward, fixed ball", "RL-DT (section VIII)",
                   " > ".join(order), _verdict(order[0] == "RL-DT")])
    for name in names:
        if name in counts.index:
            share = counts.loc[name, "best"] / counts.loc[name, "trials"]
            paper_share = PAPER["final_best"][name] / PAPER["trials"]
            claims.append([f"{name}'s final policy is one of the two best", f"{PAPER['final_best'][name]}/30",
                           f"{int(counts.loc[name, 'best'])}/{int(counts.loc[name, 'trials'])}",
                           _verdict(abs(share - paper_share) <= SHARE_TOLERANCE)])

    # Experiment 2.
    lines += [f"## Experiment 2: random ball (Figs. 6 and 7)", "",
              f"Ball offsets drawn uniformly from the scoreable ranges of the kick table: "
              f"{', '.join(f'{a:g}-{b:g} mm' for a, b in scoreable)} (paper: {PAPER['scoreable']}).", "",
              "![Fig. 6](fig6_cumulative_reward_random_ball.png)", "",
              "![Fig. 7](fig7_scoring_by_ball_position.png)", ""]
    rows, no_shift_pct, hard_pct = [], {}, {}
    for name in names:
        mean, lower, upper = _curve_end(curves_random, name)
        rows_tail = tail[tail["algorithm"] == name]
        no_shift_rows = rows_tail[rows_tail["no_shift"]]
        hard_rows = rows_tail[rows_tail["hard"]]
        no_shift_pct[name] = 100 * (no_shift_rows["outcome"] == "goal").mean() if len(no_shift_rows) else math.nan
        hard_pct[name] = 100 * (hard_rows["outcome"] == "goal").mean() if len(hard_rows) else math.nan
        rows.append([name, f"{mean:.0f} [{lower:.0f}, {upper:.0f}]", _number(performance.loc[name, "scoring_pct"], 1, " %"),
                     _number(no_shift_pct[name], 1, " %"), _number(hard_pct[name], 1, " %"), "—"])
    lines += [_markdown_table(
        ["Algorithm", f"Measured: cumulative reward at episode {sizes.episodes_random} (mean [95 % band])",
         f"Measured: goals, last {last_random} episodes", "Measured: goals where no shift is needed",
         f"Measured: goals at {PAPER['hard_band_mm'][0]:g}-{PAPER['hard_band_mm'][1]:g} mm", "Paper: numbers"], rows), ""]
    n_no_shift = int((per_offset["best_shifts"] == 0).sum())
    lines += [f"*No shift needed*: ball offsets whose best policy (from the kick table) kicks at once "
              f"({n_no_shift} of {len(per_offset)} calibrated scoreable offsets). The paper gives Figs. 6 and 7 "
              "as plots only, so its column holds no numbers.", ""]
    order = sorted(names, key=lambda n: -_curve_end(curves_random, n)[0])
    claims.append(["RL-DT has the highest cumulative reward, random ball", "RL-DT", " > ".join(order),
                   _verdict(order[0] == "RL-DT")])
    if "Q-LEARNING" in names and "RL-DT" in names:
        q = curves_random[curves_random["algorithm"] == "Q-LEARNING"].set_index("episode")["mean"]
        r = curves_random[curves_random["algorithm"] == "RL-DT"].set_index("episode")["mean"]
        ahead = (q > r)
        q_ahead = ahead[ahead].index
        claims.append(["Q-LEARNING does well early with a random ball (ahead of RL-DT at first)", "yes (Fig. 6)",
                       f"ahead in {len(q_ahead)} episodes, last {int(q_ahead.max())}" if len(q_ahead) else "never ahead",
                       _verdict(len(q_ahead) > 0)])
        model_based = [no_shift_pct[n] for n in ("RL-DT", "R-MAX") if n in names]
        claims.append(["Q-LEARNING scores where no shift is needed (about as well as the model-based agents)", "yes (Fig. 7)",
                       f"{_number(no_shift_pct['Q-LEARNING'], 0, ' %')} vs {', '.join(_number(v, 0, ' %') for v in model_based)}",
                       _verdict(bool(model_based) and no_shift_pct["Q-LEARNING"] >= max(model_based) - 10)])
        hard_others = [hard_pct[n] for n in ("RL-DT", "R-MAX") if n in names]
        claims.append([f"Q-LEARNING fails at {PAPER['hard_band_mm'][0]:g}-{PAPER['hard_band_mm'][1]:g} mm, where the model-based agents score",
                       "yes (Fig. 7)", f"{_number(hard_pct['Q-LEARNING'], 0, ' %')} vs {', '.join(_number(v, 0, ' %') for v in hard_others)}",
                       _verdict(bool(hard_others) and hard_pct["Q-LEARNING"] < min(hard_others))])
    if "R-MAX" in names:
        claims.append(["RL-DT's final policy is better than R-MAX's (random ball)", "yes",
                       f"goals {performance.loc['RL-DT', 'scoring_pct']:.1f} % vs {performance.loc['R-MAX', 'scoring_pct']:.1f} %, "
                       f"reward/episode {performance.loc['RL-DT', 'mean_reward']:.2f} vs {performance.loc['R-MAX', 'mean_reward']:.2f}",
                       _verdict(performance.loc["RL-DT", "mean_reward"] > performance.loc["R-MAX", "mean_reward"])])

    # Fig. 8.
    lines += ["## Fig. 8: RL-DT in the simulator and on the real robot", "",
              "![Fig. 8](fig8_simulator_and_robot.png)", ""]
    mean, lower, upper = _curve_end(curves_fixed, "RL-DT")
    lines += [f"Measured: RL-DT's cumulative reward averaged over {sizes.trials} simulator trials reaches "
              f"{mean:.1f} [{lower:.1f}, {upper:.1f}] at episode {sizes.episodes_fixed} (experiment 1)."]
    if robot is not None and not robot.empty:
        first_trial = robot[robot["trial"] == robot["trial"].iloc[0]]
        n_robot = len(first_trial)
        robot_total = float(first_trial["reward"].sum())
        # The simulator's trials over the same number of episodes as the robot's.
        compared = min(n_robot, sizes.episodes_fixed)
        simulator = fixed[(fixed["algorithm"] == "RL-DT") & (fixed["episode"] <= compared)]
        totals = simulator.groupby("trial")["reward"].sum()
        low, high = np.percentile(totals, [2.5, 97.5])
        lines += [f"Measured: the real robot's trial ({n_robot} episodes) ends at {robot_total:.1f}; over their first "
                  f"{compared} episodes the simulator's trials reach {low:.1f} to {high:.1f} (2.5-97.5 percentile)."]
        claims.append(["RL-DT on the real robot is very similar to the simulator", "yes (Fig. 8)",
                       f"robot {robot_total:.0f} after {n_robot} episodes, simulator trials {low:.0f} to {high:.0f}",
                       _verdict(n_robot <= sizes.episodes_fixed and low <= robot_total <= high)])
    else:
        lines += ["No real-robot log was given (`--robot-log PATH`, the hardware driver's episode CSV): only the "
                  "simulator half is drawn."]
    lines += [""]

    lines += _claims_section(claims, run)
    lines += ["## Files", "",
              "`experiment1/`, `experiment2/`: one CSV per algorithm and trial (the tidy results table); "
              "`tables/`: the analysis tables behind this report; `fig*.png`: the figures; `timings.json`: run times.", ""]
    return "\n".join(lines), timings


def _n_states_seen(table, offset_mm: float) -> int:
    """How many distinct states (ball bin, leg bin) the robot can be in at one ball offset of the table."""
    i = table.offset_index(offset_mm)
    stood = table.ball_bins[i].sum(axis=1) > 0  # leg positions the robot stood at upright
    states = {(int(b), int(table.leg_bins[j])) for j in np.flatnonzero(stood)
              for b in np.flatnonzero(table.ball_bins[i, j])}
    return len(states)


def _final_policy_section(policies: pd.DataFrame, values: pd.DataFrame, outcomes: pd.DataFrame, best_legs, names,
                          last: int, n_states: int | None = None) -> list[str]:
    """Where each algorithm's trials kick from at the end, beside what each position is worth, and why RL-DT stops where it does."""
    from rldt_course.agents.rldt import EXPLORE_THRESHOLD
    from rldt_course.envs.penalty_kick import GOAL_REWARD

    kicked = policies.dropna(subset=["leg_mm"])
    legs = sorted(set(kicked["leg_mm"].round(6)))
    if not legs:
        return []
    by_leg = values.set_index(values["leg_mm"].round(6))
    rows = []
    for leg in legs:
        row = [f"{leg:g}" + (" (best two)" if np.isclose(leg, best_legs).any() else "")]
        if leg in by_leg.index:
            rate = float(by_leg.loc[leg, "scoring_rate"])
            row += [f"{int(by_leg.loc[leg, 'shifts']):+d}", _number(100 * rate, 1, " %"),
                    _number(by_leg.loc[leg, "expected_reward"], 2)]
        else:
            row += ["—", "—", "—"]
        row += [int(((kicked["algorithm"] == name) & np.isclose(kicked["leg_mm"], leg)).sum()) for name in names]
        rows.append(row)
    lines = [f"Final policies: how many trials kick from each leg position in their last {last} episodes.", "",
             _markdown_table(["leg (mm)", "shifts", "scoring (table)", "reward/episode (table)", *names], rows), ""]
    # RL-DT explores only until its model predicts a reward of 40 % of Rmax is reachable (section IV).
    # A kick's expected one-step reward, from the table, tells which positions are good enough to stop at.
    threshold = EXPLORE_THRESHOLD * GOAL_REWARD  # GOAL_REWARD is the task's Rmax
    kick_value = analysis.kick_values(outcomes).rename(index=lambda leg: round(leg, 6))
    settled = kicked[(kicked["algorithm"] == "RL-DT") & ~kicked["best"]]
    notes = []
    for leg, group in settled.groupby(settled["leg_mm"].round(6)):
        if leg not in by_leg.index or leg not in kick_value.index:
            continue
        row = by_leg.loc[leg]
        kick_reward = float(kick_value.loc[leg])  # the expected reward of one KICK from there
        if kick_reward >= threshold:
            notes.append(f"{len(group)} RL-DT trial(s) settled at {leg:g} mm ({int(row['shifts']):+d} shifts, scoring "
                         f"{100 * row['scoring_rate']:.1f} %): a kick there is expected to give {kick_reward:.1f}, above "
                         f"RL-DT's exploration threshold of {100 * EXPLORE_THRESHOLD:g} % of Rmax ({threshold:g}), so once its model has learned "
                         "that, CHECK-POLICY switches to exploitation and the better positions beyond it stay unexplored "
                         "(section IV: \"it may stop exploring before it has found the optimal policy\").")
    if n_states:
        notes.append(f"The robot can be in {n_states} states here (ball bin, leg bin): {3 * n_states} state-actions. "
                     f"R-MAX with M = 1 tries each of them once, and each KICK it tries ends an episode, so it explores "
                     f"for at least {n_states} episodes; with more states (a ball seen in more camera bins) it explores longer.")
    start = values[values["shifts"] == 0]
    if not start.empty:
        notes.append(f"Kicking at once (no shift) scores {100 * float(start['scoring_rate'].iloc[0]):.1f} % here, "
                     f"{float(start['expected_reward'].iloc[0]):.2f} per episode: the kicks every agent tries first, "
                     "before it has learned anything, already score that often.")
    return lines + [f"- {note}" for note in notes] + ([""] if notes else [])


def _claims_section(claims: list[list], run: dict) -> list[str]:
    lines = ["## The paper's claims, checked", "",
             _markdown_table(["Claim", "Paper", "Measured", "Verdict"], claims), ""]
    differing = [claim[0] for claim in claims if claim[3] == _verdict(False)]
    if differing:
        lines += ["Where this run differs from the paper:", ""] + [f"- {claim}" for claim in differing] + [""]
        if run["quick"]:
            lines += ["This was a quick run; some differences may come from its small sizes. Rerun without `--quick`.", ""]
    else:
        lines += ["Every checked claim agrees with the paper.", ""]
    lines += ["Set-up differences that can move these numbers: the paper used the Webots simulator (ODE) with the "
              "real Nao's kick engine; this package uses a PyBullet Nao built from primitive shapes, sampled through "
              "a calibrated kick table, so leg positions, scoring rates and scoreable ball offsets are this "
              "physics' own, not the paper's. Constants the paper does not state (R-MAX's M, the episode step "
              "limit) use this package's defaults.", ""]
    return lines


# --- the gridworld demonstration ---------------------------------------------------------------------------


def _reproduce_gridworld(run: dict, options: dict) -> tuple[str, dict]:
    import gymnasium as gym

    sizes: Sizes = run["sizes"]
    out_dir: Path = run["out_dir"]
    timings: dict = {}
    results = _run_experiment(timings, "gridworld", _agents(), GRIDWORLD_ID, n_episodes=sizes.episodes_fixed,
                              out_dir=out_dir / "gridworld", **options)
    env = gym.make(GRIDWORLD_ID, disable_env_checker=True).unwrapped
    optimal = env.optimal_return()
    curves = analysis.cumulative_reward(results)
    comparison = analysis.compare_pairs(results, analysis.PAPER_ALPHA)
    learned = analysis.learning_episodes(results, lambda rows: rows["reward"] >= optimal - 1e-9, window=5, share=1.0)
    tables_dir = out_dir / "tables"
    tables_dir.mkdir(exist_ok=True)
    curves.to_csv(tables_dir / "cumulative_reward_gridworld.csv", index=False)
    comparison.to_csv(tables_dir / "significance_gridworld.csv", index=False)
    figures.save_figure(figures.plot_cumulative_reward(results, title=f"Fig. 2 gridworld ({sizes.trials} trials)"),
                        out_dir / "gridworld_cumulative_reward.png")

    names = [name for name in ALGORITHMS if name in set(results["algorithm"])]
    lines = _header(run, "The three agents on the Fig. 2 gridworld (a demonstration of the pipeline)",
                    f"Sizes: {sizes.trials} trials x {sizes.episodes_fixed} episodes per algorithm.")
    lines += ["The paper uses this gridworld only to illustrate the decision tree of Fig. 2 and reports no "
              "learning numbers for it, so the **Paper** columns are empty; `--env table` runs the paper's experiments.", "",
              "![gridworld](gridworld_cumulative_reward.png)", ""]
    rows = []
    for name in names:
        mean, lower, upper = _curve_end(curves, name)
        episodes = learned.loc[learned["algorithm"] == name, "episode"]
        median = float(episodes.median()) if episodes.notna().any() else math.nan
        rows.append([name, f"{mean:.1f} [{lower:.1f}, {upper:.1f}]",
                     f"{_number(median, 0)} ({int(episodes.notna().sum())}/{sizes.trials} trials)", "—"])
    lines += [_markdown_table(["Algorithm", f"Measured: cumulative reward at episode {sizes.episodes_fixed} (mean [95 % band])",
                               f"Measured: episode from which the return is optimal ({optimal:g}), median", "Paper"], rows), ""]
    rows = [[f"{r.algorithm_a} vs {r.algorithm_b}", r.n_significant,
             f"{_episode(r.window_first)}-{_episode(r.window_last)} ({r.window_better} ahead)" if r.window_better else "none",
             _episode(r.same_from) if math.isfinite(r.same_from) else "still differs", "—"] for r in comparison.itertuples()]
    lines += [_markdown_table(["Pair", "Measured: episodes that differ (p < .0005)", "Measured: longest run",
                               "Measured: no longer different from episode", "Paper"], rows), ""]
    order = sorted(names, key=lambda n: -_curve_end(curves, n)[0])
    claims = [["RL-DT accrues the highest cumulative reward (section VIII, of its experiments)", "RL-DT",
               " > ".join(order), _verdict(order[0] == "RL-DT")]]
    lines += ["## The paper's claims, checked", "", _markdown_table(["Claim", "Paper", "Measured", "Verdict"], claims), ""]
    return "\n".join(lines), timings
