"""Stage 3, render: ``report.md`` and the figures, from the numbers of the analyse stage alone.

Nothing here computes: every number comes from ``numbers.json`` (:mod:`~rldt_course.section_vi.analyse`),
every verdict and reason from :mod:`~rldt_course.section_vi.claims`; this module only puts them into
words, tables and pictures.  ``report.md`` holds no timings and no dates, so the same seed gives the
same report.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from rldt_course import figures
from rldt_course.envs.penalty_kick import DEFAULT_MAX_STEPS, MOVE_REWARD
from rldt_course.section_vi.config import ALGORITHMS, PAPER

# --- Markdown helpers ----------------------------------------------------------------------------------


def markdown_table(headers: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def number(value, digits: int = 1, suffix: str = "") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.{digits}f}{suffix}"


def episode(value) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return str(int(value))


def verdict(agrees: bool | None) -> str:
    return {True: "agrees", False: "**differs**", None: "—"}[agrees]


def band(summary: dict, digits: int = 1) -> str:
    return f"{summary['mean']:.{digits}f} [{summary['lower']:.{digits}f}, {summary['upper']:.{digits}f}]"


def header(setup: dict, title: str, sizes_text: str) -> list[str]:
    lines = [f"# {title}", "", f"Command: `{setup['command']}`  ",
             f"Environment: `{setup['env_id']}` (`--env {setup['env']}`), seed {setup['seed']}.  ", sizes_text, ""]
    if setup["quick"]:
        lines += [
            "> **Quick mode.** This run used fewer trials and episodes than the full run (see above), to finish",
            "> in about two minutes. With fewer trials, p < .0005 is harder to reach and the windows of",
            "> significance shrink" + ("" if setup["env"] == "gridworld" else
                                        "; the shorter random-ball run has not converged") + ".",
            "> Run without `--quick` for the paper's sizes.", ""]
    return lines + [
        "Columns headed **Paper** quote the paper's text (Hester, Quinlan and Stone, ICRA 2010, section VI);",
        "columns headed **Measured** come from this run. A dash means the paper gives no number (only a",
        "figure) or the quantity was not measured.", ""]


# --- the task and experiment 1 ----------------------------------------------------------------------------


def task_section(task: dict, setup: dict) -> list[str]:
    jitter, noise = task["fixed_jitter_mm"], task["random_jitter_mm"]
    placement = ("the ball placed exactly, without placement noise, as in the paper's simulator (\"every episode "
                 "began with this exact setup\")" if jitter == 0 else
                 f"the ball placed with {jitter:g} mm of noise" if jitter is not None else "the ball's placement noise not recorded")
    source = ("the kick table experiment 1 samples" if setup["env"] == "table" else
              "the fixed-ball kick table (this run kicked the PyBullet Nao itself, the ball placed exactly; "
              "the table is its calibration)")
    lines = ["## The task as calibrated: the best policies with the ball 30 mm left", "",
             f"Measured from {source}: `{task['fixed_table']}`, calibrated by kicking the PyBullet Nao "
             f"{task['kicks_at_30']} times from each leg position with {placement}. Every episode starts with the foot "
             f"{task['start_leg_mm']:g} mm from the hip; the expected reward per episode of 'shift k times, then kick' "
             "counts the -1 per MOVE, falls on the way, and the kick's outcome. "
             f"Experiment 2 samples `{task['random_table']}` (every ball offset, the ball placed by hand"
             + (f" with {noise:g} mm of noise" if noise else "") + ").", ""]
    rows = []
    for rank, key in enumerate(("best", "second")):
        paper, measured = PAPER[key], task["values"][rank]
        rows.append([("best" if rank == 0 else "second best"), paper["leg_mm"], paper["shifts"], f"{paper['scoring_pct']} %",
                     paper["expected_reward"], number(measured["leg_mm"], 0), int(measured["shifts"]),
                     number(100 * measured["scoring_rate"], 0, " %"), number(measured["expected_reward"], 2)])
    lines += [markdown_table(["Policy", "Paper: leg (mm)", "Paper: shifts", "Paper: scoring", "Paper: reward/episode",
                              "Measured: leg (mm)", "Measured: shifts", "Measured: scoring", "Measured: reward/episode"],
                             rows), ""]
    every = sorted(task["values"], key=lambda row: row["leg_mm"])
    return lines + ["<details><summary>Every policy at 30 mm (measured)</summary>", "",
                    markdown_table(["leg (mm)", "shifts", "scoring", "reward/episode"],
                                   [[number(r["leg_mm"], 0), int(r["shifts"]), number(100 * r["scoring_rate"], 0, " %"),
                                     number(r["expected_reward"], 2)] for r in every]), "", "</details>", ""]


def _names(summaries: dict) -> list[str]:
    return [name for name in ALGORITHMS if name in summaries]


def experiment_1_section(task: dict, numbers: dict, setup: dict) -> list[str]:
    lines = ["## Experiment 1: ball 30 mm left (Fig. 5)", "", "![Fig. 5](fig5_cumulative_reward_fixed_ball.png)", ""]
    rows, summaries = [], numbers["summaries"]
    for name in _names(summaries):
        s = summaries[name]
        paper_count = PAPER["final_best"].get(name)
        label = name + (f" (M = {setup['known_threshold']})" if name == "R-MAX" else "")
        rows.append([label, band(s), number(s["learned_median"], 0) + f" ({s['n_learned']}/{s['n_trials']} trials)", "—",
                     f"{paper_count}/{PAPER['trials']}" if paper_count is not None else "—", f"{s['best']}/{s['n_trials']}"])
    lines += [markdown_table(
        ["Algorithm", f"Measured: cumulative reward at episode {numbers['episodes']} (mean [95 % band])",
         "Measured: episode learned (median)", "Paper: cumulative reward", "Paper: final policy one of the two best",
         f"Measured: final policy one of the two best ({', '.join(f'{leg:g}' for leg in task['best_legs'])} mm)"], rows), ""]
    lines += [f"*Episode learned*: the first episode that starts a run of 10 in which at least 8 kick from one of "
              f"the two best leg positions. *Final policy*: the leg position a trial kicks from most often in its "
              f"last {numbers['last']} episodes.", ""]
    return lines


def final_policy_section(task: dict, numbers: dict) -> list[str]:
    """Where each algorithm's trials kick from at the end, beside what each position is worth."""
    summaries = numbers["summaries"]
    names = _names(summaries)
    legs = sorted({float(leg) for name in names for leg in summaries[name]["where"]})
    if not legs:
        return []
    by_leg = {round(row["leg_mm"], 6): row for row in task["values"]}
    rows = []
    for leg in legs:
        row = [f"{leg:g}" + (" (best two)" if any(math.isclose(leg, b) for b in task["best_legs"]) else "")]
        value = by_leg.get(round(leg, 6))
        row += (["—"] * 3 if value is None else [f"{int(value['shifts']):+d}", number(100 * value["scoring_rate"], 1, " %"),
                                                  number(value["expected_reward"], 2)])
        row += [summaries[name]["where"].get(f"{leg:g}", 0) for name in names]
        rows.append(row)
    return [f"Final policies: how many trials kick from each leg position in their last {numbers['last']} episodes.", "",
            markdown_table(["leg (mm)", "shifts", "scoring (table)", "reward/episode (table)", *names], rows), ""]


