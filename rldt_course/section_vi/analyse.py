"""Stage 2, analyse: the numbers of section VI, from the results on disk and the kick tables.

Each ``*_numbers`` function takes one experiment's results table (and the task's numbers) and
returns a plain dict of numbers and records, the form ``numbers.json`` keeps, so the render stage
can be rerun from that file alone.  Notebook 8 calls the same functions on its own runs.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from rldt_course import analysis
from rldt_course.section_vi import config
from rldt_course.section_vi.config import PAPER


def records(frame: pd.DataFrame) -> list[dict]:
    """A table as a list of rows (plain Python values), the form the numbers keep tables in."""
    return json.loads(frame.to_json(orient="records", double_precision=15))


def _finite(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


# --- the task: what the kick table says -------------------------------------------------------------------


def experiment_1_values(table=config.EXPERIMENT_1_TABLE) -> pd.DataFrame:
    """The value of every "shift k times, then kick" policy of experiment 1 (ball 30 mm left), best first.

    ``table`` is a shipped table's name, a path or a loaded table; notebooks 6, 8 and 9 and the report
    all take experiment 1's best policies from here.
    """
    from rldt_course.envs.kick_table import KickTable, load_kick_table

    table = table if isinstance(table, KickTable) else load_kick_table(table)
    start_leg_mm = float(table.foot_shifts_mm[table.start_index])
    return analysis.policy_values(analysis.kick_outcomes(table, PAPER["fixed_ball_mm"]), start_leg_mm)


def n_states_seen(table, offset_mm: float) -> int:
    """How many distinct states (ball bin, leg bin) the robot can be in at one ball offset of the table."""
    i = table.offset_index(offset_mm)
    stood = table.ball_bins[i].sum(axis=1) > 0  # leg positions the robot stood at upright
    states = {(int(b), int(table.leg_bins[j])) for j in np.flatnonzero(stood)
              for b in np.flatnonzero(table.ball_bins[i, j])}
    return len(states)


def task_numbers(fixed_table: str, random_table: str) -> dict:
    """The task as calibrated: policy values at 30 mm, the best two leg positions, what one kick is worth."""
    from rldt_course.envs.kick_table import kick_table_path, load_kick_table

    fixed, big = load_kick_table(fixed_table), load_kick_table(random_table)
    offset = PAPER["fixed_ball_mm"]
    outcomes = analysis.kick_outcomes(fixed, offset)
    values = experiment_1_values(fixed)
    kick_value = analysis.kick_values(outcomes)
    return {
        "fixed_table": kick_table_path(fixed_table).name, "random_table": kick_table_path(random_table).name,
        "fixed_jitter_mm": fixed.metadata.get("ball_jitter_mm"), "random_jitter_mm": big.metadata.get("ball_jitter_mm"),
        "kicks_at_30": int(fixed.kicks[fixed.offset_index(offset)].max()),
        "start_leg_mm": float(fixed.foot_shifts_mm[fixed.start_index]),
        "random_start_leg_mm": float(big.foot_shifts_mm[big.start_index]),
        "values": records(values), "best_legs": analysis.best_leg_positions(values, 2),
        "kick_values": [{"leg_mm": float(leg), "kick_value": float(v)} for leg, v in kick_value.items()],
        "n_states": n_states_seen(fixed, offset),
    }


# --- experiment 1 and the M sweep ------------------------------------------------------------------------


def _nearest(grid: np.ndarray, values: np.ndarray) -> np.ndarray:
    return grid[np.abs(values[:, None] - grid[None, :]).argmin(axis=1)]


def snap_to_legs(results: pd.DataFrame, task: dict) -> pd.DataFrame:
    """The results with each final leg position snapped to the nearest calibrated one (the physics env's are measured)."""
    legs = np.array([row["leg_mm"] for row in task["values"]], dtype=float)
    legs.sort()
    return results.assign(final_leg_mm=_nearest(legs, results["final_leg_mm"].to_numpy(dtype=float)))


def final_policy_last(n_episodes: int) -> int:
    """The episodes a trial's final policy is read from: its last 10 (fewer in a short run)."""
    return min(10, max(1, n_episodes // 2))


def _learned(results: pd.DataFrame, best_legs) -> pd.DataFrame:
    # Learned: the first episode of a run of 10 in which at least 8 kick from one of the two best positions.
    best = np.asarray(best_legs, dtype=float)[None, :]
    return analysis.learning_episodes(
        results, lambda rows: rows["outcome"].isin(analysis.KICKED)
        & np.isclose(rows["final_leg_mm"].to_numpy()[:, None], best).any(axis=1), window=10, share=0.8)


def agent_summaries(results: pd.DataFrame, task: dict) -> tuple[dict, pd.DataFrame, pd.DataFrame]:
    """Per algorithm: cumulative reward at the last episode (mean, 95 % band), the episode learned, the final policies.

    Returns the summaries by name, the final-policy table and the learned table.
    """
    last = final_policy_last(int(results["episode"].max()))
    curves = analysis.cumulative_reward(results)
    policies = analysis.final_policies(results, task["best_legs"], last=last)
    learned = _learned(results, task["best_legs"])
    summaries = {}
    for name in analysis.algorithms_in(results):
        end = curves[curves["algorithm"] == name].iloc[-1]
        episodes = learned.loc[learned["algorithm"] == name, "episode"]
        mine = policies[policies["algorithm"] == name]
        kicked = mine.dropna(subset=["leg_mm"])
        totals = results[results["algorithm"] == name].groupby("trial")["reward"].sum()
        found = totals[mine.set_index("trial")["best"].reindex(totals.index).fillna(False).astype(bool)]
        summaries[name] = {
            "mean": float(end["mean"]), "lower": float(end["lower"]), "upper": float(end["upper"]),
            "learned_median": _finite(episodes.median()) if episodes.notna().any() else None,
            "n_learned": int(episodes.notna().sum()), "n_trials": int(len(mine)), "best": int(mine["best"].sum()),
            "where": {f"{leg:g}": int(n) for leg, n in kicked["leg_mm"].round(6).value_counts().sort_index().items()},
            "found_best_mean": _finite(found.mean()) if len(found) else None,
            "found_best_range": [float(found.min()), float(found.max())] if len(found) else None,
            "total_range": [float(totals.min()), float(totals.max())],
        }
    return summaries, policies, learned


def _window_ahead(results: pd.DataFrame, leader: str, other: str) -> tuple[float | None, float | None]:
    """The longest run of episodes where ``leader`` has significantly more reward than ``other``."""
    significance = analysis.per_episode_significance(results, analysis.PAPER_ALPHA, pairs=[(leader, other)])
    windows = analysis.significance_windows(significance)
    windows = windows[windows["better"] == leader]
    if windows.empty:
        return None, None
    longest = windows.sort_values(["n_episodes", "first"], ascending=[False, True]).iloc[0]
    return float(longest["first"]), float(longest["last"])


def _pair(comparison: pd.DataFrame, first: str, second: str) -> pd.Series | None:
    rows = comparison[((comparison["algorithm_a"] == first) & (comparison["algorithm_b"] == second))
                      | ((comparison["algorithm_a"] == second) & (comparison["algorithm_b"] == first))]
    return None if rows.empty else rows.iloc[0]


def experiment_1_numbers(results: pd.DataFrame, task: dict) -> dict:
    """Experiment 1: per-agent summaries, where RL-DT is significantly ahead, and the final policies."""
    results = snap_to_legs(results, task)
    summaries, policies, learned = agent_summaries(results, task)
    comparison = analysis.compare_pairs(results, analysis.PAPER_ALPHA)
    pairs = {}
    for other in ("R-MAX", "Q-LEARNING"):
        pair = _pair(comparison, "RL-DT", other)
        if pair is None:
            continue
        first, last = _window_ahead(results, "RL-DT", other)
        pairs[other] = {"first": first, "last": last, "same_from": _finite(pair["same_from"]),
                        "n_significant": int(pair["n_significant"])}
    rmax_q = _pair(comparison, "R-MAX", "Q-LEARNING")
    return {
        "episodes": int(results["episode"].max()), "last": final_policy_last(int(results["episode"].max())),
        "summaries": summaries, "pairs": pairs,
        "rmax_q_n_significant": int(rmax_q["n_significant"]) if rmax_q is not None else None,
        "curves": records(analysis.cumulative_reward(results)), "comparison": records(comparison),
        "policies": records(policies), "learned": records(learned),
    }


def m_sweep_numbers(results: pd.DataFrame, task: dict, default: int = config.RMAX_KNOWN_THRESHOLD) -> dict:
    """The M sweep: experiment 1's summary for R-MAX at every M, and what the table says each M must explore."""
    results = snap_to_legs(results, task)
    summaries, _, _ = agent_summaries(results, task)
    rows = []
    for m in sorted({int(name.split("= ")[1].rstrip(")")) for name in summaries}):
        row = dict(summaries[config.m_sweep_label(m)], known_threshold=m)
        # Every KICK ends an episode: R-MAX needs M episodes per state it can kick from before all are known.
        row["kick_episodes_to_know"] = m * task["n_states"]
        row["write_off_chance"] = config.write_off_chance(m)  # the paper's best position (85 %)
        row["write_off_here"] = config.write_off_chance(m, 1.0 - task["values"][0]["scoring_rate"])  # ours
        rows.append(row)
    return {"rows": rows, "default": int(default), "smallest_reliable_m": config.smallest_reliable_m(), "episodes": int(results["episode"].max()),
            "n_trials": int(results["trial"].nunique()), "curves": records(analysis.cumulative_reward(results))}


# --- experiment 2 ------------------------------------------------------------------------------------------


def best_policy_per_offset(table, offsets) -> pd.DataFrame:
    """The best policy at each ball offset, from the kick table (what a perfect learner would do)."""
    start_leg_mm = float(table.foot_shifts_mm[table.start_index])
    rows = []
    for offset in offsets:
        best = analysis.policy_values(analysis.kick_outcomes(table, offset), start_leg_mm).iloc[0]
        rows.append({"offset_mm": float(offset), "best_leg_mm": best["leg_mm"], "best_shifts": int(best["shifts"]),
                     "best_scoring_pct": 100 * best["scoring_rate"], "best_expected_reward": best["expected_reward"]})
    return pd.DataFrame(rows)


def _scoreable(random_table: str) -> tuple[list, pd.DataFrame]:
    """The table env's scoreable ranges and the best policy at every calibrated offset inside them."""
    import gymnasium as gym

    from rldt_course.envs.kick_table import load_kick_table

    table = load_kick_table(random_table)
    ranges = [tuple(map(float, r)) for r in
              gym.make(config.ENVIRONMENTS["table"], disable_env_checker=True, table=table).unwrapped.scoreable_ranges]
    grid = table.offsets_mm.astype(float)
    inside = np.zeros(len(grid), dtype=bool)
    for low, high in ranges:
        inside |= (grid >= low - 1e-9) & (grid <= high + 1e-9)
    return ranges, best_policy_per_offset(table, grid[inside])


def _goal_pct(rows: pd.DataFrame) -> float | None:
    return float(100 * (rows["outcome"] == "goal").mean()) if len(rows) else None


def experiment_2_numbers(results: pd.DataFrame, random_table: str) -> dict:
    """Experiment 2: cumulative reward, goals per ball position, where no shift is needed and at 74-84 mm."""
    last = min(200, max(1, int(results["episode"].max()) // 2))
    ranges, per_offset = _scoreable(random_table)
    tail = results.sort_values(["algorithm", "trial", "episode"]).groupby(["algorithm", "trial"]).tail(last)
    nearest = _nearest(per_offset["offset_mm"].to_numpy(), tail["ball_offset_mm"].to_numpy(dtype=float))
    no_shift = per_offset.set_index("offset_mm")["best_shifts"].reindex(nearest).to_numpy() == 0
    low, high = PAPER["hard_band_mm"]
    hard = (tail["ball_offset_mm"] >= low) & (tail["ball_offset_mm"] <= high)
    curves = analysis.cumulative_reward(results)
    performance = analysis.final_performance(results, last).set_index("algorithm")
    by_episode = curves.pivot(index="episode", columns="algorithm", values="mean")
    # Episodes that ended neither in a kick nor in a fall were cut at the env's step limit.
    cut = ~results["outcome"].isin((*analysis.KICKED, "fall"))
    summaries = {}
    for name in analysis.algorithms_in(results):
        end = curves[curves["algorithm"] == name].iloc[-1]
        mine = tail["algorithm"] == name
        summaries[name] = {"mean": float(end["mean"]), "lower": float(end["lower"]), "upper": float(end["upper"]),
                           "cut_pct": float(100 * cut[results["algorithm"] == name].mean()),
                           "mean_steps": float(results.loc[results["algorithm"] == name, "steps"].mean()),
                           "scoring_pct": float(performance.loc[name, "scoring_pct"]),
                           "mean_reward": float(performance.loc[name, "mean_reward"]),
                           "no_shift_pct": _goal_pct(tail[mine & no_shift]), "hard_pct": _goal_pct(tail[mine & hard])}
    q_ahead = []
    if {"Q-LEARNING", "RL-DT"} <= set(by_episode.columns):
        q_ahead = [int(e) for e in by_episode.index[by_episode["Q-LEARNING"] > by_episode["RL-DT"]]]
    return {
        "episodes": int(results["episode"].max()), "last": last, "ranges": ranges,
        "gaps": [(ranges[k][1], ranges[k + 1][0]) for k in range(len(ranges) - 1)],
        "n_no_shift_offsets": int((per_offset["best_shifts"] == 0).sum()), "n_offsets": int(len(per_offset)),
        "summaries": summaries, "q_ahead": q_ahead, "curves": records(curves), "per_offset": records(per_offset),
        "scoring": records(analysis.scoring_by_ball_position(results, last=last, bin_mm=4.0)),
    }


# --- Fig. 8 --------------------------------------------------------------------------------------------------


def fig8_numbers(fixed: pd.DataFrame, robot: pd.DataFrame | None) -> dict:
    """RL-DT's simulator average of experiment 1 and, if given, a real robot's trial over as many episodes."""
    rl_dt = fixed[fixed["algorithm"] == "RL-DT"]
    curve = analysis.cumulative_reward(rl_dt)
    numbers = {"curve": records(curve), "episodes": int(rl_dt["episode"].max()),
               "n_trials": int(rl_dt["trial"].nunique()), "robot": None}
    if robot is not None and not robot.empty:
        first_trial = robot[robot["trial"] == robot["trial"].iloc[0]].sort_values("episode")
        compared = min(len(first_trial), numbers["episodes"])
        totals = rl_dt[rl_dt["episode"] <= compared].groupby("trial")["reward"].sum()
        low, high = np.percentile(totals, [2.5, 97.5])
        numbers["robot"] = {
            "trial": int(first_trial["trial"].iloc[0]), "n_episodes": int(len(first_trial)),
            "total": float(first_trial["reward"].sum()), "compared": int(compared), "low": float(low), "high": float(high),
            # Drawn from episode 1, whatever the log counts from.
            "cumulative": [float(v) for v in first_trial["reward"].cumsum()],
        }
    return numbers


# --- the whole analysis ---------------------------------------------------------------------------------------


def analyse_penalty_kick(setup, results: dict[str, pd.DataFrame], robot: pd.DataFrame | None) -> dict:
    """Every number of the report, from the run's results (see :func:`rldt_course.section_vi.run.load_penalty_kick`)."""
    from rldt_course.section_vi import claims

    task = task_numbers(setup.fixed_table, setup.random_table)
    numbers = {
        "setup": json.loads(json.dumps(asdict(setup))),
        "task": task,
        "experiment_1": experiment_1_numbers(results["experiment_1"], task),
        "m_sweep": m_sweep_numbers(results["m_sweep"], task, setup.known_threshold),
        "experiment_2": experiment_2_numbers(results["experiment_2"], setup.random_table),
        "fig8": fig8_numbers(results["experiment_1"], robot),
    }
    numbers["claims"] = claims.all_claims(numbers)
    numbers["reasons"] = {**claims.experiment_1_reasons(task, numbers["experiment_1"], numbers["m_sweep"]),
                          **claims.experiment_2_reasons(numbers["experiment_2"])}
    return numbers


TABLES = {  # tables/*.csv: the analysis tables behind the report, for a reader's own plots
    "policy_values_30mm.csv": ("task", "values"),
    "cumulative_reward_experiment1.csv": ("experiment_1", "curves"),
    "significance_experiment1.csv": ("experiment_1", "comparison"),
    "final_policies_experiment1.csv": ("experiment_1", "policies"),
    "cumulative_reward_m_sweep.csv": ("m_sweep", "curves"),
    "cumulative_reward_experiment2.csv": ("experiment_2", "curves"),
    "best_policy_per_ball_offset.csv": ("experiment_2", "per_offset"),
    "scoring_by_ball_position_experiment2.csv": ("experiment_2", "scoring"),
}


def write_numbers(numbers: dict, out_dir: Path, tables: dict = TABLES) -> None:
    """``numbers.json`` (everything the render stage reads) and the analysis tables as CSVs."""
    out_dir = Path(out_dir)
    (out_dir / "numbers.json").write_text(json.dumps(numbers, indent=1) + "\n")
    (out_dir / "tables").mkdir(exist_ok=True)
    for name, keys in tables.items():
        table = numbers
        for key in keys:
            table = table[key]
        pd.DataFrame(table).to_csv(out_dir / "tables" / name, index=False)


def read_numbers(out_dir: Path) -> dict:
    path = Path(out_dir) / "numbers.json"
    if not path.is_file():
        raise FileNotFoundError(f"{out_dir} holds no numbers.json: analyse the results first (--stage analyse)")
    return json.loads(path.read_text())


# --- the best policy's sensitivity to the ball's place (section VI, the real robot) ---------------------------


def _mixed_rows(offsets: np.ndarray, offset: float) -> list[tuple[float, float]]:
    """The calibrated offsets the table env samples for ``offset``, with their weights (as :func:`analysis.kick_outcomes`)."""
    exact = np.flatnonzero(np.isclose(offsets, offset, atol=1e-6))
    if exact.size:
        return [(float(offsets[exact[0]]), 1.0)]
    upper = int(np.searchsorted(offsets, offset))
    share = (offset - offsets[upper - 1]) / (offsets[upper] - offsets[upper - 1])
    return [(float(offsets[upper - 1]), float(1.0 - share)), (float(offsets[upper]), float(share))]


def ball_sensitivity(best_leg_mm: float, shift_mm: float = 4.0,
                     tables=(config.EXPERIMENT_1_TABLE, config.EXPERIMENT_2_TABLE)) -> pd.DataFrame:
    """The scoring rate from ``best_leg_mm`` with the ball 30 mm left and ``shift_mm`` to either side.

    The paper: its best policy scored 85 %, and 65 % or 75 % with the ball 4 mm either way.  The rates
    come from the first of ``tables`` calibrated over that whole range of offsets.

    Returns
    -------
    pandas.DataFrame
        Columns ``ball_offset_mm, goals_pct`` (one kick from ``best_leg_mm``), ``table`` (its file),
        ``ball_jitter_mm`` (the table's placement noise), ``mixes`` (the calibrated offsets the
        table env samples for this offset, and their weights) and ``kicks`` (kicks behind the rate).
    """
    from rldt_course.envs.kick_table import kick_table_path, load_kick_table

    centre = PAPER["fixed_ball_mm"]
    wanted = (centre - shift_mm, centre, centre + shift_mm)
    for name in tables:
        table = load_kick_table(name)
        offsets = np.asarray(table.offsets_mm, dtype=float)
        if offsets[0] - 1e-9 <= wanted[0] and wanted[-1] <= offsets[-1] + 1e-9:
            break
    else:
        raise ValueError(f"none of the tables {list(tables)} is calibrated from {wanted[0]:g} to {wanted[-1]:g} mm")
    leg = int(np.flatnonzero(np.isclose(table.foot_shifts_mm, best_leg_mm))[0])
    rows = []
    for offset in wanted:
        outcomes = analysis.kick_outcomes(table, offset)
        mixes = _mixed_rows(offsets, offset)
        rows.append({"ball_offset_mm": offset, "goals_pct": 100 * float(outcomes["goal"].iloc[leg]),
                     "table": kick_table_path(name).name, "ball_jitter_mm": table.metadata.get("ball_jitter_mm"),
                     "mixes": " + ".join(f"{o:g} mm x {w:.2f}" for o, w in mixes),
                     "kicks": int(sum(table.kicks[table.offset_index(o), leg] for o, _ in mixes))})
    return pd.DataFrame(rows)
