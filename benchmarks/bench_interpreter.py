"""The Python of RL-DT's step, counted: the bytecode instructions the interpreter runs and the calls it makes in
``act`` and ``observe``.

``bench_kernels`` bounds the time RL-DT's own Python takes from a ``perf`` profile, and
``bench_compare`` times a change against a revision; both move with the machine's load.  Most of
what is left of that Python is straight-line code spread over some twenty functions, where a change
that leaves out a few lines of every step saves about 1 % of it: some twenty interleaved rounds of
``bench_compare`` to show.  This counts the Python itself, which does not move: the same seed runs the
same lines, on any machine.

How: after a warm-up trial that loads the compiled code, ``sys.settrace`` follows trial 0 of
experiment 2's workload (the trial ``bench_experiments --ratio`` times).  Every Python function
that runs inside ``RLDT.act`` or ``RLDT.observe`` (the package's own, numpy's, scipy's: whatever
the agent's step calls) is counted: one call each time it is entered, one instruction each time
the interpreter runs one of its bytecode instructions (``f_trace_opcodes``), and its lines as they
are reached.  Compiled code (numba's kernels, numpy's C functions) runs no Python and is not
counted.  Nor is numba's own Python, where a step makes numba find, load or compile code (once a
process): the times a step enters it are counted apart.  The environment and the episode loop,
which Q-learning's step runs as well, are left out.  An instruction measures the interpreter's
work (one that calls into C, a numpy function say, counts once however long the call takes); a
line is a rougher measure (a condition written over four lines counts four).  Tracing makes the
trial some ten times slower, so it is shorter than the experiment's by default.

Run with ``python -m benchmarks.bench_interpreter`` (``--episodes``, ``--top``).
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
from typing import Any

from benchmarks.timing import report

ENV_ID = "rldt_course/PenaltyKickTable-v0"
ENV_KWARGS = {"ball_offset_mm": None}  # experiment 2: the ball anywhere
PARTS = ("act", "observe")


def count_lines(episodes: int = 400, trial: int = 0) -> dict[str, Any]:
    """Trial ``trial`` of experiment 2's workload (``episodes`` episodes) traced: ``{"steps": n, "parts": {part:
    [instructions, lines, calls]}, "functions": {function: [instructions, lines, calls]}, "numba calls": n}``, a
    function named by its qualified name and module."""
    from rldt_course.agents import RLDT
    from rldt_course.experiments import run_trial

    run_trial(RLDT, ENV_ID, trial=trial, n_episodes=20, env_kwargs=ENV_KWARGS)  # (loads the compiled code)
    part_of_code = {RLDT.act.__code__: "act", RLDT.observe.__code__: "observe"}
    parts = {part: [0, 0, 0] for part in PARTS}
    numba_calls = [0]  # times the step entered numba's Python (finding, loading or compiling code): not counted in it
    functions: dict[str, list[int]] = collections.defaultdict(lambda: [0, 0, 0])
    steps = [0]

    numba_code: dict[Any, bool] = {}  # code object -> whether it is numba's (or llvmlite's)

    def is_numba(code: Any) -> bool:
        found = numba_code.get(code)
        if found is None:
            found = numba_code[code] = _is_numba(code.co_filename)
        return found

    def part_of(frame: Any) -> str | None:
        """The part of the step the frame runs in: None outside the step, ``NUMBA`` inside numba's Python."""
        while frame is not None:
            code = frame.f_code
            part = part_of_code.get(code)
            if part is not None:
                return part
            if is_numba(code):
                return NUMBA
            frame = frame.f_back
        return None

    def on_call(frame: Any, event: str, argument: Any) -> Any:
        if event != "call":
            return None
        if is_numba(frame.f_code):  # counted where the step enters numba's Python, never traced
            caller = frame.f_back
            if caller is not None and not is_numba(caller.f_code) and part_of(caller) in part_of_code.values():
                numba_calls[0] += 1
            return None
        part = part_of(frame)
        if part is None or part is NUMBA:  # the environment, the episode loop, numba's own: not the agent's step
            return None
        code = frame.f_code
        if code is RLDT.observe.__code__:
            steps[0] += 1
        counts, part_counts = functions[_name(code)], parts[part]
        counts[2] += 1
        part_counts[2] += 1
        frame.f_trace_opcodes = True

        def on_event(frame: Any, event: str, argument: Any) -> Any:
            if event == "opcode":
                counts[0] += 1
                part_counts[0] += 1
            elif event == "line":
                counts[1] += 1
                part_counts[1] += 1
            return on_event

        return on_event

    previous = sys.gettrace()
    sys.settrace(on_call)
    try:
        run_trial(RLDT, ENV_ID, trial=trial, n_episodes=episodes, env_kwargs=ENV_KWARGS)
    finally:
        sys.settrace(previous)
    return {"steps": steps[0], "parts": parts, "functions": dict(functions), "numba calls": numba_calls[0]}


NUMBA = "numba"  # part_of's answer for numba's own Python


def _is_numba(filename: str) -> bool:
    path = filename.replace(os.sep, "/")
    return "/numba/" in path or "/llvmlite/" in path


def _name(code: Any) -> str:
    """A function's qualified name and where it is: its module's file below the package's folder (``rldt_course/``,
    ``numpy/``, ...), or the file's name."""
    path = code.co_filename.replace(os.sep, "/")
    for package in ("rldt_course/", "numpy/", "scipy/", "gymnasium/"):
        at = path.rfind("/" + package)
        if at >= 0:
            path = path[at + 1:]
            break
    else:
        path = path.rsplit("/", 1)[-1]
    return f"{code.co_qualname} ({path})"


def summarize(counts: dict[str, Any]) -> dict[str, float]:
    """The figures a step: instructions, lines and calls in all, in act and in observe (and the times the step
    entered numba's Python, in all)."""
    steps = counts["steps"]
    if steps == 0:
        raise ValueError("no step was counted: was RLDT.observe called?")
    parts = counts["parts"]
    figures = {"steps counted": steps}
    for k, what in enumerate(("instructions", "lines", "calls")):
        figures[f"{what} a step"] = sum(counted[k] for counted in parts.values()) / steps
        for part in PARTS:
            figures[f"{what} a step, {part}"] = parts[part][k] / steps
    figures["numba's Python (finding or compiling code), times entered"] = counts.get("numba calls", 0)
    return figures


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=400, help="episodes of the counted trial (trial 0)")
    parser.add_argument("--top", type=int, default=25, help="functions listed, the most instructions a step first")
    args = parser.parse_args(argv)
    counts = count_lines(args.episodes)
    for name, value in summarize(counts).items():
        report(name, value, "")
    steps = counts["steps"]
    print(f"\n{'instructions':>12} {'lines':>8} {'calls':>7}  a step, function")
    ranked = sorted(counts["functions"].items(), key=lambda item: (-item[1][0], item[0]))
    for name, (instructions, lines, calls) in ranked[:args.top]:
        print(f"{instructions / steps:12.2f} {lines / steps:8.2f} {calls / steps:7.2f}  {name}")


if __name__ == "__main__":
    main()