def significance_section(numbers: dict) -> list[str]:
    rows = []
    for other, pair in numbers["pairs"].items():
        same = ("never differed" if pair["n_significant"] == 0 else episode(pair["same_from"])
                if pair["same_from"] is not None else f"still differs at {numbers['episodes']}")
        rows.append([f"RL-DT vs {other}", f"{PAPER['window'][0]}-{PAPER['window'][1]}",
                     f"{episode(pair['first'])}-{episode(pair['last'])}" if pair["first"] is not None else "none",
                     str(PAPER["rmax_same_from"]) if other == "R-MAX" else "—", same, pair["n_significant"]])
    lines = ["Per-episode Welch t-tests of the reward per episode over trials, p < .0005:", "",
             markdown_table(["Pair", "Paper: RL-DT ahead in episodes", "Measured: RL-DT ahead in episodes (longest run)",
                             "Paper: no longer different from episode", "Measured: no longer different from episode",
                             "Measured: episodes that differ"], rows), ""]
    if numbers["rmax_q_n_significant"] is not None:
        lines += [f"(R-MAX vs Q-LEARNING, measured: {numbers['rmax_q_n_significant']} episodes differ.)", ""]
    return lines


# --- R-MAX's M ---------------------------------------------------------------------------------------------


def m_sweep_section(sweep: dict, task: dict) -> list[str]:
    """Experiment 1 for every M of the sweep, side by side, after the reasons the default was chosen for."""
    rows_by_m = {row["known_threshold"]: row for row in sweep["rows"]}
    chances = ", ".join(f"{100 * row['write_off_chance']:.2g} % for M = {m}" for m, row in rows_by_m.items())
    lines = [f"## R-MAX's M: experiment 1 for M in {{{', '.join(map(str, rows_by_m))}}}", "",
             "The paper does not give R-MAX's M (the visits after which a state-action is known). The comparison "
             f"above uses M = {sweep['default']}, chosen before any result was seen, for two reasons that depend only on "
             "the task (`rldt_course/section_vi/config.py`):", "",
             f"1. M = 1 treats one stochastic kick as the truth. The paper's best position scores "
             f"{PAPER['best']['scoring_pct']} %; all M kicks from it miss with probability {chances}. "
             f"M = {sweep['smallest_reliable_m']} is the smallest M that writes the best position off less than 1 % "
             "of the time.",
             f"2. The paper's R-MAX learned at about episode {PAPER['rmax_same_from']}. Every KICK ends an episode, so "
             "R-MAX needs at least M episodes per state it can kick from before its model is known; "
             f"M = {sweep['default']} puts that at {PAPER['rmax_same_from']} if the paper's robot could stand at about "
             f"{PAPER['rmax_same_from'] / sweep['default']:.0f} leg positions (the paper does not say how many).", "",
             "The sweep shows what M does; it did not choose it.", "",
             "![M sweep](m_sweep_cumulative_reward.png)", ""]
    rows = []
    for m, row in rows_by_m.items():
        where = ", ".join(f"{leg}: {n}" for leg, n in row["where"].items()) or "never kicked"
        rows.append([f"{m}" + (" (default)" if m == sweep["default"] else ""), band(row),
                     number(row["learned_median"], 0) + f" ({row['n_learned']}/{row['n_trials']} trials)",
                     f"{row['best']}/{row['n_trials']}", where, row["kick_episodes_to_know"],
                     f"{100 * row['write_off_chance']:.2g} % / {100 * row['write_off_here']:.2g} %"])
    lines += [markdown_table(
        ["M", f"Measured: cumulative reward at episode {sweep['episodes']} (mean [95 % band])",
         "Measured: episode learned (median)", "Measured: final policy one of the two best",
         "Measured: final policies (leg mm: trials)", f"Table: kick episodes before all are known (M x {task['n_states']} states)",
         "All M kicks from the best position miss (paper's 85 % / ours)"], rows), ""]
    return lines + [f"Paper: R-MAX learned the task at about episode {PAPER['rmax_same_from']} and its final policy was "
                    f"one of the two best in {PAPER['final_best']['R-MAX']}/{PAPER['trials']} trials; it does not give M.", ""]


