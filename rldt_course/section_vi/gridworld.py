"""The three stages on the Fig. 2 gridworld: a demonstration of the pipeline on the three agents.

The paper uses this gridworld only to illustrate the decision tree of Fig. 2 and reports no
learning numbers for it, so the report's **Paper** columns stay empty.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import gymnasium as gym
import pandas as pd

from rldt_course import analysis, figures
from rldt_course.experiments import load_results
from rldt_course.section_vi import config, render
from rldt_course.section_vi.analyse import records
from rldt_course.section_vi.run import run_agents, write_setup

FOLDER = "gridworld"


def run_gridworld(setup, out_dir: Path, *, n_jobs: int = -1, progress: bool = True) -> dict:
    """Run the three agents on the gridworld into ``out_dir/gridworld``; returns the timings."""
    write_setup(setup, out_dir)
    timings: dict = {}
    run_agents(config.agents(setup.known_threshold), config.GRIDWORLD_ID, n_trials=setup.sizes.trials,
               n_episodes=setup.sizes.episodes_fixed, seed=setup.seed, n_jobs=n_jobs, progress=progress,
               out_dir=Path(out_dir) / FOLDER, timings=timings, timing_name="gridworld")
    return timings


def analyse_gridworld(setup, out_dir: Path) -> dict:
    """Cumulative reward, the pairs' significance and the episode the optimal return is reached from."""
    results = load_results(Path(out_dir) / FOLDER)
    names = [agent.name for agent in config.agents(setup.known_threshold)]
    results = results[results["trial"] < setup.sizes.trials]
    results = pd.concat([results[results["algorithm"] == name] for name in names], ignore_index=True)
    optimal = gym.make(config.GRIDWORLD_ID, disable_env_checker=True).unwrapped.optimal_return()
    curves = analysis.cumulative_reward(results)
    learned = analysis.learning_episodes(results, lambda rows: rows["reward"] >= optimal - 1e-9, window=5, share=1.0)
    summaries = {}
    for name in names:
        end = curves[curves["algorithm"] == name].iloc[-1]
        episodes = learned.loc[learned["algorithm"] == name, "episode"]
        summaries[name] = {"mean": float(end["mean"]), "lower": float(end["lower"]), "upper": float(end["upper"]),
                           "learned_median": float(episodes.median()) if episodes.notna().any() else None,
                           "n_learned": int(episodes.notna().sum()), "n_trials": int(setup.sizes.trials)}
    order = sorted(summaries, key=lambda name: -summaries[name]["mean"])
    claims = [{"claim": "RL-DT accrues the highest cumulative reward (section VIII, of its experiments)",
               "paper": "RL-DT", "measured": " > ".join(order), "agrees": order[0] == "RL-DT", "reason": None}]
    return {"setup": json.loads(json.dumps(asdict(setup))), "optimal": float(optimal), "summaries": summaries,
            "curves": records(curves), "comparison": records(analysis.compare_pairs(results, analysis.PAPER_ALPHA)),
            "claims": claims}


TABLES = {"cumulative_reward_gridworld.csv": ("curves",), "significance_gridworld.csv": ("comparison",)}


def render_gridworld(numbers: dict) -> str:
    """``report.md`` of the gridworld demonstration, from its numbers."""
    setup, sizes = numbers["setup"], numbers["setup"]["sizes"]
    lines = render.header(setup, "The three agents on the Fig. 2 gridworld (a demonstration of the pipeline)",
                          f"Sizes: {sizes['trials']} trials x {sizes['episodes_fixed']} episodes per algorithm.")
    lines += ["The paper uses this gridworld only to illustrate the decision tree of Fig. 2 and reports no "
              "learning numbers for it, so the **Paper** columns are empty; `--env table` runs the paper's experiments.", "",
              "![gridworld](gridworld_cumulative_reward.png)", ""]
    rows = [[name + (f" (M = {setup['known_threshold']})" if name == "R-MAX" else ""), render.band(s), f"{render.number(s['learned_median'], 0)} ({s['n_learned']}/{s['n_trials']} trials)", "—"]
            for name, s in numbers["summaries"].items()]
    lines += [render.markdown_table(
        ["Algorithm", f"Measured: cumulative reward at episode {sizes['episodes_fixed']} (mean [95 % band])",
         f"Measured: episode from which the return is optimal ({numbers['optimal']:g}), median", "Paper"], rows), ""]
    rows = [[f"{r['algorithm_a']} vs {r['algorithm_b']}", r["n_significant"],
             f"{render.episode(r['window_first'])}-{render.episode(r['window_last'])} ({r['window_better']} ahead)"
             if r["window_better"] else "none",
             render.episode(r["same_from"]) if r["same_from"] is not None else "still differs", "—"]
            for r in numbers["comparison"]]
    lines += [render.markdown_table(["Pair", "Measured: episodes that differ (p < .0005)", "Measured: longest run",
                                     "Measured: no longer different from episode", "Paper"], rows), ""]
    claims = [[c["claim"], c["paper"], c["measured"], render.verdict(c["agrees"])] for c in numbers["claims"]]
    lines += ["## The paper's claims, checked", "", render.markdown_table(["Claim", "Paper", "Measured", "Verdict"], claims), ""]
    return "\n".join(lines)


def draw_gridworld_figures(numbers: dict, out_dir: Path) -> None:
    trials = numbers["setup"]["sizes"]["trials"]
    figure = figures.plot_cumulative_reward(pd.DataFrame(numbers["curves"]), title=f"Fig. 2 gridworld ({trials} trials)")
    figures.save_figure(figure, Path(out_dir) / "gridworld_cumulative_reward.png")
