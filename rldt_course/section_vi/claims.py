"""The paper's claims of section VI checked against the numbers, and the measured reasons where they differ.

A claim is a dict: ``claim`` (what the paper says), ``paper`` (its number, quoted), ``measured``
(this run's evidence), ``agrees`` (True, False, or None where the run cannot say) and ``reason``
(the key of a reason in :func:`experiment_1_reasons`, for the claims a difference of the task can
explain).  A reason is a dict of numbers computed from the kick table and the run; the render
stage puts them into words.
"""

from __future__ import annotations

import math

from rldt_course.section_vi import config
from rldt_course.section_vi.config import PAPER, SHARE_TOLERANCE


def _claim(claim: str, paper, measured: str, agrees: bool | None, reason: str | None = None) -> dict:
    return {"claim": claim, "paper": str(paper), "measured": measured, "agrees": agrees, "reason": reason}


def _episodes(first, last) -> str:
    return f"episodes {int(first)}-{int(last)}" if first is not None else "no such episode"


def task_claims(task: dict) -> list[dict]:
    best = task["values"][0]
    return [_claim("Ball 30 mm left: the best policy shifts the leg out 3 or 4 times",
                   f"{PAPER['best']['shifts']} ({PAPER['best']['leg_mm']} mm), {PAPER['best']['scoring_pct']} %",
                   f"{int(best['shifts'])} ({best['leg_mm']:g} mm), {100 * best['scoring_rate']:.0f} %",
                   best["shifts"] in (3, 4), "window")]


def _ordered(summaries: dict) -> list[str]:
    return sorted(summaries, key=lambda name: -summaries[name]["mean"])


def experiment_1_claims(task: dict, numbers: dict) -> list[dict]:
    """Experiment 1's claims: RL-DT learns fast, is ahead early, R-MAX catches up, the final policies."""
    summaries, pairs = numbers["summaries"], numbers["pairs"]
    rl_dt = summaries.get("RL-DT", {}).get("learned_median")
    claims = [_claim("RL-DT learns the fixed-ball task within the first 5-10 episodes", "5-10",
                     f"median episode {int(rl_dt) if rl_dt is not None else '—'}", rl_dt is not None and rl_dt <= 10)]
    for other, pair in pairs.items():
        claims.append(_claim(f"RL-DT has significantly more reward per episode than {other} early (p < .0005)",
                             f"episodes {PAPER['window'][0]}-{PAPER['window'][1]}", _episodes(pair["first"], pair["last"]),
                             pair["first"] is not None and pair["first"] <= 10, "start"))
        if other == "R-MAX":
            if pair["first"] is None:
                caught_up, agrees = "RL-DT was never significantly ahead", None
            elif pair["same_from"] is not None:
                caught_up, agrees = f"from episode {int(pair['same_from'])}", True
            else:
                caught_up, agrees = "still differs at the end", False
            claims.append(_claim("R-MAX catches up: no longer significantly different from RL-DT",
                                 f"from episode {PAPER['rmax_same_from']}", caught_up, agrees, "states"))
    order = _ordered(summaries)
    claims.append(_claim("RL-DT has the highest cumulative reward, fixed ball", "RL-DT (section VIII)", " > ".join(order),
                         order[0] == "RL-DT", "settled"))
    smaller = numbers["episodes"] < PAPER["episodes_fixed"] or any(s["n_trials"] < PAPER["trials"] for s in summaries.values())
    for name, summary in summaries.items():
        if name in PAPER["final_best"]:
            share, paper_share = summary["best"] / summary["n_trials"], PAPER["final_best"][name] / PAPER["trials"]
            claims.append(_claim(f"{name}'s final policy is one of the two best", f"{PAPER['final_best'][name]}/30",
                                 f"{summary['best']}/{summary['n_trials']}", abs(share - paper_share) <= SHARE_TOLERANCE,
                                 "settled" if name == "RL-DT" else "size" if smaller else "final"))
    return claims


def _percent(value) -> str:
    return "—" if value is None else f"{value:.0f} %"