# --- experiment 2 and Fig. 8 -----------------------------------------------------------------------------------


def experiment_2_section(numbers: dict) -> list[str]:
    low, high = PAPER["hard_band_mm"]
    lines = ["## Experiment 2: random ball (Figs. 6 and 7)", "",
             f"Ball offsets drawn uniformly from the scoreable ranges of the kick table: "
             f"{', '.join(f'{a:g}-{b:g} mm' for a, b in numbers['ranges'])} (paper: {PAPER['scoreable']}).", "",
             "![Fig. 6](fig6_cumulative_reward_random_ball.png)", "", "![Fig. 7](fig7_scoring_by_ball_position.png)", ""]
    summaries = numbers["summaries"]
    rows = [[name, band(summaries[name], 0), number(summaries[name]["scoring_pct"], 1, " %"),
             number(summaries[name]["no_shift_pct"], 1, " %"), number(summaries[name]["hard_pct"], 1, " %"),
             f"{number(summaries[name]['cut_pct'], 1, ' %')} ({summaries[name]['mean_steps']:.1f} steps)", "—"]
            for name in _names(summaries)]
    lines += [markdown_table(
        ["Algorithm", f"Measured: cumulative reward at episode {numbers['episodes']} (mean [95 % band])",
         f"Measured: goals, last {numbers['last']} episodes", "Measured: goals where no shift is needed",
         f"Measured: goals at {low:g}-{high:g} mm", "Measured: episodes cut at the step limit (mean steps per episode)",
         "Paper: numbers"], rows), ""]
    return lines + [f"*No shift needed*: ball offsets whose best policy (from the kick table) kicks at once "
                    f"({numbers['n_no_shift_offsets']} of {numbers['n_offsets']} calibrated scoreable offsets). The paper "
                    "gives Figs. 6 and 7 as plots only, so its column holds no numbers.", ""]


