# Generated from solutions/ex02_information_gain.py by `python -m rldt_course.grading generate`:
# in the course repository regenerate it instead of editing it.  Students: this copy is yours;
# replace each `raise NotImplementedError(...)` with your code and grade it with
# `python -m pytest --impl=exercises`.  Hints, one at a time:
# `from rldt_course.grading import hint; hint("<module>.<function>")`.
"""Exercise 2: entropy, information gain and C4.5's best split (section IV).

RL-DT's trees learn from experiences: an input ``x = <a, s_1, ..., s_n>`` (the action and the
state features) and an outcome ``y`` (the change of one state feature, the reward, or whether
the episode ended).  C4.5 grows a tree by splitting the experiences at a node into two groups
with one test on one input, choosing the test with the highest **information gain**.  As the
paper says, every input is treated both as numeric and as categorical, so both kinds of test
are candidates:

- numeric ``x[f] > v`` for every value v of input f seen at the node except the largest
  (``x[f] > max`` would send every experience the same way);
- categorical ``x[f] = v`` for every value v of input f seen at the node, when the input takes
  at least two values there.

Entropy is measured in bits.  Ties between equally good tests are broken the way the reference
tree (``rldt_course.trees.C45Tree``) breaks them: the lowest input index first, then a
categorical test before a numeric one, then the smallest value.  The tests compare your
``best_split`` with the root of ``C45Tree.from_data(X, Y)`` on many generated data sets.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np

NUMERIC = "numeric"  # x[f] > v
CATEGORICAL = "categorical"  # x[f] = v
# Two gains closer than this are equal (floating-point sums of logarithms are not exact).
TIE_TOLERANCE = 1e-9
# A node is split only when its best test gains more than this many bits.
MIN_GAIN = 1e-9


@dataclass(frozen=True)
class SplitChoice:
    """A candidate test ``x[feature] > value`` (numeric) or ``x[feature] = value`` (categorical), with its gain in bits."""

    feature: int
    kind: str
    value: float
    gain: float = 0.0

    def passes(self, x: Sequence[float]) -> bool:
        """True when input ``x`` goes to the test's *true* branch."""
        if self.kind == NUMERIC:
            return bool(x[self.feature] > self.value)
        return bool(x[self.feature] == self.value)


def entropy(outcomes: Sequence[Hashable]) -> float:
    """The entropy in bits of the outcomes' empirical distribution.

    H = - sum_k p_k log2 p_k, where p_k is the fraction of the outcomes equal to the k-th
    distinct outcome.  An empty or pure list has entropy 0.

    Parameters
    ----------
    outcomes : sequence of hashable
        E.g. ``[-1, -1, 0, 0]`` (entropy 1 bit) or ``[True, False, False, False]``.

    Returns
    -------
    float
    """
    # TODO: your code here (replace the raise below).  Stuck? hint('ex02_information_gain.entropy') shows hint 1 of 2.
    raise NotImplementedError("entropy() is not written yet: see its docstring, or hint('ex02_information_gain.entropy') shows hint 1 of 2")


def information_gain(outcomes: Sequence[Hashable], goes_true: Sequence[bool]) -> float:
    """The information gain, in bits, of splitting ``outcomes`` into the two groups ``goes_true`` marks.

    gain = H(all) - (n_true / n) H(true group) - (n_false / n) H(false group).

    Parameters
    ----------
    outcomes : sequence of hashable, length n
    goes_true : sequence of bool, length n
        Which experiences pass the test.

    Returns
    -------
    float
        0 when either group is empty (the test tells nothing).
    """
    if len(outcomes) != len(goes_true):
        raise ValueError(f"got {len(outcomes)} outcomes but {len(goes_true)} test results: give one per experience")
    # TODO: your code here (replace the raise below).  Stuck? hint('ex02_information_gain.information_gain') shows hint 1 of 2.
    raise NotImplementedError("information_gain() is not written yet: see its docstring, or hint('ex02_information_gain.information_gain') shows hint 1 of 2")


def candidate_splits(X: np.ndarray) -> list[SplitChoice]:
    """Every test C4.5 considers at a node holding inputs ``X``, in the tie-break order.

    For each input f = 0, 1, ... in turn: first the categorical tests ``x[f] = v`` for each
    distinct value v (smallest first; only when input f takes at least two values), then the
    numeric tests ``x[f] > v`` for each distinct value v except the largest (smallest first).
    So both groups of every candidate are non-empty.

    Parameters
    ----------
    X : numpy.ndarray of shape (n, d)
        The inputs <a, s_1, ..., s_n> of the node's experiences.

    Returns
    -------
    list of SplitChoice
        With ``gain`` left at 0.
    """
    X = np.asarray(X, dtype=np.float64)
    # TODO: your code here (replace the raise below).  Stuck? hint('ex02_information_gain.candidate_splits') shows hint 1 of 2.
    raise NotImplementedError("candidate_splits() is not written yet: see its docstring, or hint('ex02_information_gain.candidate_splits') shows hint 1 of 2")


def best_split(X: np.ndarray, Y: Sequence[Hashable]) -> SplitChoice | None:
    """C4.5's choice at one node: the candidate test with the highest information gain.

    Among candidates whose gain is within ``TIE_TOLERANCE`` of the best, the first one in
    ``candidate_splits`` order wins.  When no candidate gains more than ``MIN_GAIN`` bits (for
    instance when all outcomes are equal) the node is not split: return None.

    Parameters
    ----------
    X : numpy.ndarray of shape (n, d)
        Inputs <a, s_1, ..., s_n>.
    Y : sequence of hashable, length n
        Their outcomes.

    Returns
    -------
    SplitChoice or None
        The chosen test with its ``gain`` filled in.
    """
    X = np.asarray(X, dtype=np.float64)
    Y = list(Y)
    # TODO: your code here (replace the raise below).  Stuck? hint('ex02_information_gain.best_split') shows hint 1 of 3.
    raise NotImplementedError("best_split() is not written yet: see its docstring, or hint('ex02_information_gain.best_split') shows hint 1 of 3")
