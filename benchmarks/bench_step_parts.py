"""Where RL-DT's step goes on experiment 2's workload: its compiled calls, and the Python around them.

``bench_experiments --ratio`` gives RL-DT's CPU time per step against Q-learning's (issue 12).
This splits RL-DT's step into the parts of Algorithm 1 and, inside each, the compiled calls that
do the work, so that what a change could still save is measured before it is made:

- ``act``: CHECK-POLICY, COMPUTE-VALUES and the greedy action (``RLDT.act``), of which the
  model's rebuild (``TreeModel.to_arrays``: the kept routing of the state-actions and eq. 3) and
  the compiled act itself (the search, the resumed sweeps);
- ``observe``: UPDATE-MODEL (``RLDT.observe``), of which the trees' compiled add of the experience,
  and of that the adds that regrew a tree's subtree (a test changed, or a leaf split: the growth
  runs inside the same call);
- the environment and the loop of ``run_trial``: the rest of the trial's time.

The Python (and numpy) around the compiled calls is what ``act`` and ``observe`` take beyond them.
Each part is timed with ``time.perf_counter_ns`` around the call, so the figures are wall time,
and the timers' own cost is shown as the instrumented step against an uninstrumented one.  The
timers leave the trial as it is: the same path through ``RLDT.act`` and the same actions (tested).

Run with ``python -m benchmarks.bench_step_parts`` (``--repeats`` trials; medians).
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time
from collections.abc import Callable, Iterator
from typing import Any

from benchmarks.bench_experiments import ENV_ID
from benchmarks.timing import report
from rldt_course import kept_routing, models, tree_engine, tree_group
from rldt_course.agents import RLDT
from rldt_course.agents import compiled_act
from rldt_course.experiments import run_trial

ENV_KWARGS = {"ball_offset_mm": None}  # experiment 2: the ball anywhere

# The parts: each with the part it lies inside (None: the step itself), and whether it is a compiled call; in
# the order they are printed.  What act and observe take beyond their compiled calls is Python and numpy.
PARTS = {
    "act": (None, False),
    "act: model rebuild (to_arrays)": ("act", False),
    "act: model rebuild: kept routing, compiled": ("act: model rebuild (to_arrays)", True),
    "act: model rebuild: eq. 3, compiled": ("act: model rebuild (to_arrays)", True),
    "act: model rebuild: mean reward and termination, compiled": ("act: model rebuild (to_arrays)", True),
    "act: compiled act (search, sweeps)": ("act", True),
    "observe": (None, False),
    "observe: the trees' compiled add": ("observe", True),
    "observe: the trees' compiled add: the adds that regrew a subtree": ("observe: the trees' compiled add", True),
    "observe: regrowth after it, compiled": ("observe", True),
}
# The compiled calls, each once (not the parts of a compiled call, which lie inside it).
COMPILED = tuple(part for part, (holder, compiled) in PARTS.items()
                 if compiled and not (holder is not None and PARTS[holder][1]))
ADD, REGREW = "observe: the trees' compiled add", "observe: the trees' compiled add: the adds that regrew a subtree"


class _Timers:
    """Nanoseconds and calls per part, and wrappers that add to them."""

    def __init__(self) -> None:
        self.nanoseconds = dict.fromkeys(PARTS, 0)
        self.calls = dict.fromkeys(PARTS, 0)
        self.regrowths = 0  # subtrees regrown inside the trees' compiled add

    def timed(self, part: str, function: Callable) -> Callable:
        clock = time.perf_counter_ns
        nanoseconds, calls = self.nanoseconds, self.calls

        def call(*arguments: Any, **keywords: Any) -> Any:
            started = clock()
            try:
                return function(*arguments, **keywords)
            finally:
                nanoseconds[part] += clock() - started
                calls[part] += 1

        return call

    def timed_add(self, function: Callable) -> Callable:
        """``timed(ADD, function)`` for ``tree_group._add_transition``'s code, its calls that regrew a subtree of
        some tree (its ``results[t, 5]`` is then ``REGROWN``; a return of 0: no tree did more than count) also
        timed as ``REGREW``, and the subtrees regrown counted (``regrowths``)."""
        clock = time.perf_counter_ns
        nanoseconds, calls = self.nanoseconds, self.calls

        def call(*arguments: Any) -> Any:
            started = clock()
            changed = function(*arguments)  # (an error ends the trial: nothing to time)
            elapsed = clock() - started
            nanoseconds[ADD] += elapsed
            calls[ADD] += 1
            if changed > 0:
                results = arguments[7]
                regrown = sum(1 for t in range(results.shape[0])
                              if changed >> t & 1 and results[t, 5] == tree_engine.REGROWN)
                if regrown:
                    nanoseconds[REGREW] += elapsed
                    calls[REGREW] += 1
                    self.regrowths += regrown
            return changed

        return call


@contextlib.contextmanager
def timed_parts() -> Iterator[_Timers]:
    """Time the parts of RL-DT's step in the trials run inside (new agents: their compiled calls are found
    through the wrapped ``entry_point`` of each module).  Everything wrapped is put back on leaving."""
    timers = _Timers()
    patched: list[tuple[Any, str, Any]] = []

    def patch(owner: Any, name: str, replacement: Any) -> None:
        patched.append((owner, name, getattr(owner, name)))
        setattr(owner, name, replacement)

    def entry_points(module: Any, parts: dict[str, str]) -> None:
        """The compiled code ``module`` finds for its kernels (``jit.entry_point``), timed for the kernels named."""
        found = module.entry_point

        def entry_point(dispatcher: Any, arguments: tuple) -> Any:
            code = found(dispatcher, arguments)
            part = parts.get(dispatcher.__name__)
            if part is None:
                return code
            return timers.timed_add(code) if part == ADD else timers.timed(part, code)

        patch(module, "entry_point", entry_point)

    # (RLDT.act and observe are not among the methods whose replacement sends act down its general path.)
    patch(RLDT, "act", timers.timed("act", RLDT.act))
    patch(RLDT, "observe", timers.timed("observe", RLDT.observe))
    patch(models.TreeModel, "to_arrays", timers.timed("act: model rebuild (to_arrays)", models.TreeModel.to_arrays))
    routing = "act: model rebuild: kept routing, compiled"
    entry_points(kept_routing, {"_refresh": routing, "_update": routing})
    eq3 = "act: model rebuild: eq. 3, compiled"
    patch(models, "_eq3_and_csr", timers.timed(eq3, models._eq3_and_csr))
    patch(models, "_updated_csr", timers.timed(eq3, models._updated_csr))
    means = "act: model rebuild: mean reward and termination, compiled"
    patch(models, "_changed_means", timers.timed(means, models._changed_means))
    patch(models, "mean_outcomes", timers.timed(means, models.mean_outcomes))
    patch(tree_engine, "_regrow_through_views", timers.timed("observe: regrowth after it, compiled",
                                                             tree_engine._regrow_through_views))
    planning = "act: compiled act (search, sweeps)"
    entry_points(compiled_act, {"_check_and_plan": planning, "_check_and_choose": planning})
    entry_points(tree_group, {"_add_transition": ADD})
    try:
        yield timers
    finally:
        for owner, name, original in reversed(patched):
            setattr(owner, name, original)


def _trial(n_episodes: int) -> tuple[Any, float]:
    """One RL-DT trial of experiment 2's workload: its frame and its wall nanoseconds."""
    started = time.perf_counter_ns()
    frame = run_trial(RLDT, ENV_ID, trial=0, n_episodes=n_episodes, env_kwargs=ENV_KWARGS)
    return frame, time.perf_counter_ns() - started