def fig8_section(numbers: dict) -> list[str]:
    end = numbers["curve"][-1]
    lines = ["## Fig. 8: RL-DT in the simulator and on the real robot", "", "![Fig. 8](fig8_simulator_and_robot.png)", "",
             f"Measured: RL-DT's cumulative reward averaged over {numbers['n_trials']} simulator trials reaches "
             f"{end['mean']:.1f} [{end['lower']:.1f}, {end['upper']:.1f}] at episode {numbers['episodes']} (experiment 1)."]
    robot = numbers["robot"]
    if robot is not None:
        lines += [f"Measured: the real robot's trial ({robot['n_episodes']} episodes) ends at {robot['total']:.1f}; over "
                  f"their first {robot['compared']} episodes the simulator's trials reach {robot['low']:.1f} to "
                  f"{robot['high']:.1f} (2.5-97.5 percentile)."]
    else:
        lines += ["No real-robot log was given (`--robot-log PATH`, the hardware driver's episode CSV): only the "
                  "simulator half is drawn."]
    return lines + [""]


# --- the claims and the reasons ------------------------------------------------------------------------------


def _window_reason(r: dict) -> list[str]:
    scoring = [row for row in r["chain"] if row["scoring_pct"] > 0]
    shown = [row for row in r["chain"] if scoring[0]["leg_mm"] <= row["leg_mm"] <= scoring[-1]["leg_mm"]] if scoring else []
    chain = ", ".join(f"{row['scoring_pct']:.1f} % at {row['shifts']:+d}" for row in shown) + " (0 % elsewhere)"
    best, second = r["best"], r["second"]
    return [f"Scoring per leg position with the ball 30 mm left (shifts from the start): {chain}. "
            f"{r['n_at_least_75']} positions score at least 75 %, where the paper names two "
            f"({PAPER['second']['leg_mm']} mm, {PAPER['second']['scoring_pct']} %, and {PAPER['best']['leg_mm']} mm, "
            f"{PAPER['best']['scoring_pct']} %). So the best policy is {int(best['shifts']):+d} "
            f"({best['expected_reward']:.2f} per episode) and the second {int(second['shifts']):+d} "
            f"({second['expected_reward']:.2f}): this physics' scoring window, not the learners."]


