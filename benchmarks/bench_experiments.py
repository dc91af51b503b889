"""The experiments' speed on the table env: experiment 1 and experiment 2 of section VI, per agent.

Run with ``python -m benchmarks.bench_experiments`` (``--quick`` times 4 trials of each and
scales to 30).  Targets on a 2-core machine: experiment 1 (3 agents x 30 trials x 100 episodes,
ball placed exactly 30 mm left: the shipped ``"fixed_ball"`` table) under 60 s (issue 4);
experiment 2 (3 x 30 x 1500, random ball: the big table) under 90 s (issue 12).
``--ratio`` only measures RL-DT's CPU time per step on experiment 2's workload against
Q-learning's, both with ``run_trial`` in this process (issue 12: at most 4x; the ratio of the
medians of ``--repeats`` alternating runs, with each round's own ratio beside it).  ``--profile``
also profiles one RL-DT trial of experiment 2 and prints where its time goes.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import time
from typing import Any

import rldt_course  # noqa: F401
from benchmarks.timing import report
from rldt_course.agents import QLearning, RLDT
from rldt_course.experiments import run_trial, run_trials
from rldt_course.section_vi.config import agents

ENV_ID = "rldt_course/PenaltyKickTable-v0"
EXPERIMENTS = {  # name: (ball offset, shipped table, trials, episodes, target seconds for the three agents)
    "experiment 1 (ball 30 mm)": (30.0, "fixed_ball", 30, 100, 60.0),
    "experiment 2 (random ball)": (None, "default", 30, 1500, 90.0),
}


def time_experiment(ball_offset_mm, n_trials: int, n_episodes: int, n_jobs: int, env_kwargs: dict) -> dict[str, float]:
    """Wall seconds of ``n_trials`` x ``n_episodes`` for each agent (one joblib pool per agent, as reproduce runs them)."""
    seconds = {}
    for agent in agents():  # as reproduce configures them (R-MAX with the experiments' M)
        started = time.perf_counter()
        run_trials(agent, ENV_ID, n_trials=n_trials, n_episodes=n_episodes, n_jobs=n_jobs, progress=False,
                   env_kwargs={**env_kwargs, "ball_offset_mm": ball_offset_mm})
        seconds[agent.name] = time.perf_counter() - started
    return seconds


def cpu_seconds(ball_offset_mm, n_trials: int, n_episodes: int, env_kwargs: dict) -> dict[str, float]:
    """CPU seconds of ``n_trials`` x ``n_episodes`` for each agent, run one after another in this process.

    On a shared machine the wall clock counts everybody's work; the CPU time of the trials
    themselves, divided by the 2 cores, is what the experiment takes on a free 2-core machine.
    """
    seconds = {}
    for agent in agents():  # as reproduce configures them (R-MAX with the experiments' M)
        run_trial(agent, ENV_ID, trial=0, n_episodes=2, env_kwargs={**env_kwargs, "ball_offset_mm": ball_offset_mm})
        started = time.process_time()
        run_trials(agent, ENV_ID, n_trials=n_trials, n_episodes=n_episodes, n_jobs=1, progress=False,
                   env_kwargs={**env_kwargs, "ball_offset_mm": ball_offset_mm})
        seconds[agent.name] = time.process_time() - started
    return seconds


def step_ratio(repeats: int = 3, env_kwargs: dict | None = None, n_episodes: int = 1500) -> dict[str, Any]:
    """CPU seconds per step of RL-DT and Q-learning on experiment 2's workload (trial 0, ``n_episodes``
    episodes), each measured ``repeats`` times alternately in this process; medians and their ratio.

    Each round runs both agents one right after the other, RL-DT first in even rounds and Q-learning
    first in odd ones, so that a drift of the machine's speed weighs on both alike.  Besides the ratio
    of the medians (the target's figure), the ratios of the rounds are reported, their median and
    range: on a shared machine a single round can be far off either way.
    """
    import statistics

    env_kwargs = {**(env_kwargs or {}), "ball_offset_mm": None}
    run_trial(RLDT, ENV_ID, trial=0, n_episodes=3, env_kwargs=env_kwargs)  # load the compiled code first
    per_step = {RLDT.name: [], QLearning.name: []}
    for round_ in range(repeats):
        for agent in ((RLDT, QLearning) if round_ % 2 == 0 else (QLearning, RLDT)):
            started = time.process_time()
            frame = run_trial(agent, ENV_ID, trial=0, n_episodes=n_episodes, env_kwargs=env_kwargs)
            per_step[agent.name].append((time.process_time() - started) / int(frame["steps"].sum()))
    medians = {name: statistics.median(values) for name, values in per_step.items()}
    round_ratios = [rldt / q for rldt, q in zip(per_step[RLDT.name], per_step[QLearning.name])]
    report("RL-DT CPU per step, experiment 2's workload (median)", medians[RLDT.name] * 1e3, "ms")
    report("Q-LEARNING CPU per step, same workload (median)", medians[QLearning.name] * 1e3, "ms")
    report(f"the rounds' ratios ({repeats}): lowest", min(round_ratios), "x")
    report(f"the rounds' ratios ({repeats}): median", statistics.median(round_ratios), "x")
    report(f"the rounds' ratios ({repeats}): highest", max(round_ratios), "x")
    ratio = medians[RLDT.name] / medians[QLearning.name]
    report("RL-DT / Q-LEARNING CPU per step", ratio, "x", "<= 4x")
    return {**medians, "ratio": ratio, "round_ratios": round_ratios}


def profile_rldt(n_episodes: int, env_kwargs: dict, lines: int = 18) -> None:
    """Profile one RL-DT trial of the random-ball experiment in this process and print the top functions."""
    profiler = cProfile.Profile()
    profiler.enable()
    run_trial(RLDT, ENV_ID, trial=0, n_episodes=n_episodes, env_kwargs={**env_kwargs, "ball_offset_mm": None})
    profiler.disable()
    stream = io.StringIO()
    pstats.Stats(profiler, stream=stream).sort_stats("cumulative").print_stats(lines)
    print(stream.getvalue())


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_experiments", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="time 4 trials of each experiment (full length) and scale to 30 trials")
    parser.add_argument("--jobs", type=int, default=-1, help="joblib workers (default: every core)")
    parser.add_argument("--kick-table", help="a kick table other than the shipped ones (for both experiments)")
    parser.add_argument("--profile", action="store_true", help="also profile one RL-DT trial of experiment 2")
    parser.add_argument("--ratio", action="store_true", help="only RL-DT's CPU per step against Q-learning's")
    parser.add_argument("--cpu", action="store_true",
                        help="time the trials' CPU in this process (one after another) and divide by 2 cores, "
                             "instead of the wall clock of a joblib pool (for a loaded, shared machine)")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each agent for --ratio (median)")
    args = parser.parse_args(argv)
    if args.ratio:
        step_ratio(args.repeats, {"table": args.kick_table or "default"})
        return
    print(f"{os.cpu_count()} cores, n_jobs={args.jobs}" + (", quick: measured on a sample, scaled to full size" if args.quick else ""))
    for name, (ball, shipped, n_trials, n_episodes, target) in EXPERIMENTS.items():
        env_kwargs = {"table": args.kick_table or shipped}
        # Episodes are not cut in quick mode: RL-DT's step gets slower as its trees grow.
        trials, episodes = (4, n_episodes) if args.quick else (n_trials, n_episodes)
        if args.cpu:
            seconds = {agent: value / 2 for agent, value in cpu_seconds(ball, trials, episodes, env_kwargs).items()}
            name += ", CPU / 2 cores"
        else:
            seconds = time_experiment(ball, trials, episodes, args.jobs, env_kwargs)
        scale = (n_trials / trials) * (n_episodes / episodes)
        for agent, value in seconds.items():
            report(f"{name}: {agent}, {n_trials} x {n_episodes}" + (" (scaled)" if scale != 1 else ""), value * scale, "s")
        report(f"{name}: all three agents" + (" (scaled)" if scale != 1 else ""), sum(seconds.values()) * scale, "s",
               f"< {target:.0f} s")
    if args.profile:
        profile_rldt(1500, {"table": args.kick_table or "default"})


if __name__ == "__main__":
    main()
