"""numba's reference counting in RL-DT's step, counted: the operations each part of a step makes.

``bench_kernels`` shows how much of the step numba's reference counting (``NRT_incref``,
``NRT_decref``) takes, a share that moves with the machine's load (each operation is an atomic
add on shared memory).  This counts the operations themselves, a figure that does not move: a
change that leaves them out of a path shows here exactly, whatever the machine is doing.

numba prints every operation when its runtime is compiled with ``NUMBA_DEBUG_NRT=1``.  A child
process compiles the package's kernels so (in a fresh, temporary cache: the usual cache holds
code without the prints), runs a warm-up trial, then trial 0 of experiment 2's workload with a
mark written before and after each part of the step: RL-DT's ``act`` and ``observe``, and inside
``observe`` the trees' add (``TreeGroup.add_checked_transition``, the compiled call and the Python after
it), and a mark where the add regrew a subtree.  The operations between two marks are that part's.
The child's C library writes unbuffered, so the prints and the marks arrive in the order they were
made.

Run with ``python -m benchmarks.bench_refcounts`` (``--episodes``; about a minute to compile).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Iterable
from pathlib import Path

from benchmarks.timing import report

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "rldt_course/PenaltyKickTable-v0"
ENV_KWARGS = {"ball_offset_mm": None}  # experiment 2: the ball anywhere
# The marks the child writes, each on a line of its own: a part begins (<) and ends (>).
PARTS = {"A": "act", "O": "observe", "T": "observe: the trees' add"}
START, END = "START", "END"
REGREW = "regrew"  # count_operations' entry: per trees' add, whether it regrew a subtree


def count_operations(lines: Iterable[str]) -> dict:
    """The operations between the child's marks: per part, the counts of each of its calls (innermost part only:
    an operation inside the trees' add is the add's, not also ``observe``'s); and ``REGREW``: for each of the
    trees' adds, whether it regrew a subtree (its mark ``T!``)."""
    per_call: dict[str, list] = {part: [] for part in PARTS}
    per_call[REGREW] = []
    open_parts: list[list] = []  # [part, operations in it so far, whether it regrew]
    on = False
    for line in lines:
        line = line.strip()
        if line == START:
            on = True
            continue
        if not on:
            continue
        if line == END:
            break
        if len(line) == 2 and line[0] in PARTS and line[1] in "<>!":
            if line[1] == "<":
                open_parts.append([line[0], 0, False])
            elif line[1] == "!":
                if not open_parts or open_parts[-1][0] != line[0]:
                    raise ValueError(f"mark {line!r} outside its part: the child's marks are out of order")
                open_parts[-1][2] = True
            else:
                part, n, regrew = open_parts.pop()
                if part != line[0]:
                    raise ValueError(f"mark {line!r} closes part {part!r}: the child's marks are out of order")
                per_call[part].append(n)
                if part == "T":
                    per_call[REGREW].append(regrew)
            continue
        if open_parts and ("NRT_Incref" in line or "NRT_Decref" in line):
            open_parts[-1][1] += 1
    if open_parts:
        raise ValueError(f"the child's output ended inside part {open_parts[-1][0]!r}: it did not finish")
    return per_call


def _child(episodes: int) -> None:
    """Run in the child (``NUMBA_DEBUG_NRT=1``): the warm-up, then the marked trial."""
    import ctypes

    libc = ctypes.CDLL(None)
    libc.setvbuf(ctypes.c_void_p.in_dll(libc, "stdout"), None, 2, 0)  # _IONBF: numba's prints in order with ours

    from rldt_course.agents import RLDT
    from rldt_course.experiments import run_trial
    from rldt_course.tree_group import _NOT_REGROWN, TreeGroup

    marking = [False]

    def marked(cls: type, name: str, mark: str) -> None:
        method = getattr(cls, name)
        begin, end = f"\n{mark}<\n".encode(), f"\n{mark}>\n".encode()

        def wrapper(*arguments, **keywords):
            if marking[0]:
                os.write(1, begin)
            try:
                return method(*arguments, **keywords)
            finally:
                if marking[0]:
                    os.write(1, end)
        setattr(cls, name, wrapper)

    # (act and observe are not among the methods whose replacement sends RL-DT's act another way.)
    marked(RLDT, "act", "A")
    marked(RLDT, "observe", "O")
    add_transition = TreeGroup.add_checked_transition  # (the general path's adds come here too)

    def add_saying_regrowth(group, *arguments, **keywords):
        changed = add_transition(group, *arguments, **keywords)
        if marking[0] and changed is not None and (group._results[:, 5] != _NOT_REGROWN).any():
            os.write(1, b"\nT!\n")  # (the call's regrowths, as its result rows say)
        return changed
    TreeGroup.add_checked_transition = add_saying_regrowth
    marked(TreeGroup, "add_checked_transition", "T")
    run_trial(RLDT, ENV_ID, trial=0, n_episodes=min(episodes, 50), env_kwargs=ENV_KWARGS)  # compiled, warmed up
    marking[0] = True
    os.write(1, f"\n{START}\n".encode())
    run_trial(RLDT, ENV_ID, trial=0, n_episodes=episodes, env_kwargs=ENV_KWARGS)
    os.write(1, f"\n{END}\n".encode())


def run(episodes: int) -> dict:
    """The child's counts (``count_operations``) for trial 0 of ``episodes`` episodes."""
    with tempfile.TemporaryDirectory() as folder:
        environment = dict(os.environ, NUMBA_DEBUG_NRT="1", NUMBA_CACHE_DIR=str(Path(folder) / "numba"),
                           PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
        output = Path(folder) / "child.out"
        with open(output, "wb") as sink:
            done = subprocess.run([sys.executable, "-m", "benchmarks.bench_refcounts", "--child",
                                   "--episodes", str(episodes)], cwd=ROOT, env=environment, stdout=sink,
                                  stderr=subprocess.PIPE, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"the counting child failed: {done.stderr.strip()[-500:]}")
        with open(output, errors="replace") as lines:
            return count_operations(lines)


def summarize(per_call: dict) -> dict[str, float]:
    """The figures printed: per step (act's calls), the operations of each part; per add, their median and mean."""
    steps = len(per_call["A"])
    if not steps:
        raise ValueError("no step was counted")
    adds = per_call["T"]
    figures = {
        "steps counted": steps,
        "operations a step, act": sum(per_call["A"]) / steps,
        "operations a step, observe (besides the trees' add)": sum(per_call["O"]) / steps,
        "operations a step, the trees' add": sum(adds) / steps,
    }
    if adds:
        figures["operations an add, median"] = statistics.median(adds)
        figures["operations an add, mean"] = statistics.fmean(adds)
        figures["operations an add, largest"] = max(adds)
        regrew = [n for n, flag in zip(adds, per_call[REGREW]) if flag]
        others = [n for n, flag in zip(adds, per_call[REGREW]) if not flag]
        figures["adds that regrew a subtree (share)"] = len(regrew) / len(adds)
        if regrew:
            figures["operations an add that regrew a subtree, median"] = statistics.median(regrew)
        if others:
            figures["operations an add that regrew none, median"] = statistics.median(others)
    return figures


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=400, help="episodes of the counted trial (trial 0)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    arguments = parser.parse_args(argv)
    if arguments.child:
        _child(arguments.episodes)
        return
    print(f"numba's reference counting in RL-DT's step, trial 0 of experiment 2's workload, {arguments.episodes} "
          "episodes (NRT_incref and NRT_decref, counted)", flush=True)
    for name, value in summarize(run(arguments.episodes)).items():
        report(name, value, "")


if __name__ == "__main__":
    main(sys.argv[1:])