def experiment_2_claims(numbers: dict) -> list[dict]:
    """Experiment 2's claims: RL-DT gathers the most, Q-learning early and where no shift is needed."""
    summaries = numbers["summaries"]
    order = _ordered(summaries)
    claims = [_claim("RL-DT has the highest cumulative reward, random ball", "RL-DT", " > ".join(order), order[0] == "RL-DT",
                     "ranking")]
    if {"Q-LEARNING", "RL-DT"} <= set(summaries):
        ahead = numbers["q_ahead"]
        claims.append(_claim("Q-LEARNING does well early with a random ball (ahead of RL-DT at first)", "yes (Fig. 6)",
                             f"ahead in {len(ahead)} episodes, last {max(ahead)}" if ahead else "never ahead", bool(ahead),
                             "no_shift"))
        q = summaries["Q-LEARNING"]
        others = [summaries[n] for n in ("RL-DT", "R-MAX") if n in summaries]
        no_shift = [o["no_shift_pct"] for o in others if o["no_shift_pct"] is not None]
        claims.append(_claim("Q-LEARNING scores where no shift is needed (about as well as the model-based agents)",
                             "yes (Fig. 7)", f"{_percent(q['no_shift_pct'])} vs {', '.join(map(_percent, no_shift))}",
                             bool(no_shift) and q["no_shift_pct"] is not None and q["no_shift_pct"] >= max(no_shift) - 10,
                             "no_shift"))
        hard = [o["hard_pct"] for o in others if o["hard_pct"] is not None]
        low, high = PAPER["hard_band_mm"]
        claims.append(_claim(f"Q-LEARNING fails at {low:g}-{high:g} mm, where the model-based agents score", "yes (Fig. 7)",
                             f"{_percent(q['hard_pct'])} vs {', '.join(map(_percent, hard))}",
                             bool(hard) and q["hard_pct"] is not None and q["hard_pct"] < min(hard), "hard_band"))
    if {"R-MAX", "RL-DT"} <= set(summaries):
        mine, theirs = summaries["RL-DT"], summaries["R-MAX"]
        claims.append(_claim("RL-DT's final policy is better than R-MAX's (random ball)", "yes",
                             f"goals {mine['scoring_pct']:.1f} % vs {theirs['scoring_pct']:.1f} %, reward/episode "
                             f"{mine['mean_reward']:.2f} vs {theirs['mean_reward']:.2f}",
                             mine["mean_reward"] > theirs["mean_reward"]))
    return claims


def fig8_claims(numbers: dict) -> list[dict]:
    robot = numbers["robot"]
    if robot is None:
        return []
    return [_claim("RL-DT on the real robot is very similar to the simulator", "yes (Fig. 8)",
                   f"robot {robot['total']:.0f} after {robot['n_episodes']} episodes, simulator trials "
                   f"{robot['low']:.0f} to {robot['high']:.0f}",
                   robot["n_episodes"] <= numbers["episodes"] and robot["low"] <= robot["total"] <= robot["high"])]


def all_claims(numbers: dict) -> list[dict]:
    """Every claim the report checks, in the report's order."""
    return (task_claims(numbers["task"]) + experiment_1_claims(numbers["task"], numbers["experiment_1"])
            + experiment_2_claims(numbers["experiment_2"]) + fig8_claims(numbers["fig8"]))


# --- why experiment 1 differs: measured from the table and the run ---------------------------------------------


def _by_leg(task: dict) -> dict:
    kick = {round(row["leg_mm"], 6): row["kick_value"] for row in task["kick_values"]}
    return {round(row["leg_mm"], 6): {**row, "kick_value": kick.get(round(row["leg_mm"], 6))} for row in task["values"]}


