"""The count of the Python lines and calls in RL-DT's step (benchmarks/bench_interpreter.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/ is not part of the package
from benchmarks import bench_interpreter  # noqa: E402


def test_the_figures_are_the_counts_per_step_of_act_and_observe():
    counts = {"steps": 4, "parts": {"act": [400, 40, 8], "observe": [200, 20, 4]}, "functions": {}, "numba calls": 3}
    figures = bench_interpreter.summarize(counts)
    assert figures["steps counted"] == 4
    assert figures["instructions a step"] == 150.0
    assert figures["instructions a step, act"] == 100.0 and figures["instructions a step, observe"] == 50.0
    assert figures["lines a step"] == 15.0 and figures["calls a step"] == 3.0
    assert figures["lines a step, act"] == 10.0 and figures["calls a step, act"] == 2.0
    assert figures["lines a step, observe"] == 5.0 and figures["calls a step, observe"] == 1.0
    assert figures["numba's Python (finding or compiling code), times entered"] == 3
    with pytest.raises(ValueError, match="no step"):
        bench_interpreter.summarize({**counts, "steps": 0})


def test_functions_are_named_by_their_module_below_the_package_folder():
    assert bench_interpreter._name(bench_interpreter.summarize.__code__) == "summarize (bench_interpreter.py)"
    from rldt_course.agents import RLDT
    assert bench_interpreter._name(RLDT.act.__code__) == "RLDT.act (rldt_course/agents/rldt.py)"
    assert bench_interpreter._is_numba("/x/site-packages/numba/core/dispatcher.py")
    assert not bench_interpreter._is_numba("/x/site-packages/numpy/core/numeric.py")


def test_a_short_trial_counts_the_agents_step_alone_and_the_same_twice():
    """Every act and observe is counted once a step, nothing of the environment is, the trace in force before is
    back afterwards, and the same trial counts the same lines again (the counts do not depend on the machine)."""
    before = sys.gettrace()
    first = bench_interpreter.count_lines(episodes=5)
    assert sys.gettrace() is before
    steps = first["steps"]
    assert steps >= 5
    functions = first["functions"]
    assert functions["RLDT.act (rldt_course/agents/rldt.py)"][2] == steps
    assert functions["RLDT.observe (rldt_course/agents/rldt.py)"][2] == steps
    assert not any("envs/" in name or "experiments.py" in name for name in functions)  # (run by Q-learning too)
    figures = bench_interpreter.summarize(first)
    assert figures["lines a step, act"] > 10 and figures["lines a step, observe"] > 5
    assert figures["instructions a step"] > 2 * figures["lines a step"]
    assert figures["calls a step"] >= 2
    second = bench_interpreter.count_lines(episodes=5)
    assert second["parts"] == first["parts"] and second["functions"] == first["functions"]
