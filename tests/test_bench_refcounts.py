"""The count of numba's reference-counting operations in RL-DT's step (benchmarks/bench_refcounts.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/ is not part of the package
from benchmarks import bench_refcounts  # noqa: E402

INCREF, DECREF = "*** NRT_Incref 2 [0x55d0c0ffee00]", "*** NRT_Decref 1 [0x55d0c0ffee00]"


def test_operations_are_counted_in_the_innermost_part_between_the_start_and_the_end():
    lines = [INCREF, "START", "A<", INCREF, DECREF, "A>", "O<", INCREF, "T<", INCREF, DECREF, "T!", DECREF, "T>",
             DECREF, "O>", INCREF, "A<", "A>", "O<", "T<", "T>", "O>", "END", INCREF]
    per_call = bench_refcounts.count_operations(lines)
    # (before START, after END and between the parts: not counted)
    assert per_call == {"A": [2, 0], "O": [2, 0], "T": [3, 0], bench_refcounts.REGREW: [True, False]}
    figures = bench_refcounts.summarize(per_call)
    assert figures["steps counted"] == 2
    assert figures["operations a step, act"] == 1.0
    assert figures["operations a step, observe (besides the trees' add)"] == 1.0
    assert figures["operations a step, the trees' add"] == 1.5
    assert figures["operations an add, median"] == 1.5 and figures["operations an add, largest"] == 3
    assert figures["adds that regrew a subtree (share)"] == 0.5
    assert figures["operations an add that regrew a subtree, median"] == 3
    assert figures["operations an add that regrew none, median"] == 0


def test_marks_out_of_order_or_an_unfinished_child_are_errors():
    with pytest.raises(ValueError, match="out of order"):
        bench_refcounts.count_operations(["START", "O<", "T<", "O>", "T>", "END"])
    with pytest.raises(ValueError, match="outside its part"):
        bench_refcounts.count_operations(["START", "O<", "T!", "O>", "END"])
    with pytest.raises(ValueError, match="did not finish"):
        bench_refcounts.count_operations(["START", "A<", INCREF])
    with pytest.raises(ValueError, match="no step"):
        bench_refcounts.summarize(bench_refcounts.count_operations(["START", "END"]))


@pytest.mark.slow
def test_the_child_counts_a_short_trial_and_the_trees_add_holds_most_of_the_step():
    """End to end (the package compiled with numba's counting printed, about a minute): every step is counted,
    and the trees' add, where the counting is, makes more operations than act and the rest of observe."""
    # (60 episodes, some 190 steps: in the first twenty, a few dozen adds, the median of those that regrew none
    # moved by whole adds as one more or less was counted.)
    figures = bench_refcounts.summarize(bench_refcounts.run(episodes=60))
    assert figures["steps counted"] > 60
    assert figures["operations a step, the trees' add"] > figures["operations a step, act"] > 0
    assert 0 < figures["operations an add, median"] <= figures["operations an add, largest"]
    assert 0 < figures["adds that regrew a subtree (share)"] < 1  # (a regrowth makes more operations than none)
    assert (figures["operations an add that regrew a subtree, median"]
            > figures["operations an add that regrew none, median"] > 0)
