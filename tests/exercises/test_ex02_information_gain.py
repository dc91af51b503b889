"""Exercise 2 (entropy, information gain, best split), graded against rldt_course.trees.C45Tree."""

import math
from collections import Counter

import pytest
import scipy.stats
from exercise_cases import graded, gridworld_experiences, labelled_inputs
from hypothesis import given, strategies as st

from rldt_course.envs.gridworld import LEFT
from rldt_course.grading import Exercise
from rldt_course.trees import C45Tree, Split

EXERCISE = Exercise("ex02_information_gain", graded_reference=["rldt_course.trees:C45Tree"])

outcome_lists = st.lists(st.sampled_from([-1, 0, 1, 2]), max_size=40) | st.lists(st.booleans(), max_size=40)


@pytest.mark.points(2)
@graded(50)
@given(outcomes=outcome_lists)
def test_entropy_in_bits(ex, outcomes):
    expected = scipy.stats.entropy(list(Counter(outcomes).values()), base=2) if outcomes else 0.0
    assert ex.entropy(outcomes) == pytest.approx(expected, abs=1e-12)


@pytest.mark.points(1)
def test_entropy_hand_examples(ex):
    assert ex.entropy([-1, -1, 0, 0]) == pytest.approx(1.0)
    assert ex.entropy([0, 0, 0]) == 0.0
    assert ex.entropy([]) == 0.0
    assert ex.entropy([True, False, False, False]) == pytest.approx(-(0.25 * math.log2(0.25) + 0.75 * math.log2(0.75)))


@pytest.mark.points(2)
@graded(40)
@given(data=labelled_inputs())
def test_information_gain_of_the_reference_split(ex, data):
    X, Y = data
    root = C45Tree.from_data(X, Y).root_
    if not isinstance(root, Split):
        # No useful split: a split sending everything one way gains nothing.
        assert ex.information_gain(Y, [True] * len(Y)) == pytest.approx(0.0, abs=1e-12)
        return
    goes_true = [bool(root.passes(x)) for x in X]
    assert ex.information_gain(Y, goes_true) == pytest.approx(root.gain, abs=1e-9)


@pytest.mark.points(1)
@graded(40)
@given(data=labelled_inputs())
def test_candidate_splits_are_every_valid_test_in_tie_break_order(ex, data):
    X, _ = data
    got = [(c.feature, c.kind, float(c.value)) for c in ex.candidate_splits(X)]
    expected = []
    for f in range(X.shape[1]):
        values = sorted(set(X[:, f].tolist()))
        if len(values) > 1:
            expected += [(f, "categorical", float(v)) for v in values]
            expected += [(f, "numeric", float(v)) for v in values[:-1]]
    assert got == expected


@pytest.mark.points(3)
@graded(60)
@given(data=labelled_inputs())
def test_best_split_is_the_reference_trees_root(ex, data):
    X, Y = data
    root = C45Tree.from_data(X, Y).root_
    choice = ex.best_split(X, Y)
    if not isinstance(root, Split):
        assert choice is None, "no test gains information here: best_split must return None"
        return
    assert choice is not None, f"the reference splits on {root.describe()} (gain {root.gain:.4f} bits)"
    assert (choice.feature, choice.kind, float(choice.value)) == (root.feature, root.kind, root.value), (
        f"the reference chooses {root.describe()} (gain {root.gain:.4f} bits)"
    )
    assert choice.gain == pytest.approx(root.gain, abs=1e-9)


@pytest.mark.points(1)
def test_fig2_first_split_is_on_the_action_left(ex):
    # The change in x after gridworld moves: the paper's Fig. 2 tree splits first on the action LEFT.
    X, changes = gridworld_experiences(n_steps=300, seed=0)
    choice = ex.best_split(X, changes["x"])
    assert (choice.feature, choice.kind, choice.value) == (0, "categorical", LEFT)