def _settled_reason(r: dict) -> list[str]:
    notes = []
    for t in r["trials"]:
        worth = f"a kick there is expected to give {number(t['kick_value'], 2)}"
        if t["above_threshold"]:
            notes.append(f"{t['n_trials']} RL-DT trial(s) settled at {t['leg_mm']:g} mm ({t['shifts']:+d} shifts, scoring "
                         f"{t['scoring_pct']:.1f} %): {worth}, above RL-DT's exploration threshold of "
                         f"{100 * r['explore_threshold']:g} % of Rmax ({r['threshold']:g}), so once its model has learned that, "
                         "CHECK-POLICY switches to exploitation and the better positions beyond it stay unexplored "
                         "(section IV: \"it may stop exploring before it has found the optimal policy\").")
        else:
            notes.append(f"{t['n_trials']} RL-DT trial(s) settled at {t['leg_mm']:g} mm ({t['shifts']:+d} shifts): {worth}, "
                         f"below the exploration threshold ({r['threshold']:g}), so the threshold does not explain it.")
    rl_dt, rmax = r["rl_dt"], r["rmax"]
    if rl_dt and rl_dt["found_best_mean"] is not None and rmax:
        low, high = rl_dt["found_best_range"]
        notes.append(f"The {rl_dt['best']} RL-DT trials that found one of the two best gather {rl_dt['found_best_mean']:.0f} "
                     f"on average (range {low:.0f}-{high:.0f}); R-MAX's trials gather {rmax['mean']:.0f} "
                     f"(range {rmax['total_range'][0]:.0f}-{rmax['total_range'][1]:.0f}).")
    return notes or ["Every RL-DT trial ended at one of the two best positions."]


def _start_reason(r: dict) -> list[str]:
    after = (f", and {r['next']['shifts']:+d} shift scores {r['next']['scoring_pct']:.1f} %" if r["next"] else "")
    return [f"Kicking at once (no shift) scores {r['scoring_pct']:.1f} % here, {r['expected_reward']:.2f} per episode{after}: "
            "the kicks every agent tries first, before it has learned anything, already score that often, so an early "
            "lead is hard to make significant. In the paper the leg had to shift out 3 or 4 times \"to aim it past "
            "the keeper\"."]


def _states_reason(r: dict) -> list[str]:
    m = r["known_threshold"]
    learned = "; ".join(f"M = {row['known_threshold']}: at least {row['kick_episodes_to_know']} episodes, learned at "
                        f"median episode {episode(row['learned_median'])}" for row in r["sweep"])
    return [f"The robot can be in {r['n_states']} states here (ball bin, leg bin): {r['state_actions']} state-actions. "
            f"R-MAX must kick from each state M times before its model is known, and each KICK ends an episode, so with "
            f"M = {m} it explores for at least {m * r['n_states']} episodes (the paper's R-MAX learned at about "
            f"episode {PAPER['rmax_same_from']})." + (f" Measured per M: {learned}." if learned else "")]


def _no_shift_reason(r: dict) -> list[str]:
    return [f"{r['n_no_shift']} of the {r['n_offsets']} calibrated scoreable offsets score best with no shift at all "
            "(kick table): a learner that only kicks at once already scores there, which is what Q-learning learns first."]


def _hard_band_reason(r: dict) -> list[str]:
    low, high = PAPER["hard_band_mm"]
    offsets = ", ".join(f"{o['offset_mm']:g} mm: {o['shifts']:+d} ({o['scoring_pct']:.0f} %)" for o in r["offsets"])
    goals = r["goals_pct"]
    q = goals.get("Q-LEARNING")
    behind = [name for name, pct in goals.items() if name != "Q-LEARNING" and None not in (pct, q) and pct <= q]
    return [f"The best policy at {low:g}-{high:g} mm, from the kick table (shifts, scoring): {offsets}. Goals there in "
            f"the last {r['last']} episodes: " + ", ".join(f"{name} {number(pct, 0, ' %')}" for name, pct in goals.items())
            + (f"; {' and '.join(behind)} scored no more than Q-learning there." if behind else ".")
            + " Episodes cut at the step limit over the whole run (the agent never kicked): "
            + ", ".join(f"{name} {number(pct, 1, ' %')}" for name, pct in r["cut_pct"].items()) + "."]


