"""RL-DT's COMPUTE-VALUES on experiment 2's workload: the solves of one trial, replayed on a fresh planner.

Run with ``python -m benchmarks.bench_planning``.  One RL-DT trial of experiment 2 (trial 0, 1500
episodes, random ball) runs with its planner's calls recorded; they are then replayed, in order, on a
new ``ResumedValueIteration`` (each warm-started from the Q the previous one returned, as RL-DT
does).  The first replay must give every solve's Q bit for bit and its number of sweeps; the figure
is the median over ``--repeats`` replays of the wall time per solve (issue 12: the planner's share
of RL-DT's step, without the trees).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import rldt_course  # noqa: F401
from benchmarks.timing import report
from rldt_course.agents import RLDT
from rldt_course.experiments import run_trial
from rldt_course.planning import ResumedValueIteration

ENV_ID = "rldt_course/PenaltyKickTable-v0"


class _GeneralPath(RLDT):
    """RL-DT on act's general path, which asks the planner's ``solve`` (the same solves, bit for bit: RL-DT's plain
    path runs the same sweeps inside its own compiled call, where they cannot be recorded)."""


def record_solves(n_episodes: int = 1500) -> tuple[list[tuple], tuple[int, int]]:
    """Run one RL-DT trial of experiment 2 and return its planner's calls, in order, and the model's (S, A).

    Each call is (transitions, rewards, keyword arguments but the warm start, the warm start if it was
    not the Q the previous solve returned, the Q returned, its number of sweeps).  The models' arrays
    are the trial's own (the model never modifies arrays it handed out).
    """
    calls: list[tuple] = []
    solve = ResumedValueIteration.solve

    def recording(planner, transitions, rewards, **kwargs):
        q = solve(planner, transitions, rewards, **kwargs)
        warm_start = kwargs.pop("initial_q")
        resumed = bool(calls) and warm_start is calls[-1][4]
        calls.append((transitions, rewards, kwargs, None if resumed else warm_start, q, planner.sweeps_))
        return q

    ResumedValueIteration.solve = recording
    try:
        run_trial(_GeneralPath, ENV_ID, trial=0, n_episodes=n_episodes, env_kwargs={"ball_offset_mm": None})
    finally:
        ResumedValueIteration.solve = solve
    return calls, calls[0][1].shape


def replay(calls: list[tuple], shape: tuple[int, int], check: bool = False) -> float:
    """Wall seconds of the calls replayed on a new planner (with ``check``, each Q and sweep count compared)."""
    planner = ResumedValueIteration(*shape)
    q = None
    started = time.perf_counter()
    for transitions, rewards, kwargs, warm_start, expected, sweeps in calls:
        q = planner.solve(transitions, rewards, initial_q=q if warm_start is None else warm_start, **kwargs)
        if check and (planner.sweeps_ != sweeps or q.tobytes() != expected.tobytes()):
            raise AssertionError("the replayed solve differs from the trial's: the planner is not deterministic")
    return time.perf_counter() - started


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_planning", description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="replays timed (default 7; the median is quoted)")
    parser.add_argument("--episodes", type=int, default=1500, help="episodes of the recorded trial (default 1500)")
    arguments = parser.parse_args(argv)
    calls, shape = record_solves(arguments.episodes)
    replay(calls, shape, check=True)
    seconds = statistics.median(replay(calls, shape) for _ in range(arguments.repeats))
    report("RL-DT's solves in experiment 2's trial 0", len(calls), "solves")
    report("their sweeps", float(np.sum([call[5] for call in calls])), "sweeps")
    report("COMPUTE-VALUES' planner per solve, replayed (median)", seconds / len(calls) * 1e6, "us")


if __name__ == "__main__":
    main()