def experiment_1_reasons(task: dict, numbers: dict, sweep: dict | None = None) -> dict:
    """The measured reasons behind experiment 1's differences from the paper, keyed as the claims name them."""
    from rldt_course.agents.rldt import EXPLORE_THRESHOLD
    from rldt_course.envs.penalty_kick import GOAL_REWARD

    by_leg = _by_leg(task)
    chain = sorted(by_leg.values(), key=lambda row: row["leg_mm"])
    start = next(row for row in chain if row["shifts"] == 0)
    threshold = EXPLORE_THRESHOLD * GOAL_REWARD  # RL-DT explores until 40 % of Rmax looks reachable (section IV)
    settled = []
    rl_dt = numbers["summaries"].get("RL-DT")
    for leg, n in (rl_dt or {}).get("where", {}).items():
        row = by_leg.get(round(float(leg), 6))
        if row is not None and not any(math.isclose(float(leg), b) for b in task["best_legs"]):
            settled.append({"leg_mm": float(leg), "n_trials": n, "shifts": int(row["shifts"]),
                            "scoring_pct": 100 * row["scoring_rate"], "kick_value": row["kick_value"],
                            "above_threshold": row["kick_value"] is not None and row["kick_value"] >= threshold})
    rmax = numbers["summaries"].get("R-MAX")
    reasons = {
        "window": {"chain": [{"leg_mm": r["leg_mm"], "shifts": int(r["shifts"]), "scoring_pct": 100 * r["scoring_rate"],
                              "expected_reward": r["expected_reward"]} for r in chain],
                   "best": task["values"][0], "second": task["values"][1],
                   "n_at_least_75": sum(r["scoring_rate"] >= 0.75 - 1e-9 for r in chain)},
        "settled": {"threshold": threshold, "explore_threshold": EXPLORE_THRESHOLD, "trials": settled,
                    "rl_dt": rl_dt, "rmax": rmax},
        "start": {"scoring_pct": 100 * start["scoring_rate"], "expected_reward": start["expected_reward"],
                  "next": next(({"shifts": int(r["shifts"]), "scoring_pct": 100 * r["scoring_rate"]}
                                for r in chain if r["shifts"] == 1), None)},
        "states": {"n_states": task["n_states"], "state_actions": 3 * task["n_states"],
                   "known_threshold": (sweep or {}).get("default", config.RMAX_KNOWN_THRESHOLD),
                   "rmax_learned": (rmax or {}).get("learned_median"), "sweep": (sweep or {}).get("rows", [])},
    }
    # Where the other agents' trials settled, and what a kick there is worth (their final-policy claims).
    reasons["final"] = {"agents": {
        name: {"n_learned": summary.get("n_learned", 0), "n_trials": summary["n_trials"],
               "learned_median": summary.get("learned_median"),
               "settled": [{"leg_mm": float(leg), "n_trials": n, "shifts": int(by_leg[round(float(leg), 6)]["shifts"]),
                            "scoring_pct": 100 * by_leg[round(float(leg), 6)]["scoring_rate"],
                            "expected_reward": by_leg[round(float(leg), 6)]["expected_reward"]}
                           for leg, n in summary.get("where", {}).items()
                           if round(float(leg), 6) in by_leg and not any(math.isclose(float(leg), b) for b in task["best_legs"])]}
        for name, summary in numbers["summaries"].items() if name != "RL-DT"},
        "best_reward": task["values"][0]["expected_reward"], "last": numbers.get("last")}
    reasons["size"] = {"episodes": numbers["episodes"], "n_trials": max(s["n_trials"] for s in numbers["summaries"].values()),
                       "learned": {name: s["learned_median"] for name, s in numbers["summaries"].items()}}
    return reasons


def experiment_2_reasons(numbers: dict) -> dict:
    """The measured reasons behind experiment 2's differences: what the kick table asks for at each ball offset."""
    low, high = PAPER["hard_band_mm"]
    band = [row for row in numbers["per_offset"] if low - 1e-9 <= row["offset_mm"] <= high + 1e-9]
    return {
        "ranking": {name: {key: s[key] for key in ("mean", "lower", "upper", "cut_pct", "mean_steps", "scoring_pct")}
                    for name, s in numbers["summaries"].items()},
        "no_shift": {"n_no_shift": numbers["n_no_shift_offsets"], "n_offsets": numbers["n_offsets"],
                     "q_ahead": len(numbers["q_ahead"])},
        "hard_band": {"offsets": [{"offset_mm": r["offset_mm"], "shifts": int(r["best_shifts"]),
                                   "scoring_pct": r["best_scoring_pct"]} for r in band],
                      "goals_pct": {name: s["hard_pct"] for name, s in numbers["summaries"].items()},
                      "cut_pct": {name: s["cut_pct"] for name, s in numbers["summaries"].items()},
                      "last": numbers["last"]},
    }