def _final_reason(r: dict) -> list[str]:
    notes = []
    for name, agent in r["agents"].items():
        settled = ", ".join(f"{t['n_trials']} at {t['leg_mm']:g} mm ({t['shifts']:+d}, {t['scoring_pct']:.1f} %, "
                            f"{t['expected_reward']:.2f} per episode)" for t in agent["settled"])
        learned = (f"median episode {episode(agent['learned_median'])}" if agent["n_learned"] else "none learned")
        notes.append(f"{name}: {agent['n_learned']} of {agent['n_trials']} trials had learned by the last episode "
                     f"({learned}); the trials outside the two best kick from "
                     + (settled if settled else "no position in particular")
                     + f", against {r['best_reward']:.2f} per episode at the best (kick table).")
    return notes


def _ranking_reason(r: dict) -> list[str]:
    bands = ", ".join(f"{name} {s['mean']:.0f} [{s['lower']:.0f}, {s['upper']:.0f}]" for name, s in r.items())
    cuts = ", ".join(f"{name} {s['cut_pct']:.1f} % ({s['mean_steps']:.1f} steps per episode)" for name, s in r.items())
    return [f"Cumulative reward at the end with 95 % bands: {bands}. Episodes cut at the step limit, each costing up to "
            f"{DEFAULT_MAX_STEPS} x {MOVE_REWARD:g} for moves that never led to a kick: {cuts}."]


def _size_reason(r: dict) -> list[str]:
    learned = ", ".join(f"{name} at {episode(v)}" for name, v in r["learned"].items())
    return [f"This run is smaller than the paper's: {r['n_trials']} trials x {r['episodes']} episodes (the paper: "
            f"{PAPER['trials']} x {PAPER['episodes_fixed']}). The median episode learned was {learned}; a final policy "
            f"read before an agent has learned is not the one it converges to."]


REASONS = {"size": _size_reason, "window": _window_reason, "settled": _settled_reason, "start": _start_reason, "states": _states_reason,
           "no_shift": _no_shift_reason, "hard_band": _hard_band_reason, "final": _final_reason, "ranking": _ranking_reason}


def differences(claims: list[dict], reasons: dict) -> list[str]:
    """Each claim that differs, with its measured reason in words (a reason is given once)."""
    lines, given = [], set()
    for claim in claims:
        if claim["agrees"] is not False:
            continue
        lines.append(f"- {claim['claim']}")
        key = claim["reason"]
        if key in reasons and key not in given:
            lines += [f"  - {note}" for note in REASONS[key](reasons[key])]
            given.add(key)
        elif key in given:
            lines.append("  - (the reason is given above)")
    return lines


def claims_section(claims: list[dict], reasons: dict, quick: bool) -> list[str]:
    rows = [[c["claim"], c["paper"], c["measured"], verdict(c["agrees"])] for c in claims]
    lines = ["## The paper's claims, checked", "", markdown_table(["Claim", "Paper", "Measured", "Verdict"], rows), ""]
    found = differences(claims, reasons)
    if found:
        lines += ["Where this run differs from the paper, and the reasons measured from the kick table and the run:", ""]
        lines += found + [""]
        if quick:
            lines += ["This was a quick run; some differences may come from its small sizes. Rerun without `--quick`.", ""]
    else:
        lines += ["Every checked claim agrees with the paper.", ""]
    return lines + [
        "Set-up differences that can move these numbers: the paper used the Webots simulator (ODE) with the "
        "real Nao's kick engine; this package uses a PyBullet Nao built from primitive shapes, sampled through "
        "a calibrated kick table, so leg positions, scoring rates and scoreable ball offsets are this "
        "physics' own, not the paper's. Constants the paper does not state use this package's defaults: "
        "R-MAX's M (chosen above, before the results) and the episode step limit.", ""]