def step_parts(repeats: int = 3, n_episodes: int = 1500) -> dict[str, float]:
    """Microseconds per step of each part (medians over ``repeats`` instrumented trials), with "step" the
    instrumented step, "step, uninstrumented" a plain trial's, "environment and loop" the trial beyond act and
    observe, and "Python around the compiled calls" act and observe beyond their compiled calls (with the timers' cost,
    and without it as far as the instrumented step exceeds the plain one)."""
    run_trial(RLDT, ENV_ID, trial=0, n_episodes=3, env_kwargs=ENV_KWARGS)  # load the compiled code first
    rounds: dict[str, list[float]] = {}
    for _ in range(repeats):
        frame, plain = _trial(n_episodes)  # (alternated with the instrumented trials: the same machine state)
        steps = int(frame["steps"].sum())
        with timed_parts() as timers:
            frame, instrumented = _trial(n_episodes)
        if int(frame["steps"].sum()) != steps:
            raise RuntimeError("the timers changed the trial: it took another number of steps")
        figures = {part: nanoseconds / steps / 1e3 for part, nanoseconds in timers.nanoseconds.items()}
        figures["step"] = instrumented / steps / 1e3
        figures["step, uninstrumented"] = plain / steps / 1e3
        figures["timed calls a step"] = (sum(timers.calls.values()) - timers.calls[REGREW]) / steps
        figures["steps whose add regrew a subtree"] = timers.calls[REGREW] / steps
        figures["subtrees regrown a step"] = timers.regrowths / steps
        figures["environment and loop"] = figures["step"] - figures["act"] - figures["observe"]
        figures["Python around the compiled calls"] = (figures["act"] + figures["observe"]
                                                       - sum(figures[part] for part in COMPILED))
        # (The timers run inside act and observe, around the compiled calls: their cost falls mostly on that Python.)
        figures["Python around the compiled calls, less the timers"] = (
            figures["Python around the compiled calls"] - max(0.0, figures["step"] - figures["step, uninstrumented"]))
        for name, value in figures.items():
            rounds.setdefault(name, []).append(value)
    return {name: statistics.median(values) for name, values in rounds.items()}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="instrumented trials (each after a plain one)")
    parser.add_argument("--episodes", type=int, default=1500, help="episodes a trial (experiment 2: 1500)")
    arguments = parser.parse_args(argv)
    figures = step_parts(arguments.repeats, arguments.episodes)
    report("RL-DT step, uninstrumented (median)", figures["step, uninstrumented"], "us")
    report("RL-DT step, instrumented (median)", figures["step"], "us")
    report("  (the timers' calls a step: their cost is the difference)", figures["timed calls a step"], "")
    for part in PARTS:
        report("  " * (1 + part.count(":")) + part.split(": ")[-1], figures[part], "us")
    report("  (of the steps, those whose add regrew a subtree)", figures["steps whose add regrew a subtree"], "")
    report("  (subtrees regrown a step)", figures["subtrees regrown a step"], "")
    report("  environment and loop", figures["environment and loop"], "us")
    report("  Python around the compiled calls (act and observe)", figures["Python around the compiled calls"], "us")
    report("    the same less the timers' cost (an estimate)", figures["Python around the compiled calls, less the timers"],
           "us")


if __name__ == "__main__":
    main()
