"""An agent's CPU per step on experiment 2's workload: these sources against a git revision's, interleaved.

A change that saves a few per cent of a step is lost in the noise of a shared machine when the
two versions are timed minutes apart (issue 12's step ratio moves by 5-10 % from run to run).
This times both versions in rounds, each round one process per version one after the other, so
that both see the same machine, and reports the medians and the median of the rounds' own
ratios.  Each process imports ``rldt_course`` from its own sources (the revision's are taken
out with ``git archive`` into a temporary folder), loads its compiled code in a warm-up trial,
then times ``--trials`` trials of ``run_trial`` (trial 0, ``ball_offset_mm=None``) and keeps
the fastest, CPU time per step.  A revision never run before compiles its kernels first, in a
process of its own before the rounds (about a minute).

How far to trust it: Q-learning against its own unchanged code read 0.98 over 8 rounds, so one
comparison is good to about 2 %.  A change worth 2-3 % needs some 20 rounds to show, and the
figures of several small changes, each measured against the one before, do not add up to the
figure of all of them against the first: measure a series against its start as well.

Run with ``python -m benchmarks.bench_compare`` (these sources against ``HEAD``), or
``--base <revision>``, ``--agent q-learning``, ``--rounds``, ``--trials``, ``--episodes``.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]  # these sources: the checkout holding this file
AGENTS = ("rl-dt", "q-learning")
_SOURCES = ("rldt_course",)  # what a revision's process imports


def _child(agent: str, env_id: str, trials: int, n_episodes: int) -> dict[str, Any]:
    """In the process of one version: its fastest CPU microseconds per step over ``trials`` trials.  (It imports
    only ``rldt_course``, the version's: the revision compared with may have no such benchmark.)"""
    import time

    import rldt_course
    from rldt_course.agents import QLearning, RLDT
    from rldt_course.experiments import run_trial

    cls = RLDT if agent == "rl-dt" else QLearning
    env_kwargs = {"ball_offset_mm": None}
    # Its compiled code loaded first (each kernel at its first call, some only late in a trial: the whole trial).
    run_trial(cls, env_id, trial=0, n_episodes=n_episodes, env_kwargs=env_kwargs)
    per_step = []
    for _ in range(trials):
        started = time.process_time()
        frame = run_trial(cls, env_id, trial=0, n_episodes=n_episodes, env_kwargs=env_kwargs)
        per_step.append((time.process_time() - started) / int(frame["steps"].sum()) * 1e6)
    return {"us_per_step": min(per_step), "steps": int(frame["steps"].sum()),
            "package": str(Path(rldt_course.__file__).resolve().parent)}


def _run(sources: Path, agent: str, trials: int, n_episodes: int) -> dict[str, Any]:
    """``_child`` (this file's) in a fresh process that imports ``rldt_course`` from ``sources`` (first on its path)."""
    from benchmarks.bench_experiments import ENV_ID

    environment = {**os.environ, "PYTHONPATH": str(sources)}
    command = [sys.executable, str(Path(__file__).resolve()), "--child", agent, ENV_ID, str(trials), str(n_episodes)]
    done = subprocess.run(command, cwd=sources, env=environment, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"the timing process for {sources} failed (exit {done.returncode}):\n{done.stderr[-2000:]}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    if Path(result["package"]) != (sources / "rldt_course").resolve():  # (it must time the sources it was given)
        raise RuntimeError(f"the timing process for {sources} imported rldt_course from {result['package']}")
    return result


def export_revision(revision: str, folder: Path) -> Path:
    """The package of git ``revision`` (``rldt_course``, with its data) written under ``folder``."""
    try:
        archive = subprocess.run(["git", "archive", "--format=tar", revision, *_SOURCES], cwd=ROOT,
                                 capture_output=True, check=True).stdout
    except FileNotFoundError:
        raise RuntimeError("bench_compare needs git on the PATH to take out the revision compared with") from None
    except subprocess.CalledProcessError as error:
        raise RuntimeError(f"git could not take out revision {revision!r} of {ROOT}: "
                           f"{error.stderr.decode(errors='replace').strip()} (give a commit, branch or tag)") from None
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(folder, filter="data")
    return folder


def compare(base: str = "HEAD", agent: str = "rl-dt", rounds: int = 6, trials: int = 3,
            n_episodes: int = 1500) -> dict[str, Any]:
    """CPU microseconds per step of ``agent`` with the revision ``base``'s sources and with these, in ``rounds``
    interleaved rounds: each side's median, the ratio of the medians and the median of the rounds' ratios
    (these / base), and every round's figures."""
    if agent not in AGENTS:
        raise ValueError(f"agent={agent!r}: use one of {', '.join(AGENTS)}")
    if rounds < 1 or trials < 1 or n_episodes < 1:
        raise ValueError(f"rounds, trials and episodes must be at least 1: got {rounds}, {trials}, {n_episodes}")
    with tempfile.TemporaryDirectory(prefix="bench-compare-") as folder:
        base_sources = export_revision(base, Path(folder))
        sides = {"base": base_sources, "these": ROOT}
        for sources in sides.values():  # (a version's kernels compiled, the first time its sources run: untimed)
            _run(sources, agent, 1, n_episodes)
        figures: dict[str, list[float]] = {"base": [], "these": []}
        steps = {}
        for _ in range(rounds):
            for side, sources in sides.items():
                result = _run(sources, agent, trials, n_episodes)
                figures[side].append(result["us_per_step"])
                steps[side] = result["steps"]
    ratios = [these / base for base, these in zip(figures["base"], figures["these"])]
    return {
        "base": statistics.median(figures["base"]),
        "these": statistics.median(figures["these"]),
        "ratio of the medians": statistics.median(figures["these"]) / statistics.median(figures["base"]),
        "median of the rounds' ratios": statistics.median(ratios),
        "rounds": figures,
        "steps": steps,
    }


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:  # (the timing process of one version)
        agent, env_id, trials, n_episodes = argv[1], argv[2], int(argv[3]), int(argv[4])
        print(json.dumps(_child(agent, env_id, trials, n_episodes)))
        return
    from benchmarks.timing import report

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="HEAD", help="the git revision compared with (default HEAD)")
    parser.add_argument("--agent", default="rl-dt", choices=AGENTS)
    parser.add_argument("--rounds", type=int, default=6, help="interleaved rounds (one process per version each)")
    parser.add_argument("--trials", type=int, default=3, help="trials a process (its fastest is kept)")
    parser.add_argument("--episodes", type=int, default=1500, help="episodes a trial (experiment 2: 1500)")
    arguments = parser.parse_args(argv)
    try:
        figures = compare(arguments.base, arguments.agent, arguments.rounds, arguments.trials, arguments.episodes)
    except RuntimeError as error:  # (no git or no such revision: said, and `python -m benchmarks` goes on)
        print(f"bench_compare: nothing compared: {error}", flush=True)
        return
    name = "RL-DT" if arguments.agent == "rl-dt" else "Q-learning"
    report(f"{name} CPU per step, {arguments.base} (median of {arguments.rounds})", figures["base"], "us")
    report(f"{name} CPU per step, these sources (median)", figures["these"], "us")
    report("these / base, ratio of the medians", figures["ratio of the medians"], "x")
    report("these / base, median of the rounds' ratios", figures["median of the rounds' ratios"], "x")
    if figures["steps"]["base"] != figures["steps"]["these"]:
        print(f"(the trials took {figures['steps']['base']} and {figures['steps']['these']} steps: the versions "
              "do not act alike, so their steps are not the same work)")


if __name__ == "__main__":
    main()