# --- the whole report and its figures ---------------------------------------------------------------------------


def render_penalty_kick(numbers: dict) -> str:
    """``report.md`` of a penalty-kick run, from its numbers."""
    setup, task, exp1 = numbers["setup"], numbers["task"], numbers["experiment_1"]
    sizes = setup["sizes"]
    lines = header(setup, "Reproducing section VI: learning to score penalty kicks",
                   f"Sizes: experiment 1 {sizes['trials']} trials x {sizes['episodes_fixed']} episodes, experiment 2 "
                   f"{sizes['trials']} trials x {sizes['episodes_random']} episodes per algorithm (paper: "
                   f"{PAPER['trials']} x {PAPER['episodes_fixed']} and {PAPER['trials']} x {PAPER['episodes_random']}).")
    lines += task_section(task, setup)
    lines += experiment_1_section(task, exp1, setup) + final_policy_section(task, exp1) + significance_section(exp1)
    lines += m_sweep_section(numbers["m_sweep"], task)
    lines += experiment_2_section(numbers["experiment_2"]) + fig8_section(numbers["fig8"])
    lines += claims_section(numbers["claims"], numbers["reasons"], setup["quick"])
    lines += ["## Files", "",
              "`experiment1/`, `experiment1_m_sweep/`, `experiment2/`: one CSV per algorithm and trial (the tidy results "
              "table); `run.json`: the run's set-up; `numbers.json`: every number of this report; `tables/`: the analysis "
              "tables behind it; `*.png`: the figures; `timings.json`: run times.", ""]
    return "\n".join(lines)


def draw_penalty_kick_figures(numbers: dict, out_dir: Path) -> None:
    """Figs. 5-8 and the M sweep's curves, as PNGs in ``out_dir``."""
    out_dir, trials = Path(out_dir), numbers["setup"]["sizes"]["trials"]
    exp2, frame = numbers["experiment_2"], pd.DataFrame
    drawn = {
        "fig5_cumulative_reward_fixed_ball.png": figures.plot_cumulative_reward(
            frame(numbers["experiment_1"]["curves"]), title=f"Fig. 5: ball {PAPER['fixed_ball_mm']:g} mm left ({trials} trials)"),
        "m_sweep_cumulative_reward.png": figures.plot_cumulative_reward(
            frame(numbers["m_sweep"]["curves"]), title=f"R-MAX's M: experiment 1 ({trials} trials)"),
        "fig6_cumulative_reward_random_ball.png": figures.plot_cumulative_reward(
            frame(exp2["curves"]), title=f"Fig. 6: random ball ({trials} trials)"),
        "fig7_scoring_by_ball_position.png": figures.plot_scoring_by_ball_position(
            frame(exp2["scoring"]), last=exp2["last"], bin_mm=4.0, unscoreable=[tuple(g) for g in exp2["gaps"]],
            best=frame(exp2["per_offset"]),
            title=f"Fig. 7: goals per ball position, last {exp2['last']} episodes ({trials} trials)"),
        "fig8_simulator_and_robot.png": figures.plot_simulator_and_robot(
            frame(numbers["fig8"]["curve"]), _robot_curve(numbers["fig8"]["robot"]),
            title="Fig. 8: RL-DT, simulator average and real robot"),
    }
    for name, figure in drawn.items():
        figures.save_figure(figure, out_dir / name)


def _robot_curve(robot: dict | None) -> pd.DataFrame | None:
    if robot is None:
        return None
    cumulative = robot["cumulative"]
    return pd.DataFrame({"trial": robot["trial"], "episode": range(1, len(cumulative) + 1), "cumulative": cumulative})
