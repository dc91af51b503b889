"""Tests of the C4.5 tree RL-DT learns its model with (rldt_course/trees.py, paper section IV)."""

from __future__ import annotations

import itertools
import math
from collections import Counter

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from rldt_course.trees import C45Tree, Leaf, Split  # noqa: E402


def entropy(labels) -> float:
    counts = Counter(labels)
    n = sum(counts.values())
    return -sum(c / n * math.log2(c / n) for c in counts.values())


# ------------------------------------------------------------------------------------------
# Hand-worked examples
# ------------------------------------------------------------------------------------------
# A tiny gridworld along one row: input <a, s>, a = 0 (LEFT) or 1 (STAY), s = 0..3 the cell;
# outcome = change of s.  LEFT moves -1 except against the wall at s = 0.
WALL_X = [(0, 0), (0, 1), (0, 2), (0, 3), (1, 0), (1, 1), (1, 2), (1, 3)]
WALL_Y = [0, -1, -1, -1, 0, 0, 0, 0]


def test_hand_worked_root_split_and_gain():
    # Root: 3 x (-1), 5 x 0 of 8:  H = 3 - 3/8 log2 3 - 5/8 log2 5  (= 0.9544 bits).
    # a = 0  (same partition as a > 0):  yes {0, -1, -1, -1}: H = 2 - 3/4 log2 3; no {0,0,0,0}: 0
    #     gain = H - 4/8 (2 - 3/4 log2 3) = 2 - 5/8 log2 5                            = 0.5488
    # s = 0  (same as s > 0): yes {0, 0}: 0; no {-1,-1,-1,0,0,0}: 1 bit
    #     gain = H - 6/8                                                             = 0.2044
    # s > 1: yes {-1,-1,0,0}: 1; no {0,-1,0,0}: 2 - 3/4 log2 3
    #     gain = H - 4/8 - 4/8 (2 - 3/4 log2 3)                                      = 0.0488
    # s = 1, s = 2, s = 3, s > 2: yes {-1, 0}: 1; no 2 x (-1), 4 x 0: log2 3 - 2/3
    #     gain = H - 2/8 - 6/8 (log2 3 - 2/3)                                        = 0.0157
    # Best: a = 0, categorical (the tie with a > 0 goes to the categorical test).
    tree = C45Tree.from_data(WALL_X, WALL_Y)
    root = tree.root_
    assert isinstance(root, Split)
    assert (root.feature, root.kind, root.value) == (0, "categorical", 0.0)
    assert root.gain == pytest.approx(2 - 5 / 8 * math.log2(5), rel=1e-9)
    # Under a = 0: {0, -1, -1, -1} with s = 0, 1, 2, 3.  s = 0 and s > 0 both separate the wall
    # cell, gain H(1/4) = 2 - 3/4 log2 3 (= 0.8113); the tie goes to the categorical s = 0.
    wall = root.true_branch
    assert isinstance(wall, Split)
    assert (wall.feature, wall.kind, wall.value) == (1, "categorical", 0.0)
    assert wall.gain == pytest.approx(2 - 3 / 4 * math.log2(3), rel=1e-9)
    assert wall.true_branch == Leaf({0: 1})
    assert wall.false_branch == Leaf({-1: 3})
    assert root.false_branch == Leaf({0: 4})  # STAY never moves: one leaf for all cells
    assert tree.n_leaves_ == 3 and tree.depth_ == 2
    assert tree.predict((0, 2)) == {-1: 1.0}
    assert tree.predict((0, 7)) == {-1: 1.0}  # a cell never visited: generalized


def test_numeric_split_beats_every_categorical_one():
    # x = 0, 1, 2, 3 with outcomes A, A, B, B.
    # x > 1: both branches pure, gain = H(1/2) = 1 bit.
    # x = v (any v): {one} vs {three with 1 of the other kind}: gain = 1 - 3/4 H(1/3)
    #     = 1 - 3/4 (log2 3 - 2/3) = 3/2 - 3/4 log2 3 = 0.3113;  x > 0, x > 2: the same.
    tree = C45Tree.from_data([[0], [1], [2], [3]], ["A", "A", "B", "B"])
    root = tree.root_
    assert (root.feature, root.kind, root.value) == (0, "numeric", 1.0)
    assert root.gain == pytest.approx(1.0)
    assert root.true_branch == Leaf({"B": 2}) and root.false_branch == Leaf({"A": 2})


def test_categorical_split_beats_every_numeric_one():
    # x = 0, 1, 2 with outcomes A, B, A.  H = H(1/3) = log2 3 - 2/3.
    # x = 1: {B} vs {A, A}: both pure, gain = log2 3 - 2/3 = 0.9183.
    # x > 0: {A} vs {B, A}: gain = H - 2/3 = log2 3 - 4/3 = 0.2516;  x > 1: {A, B} vs {A}: the same.
    tree = C45Tree.from_data([[0], [1], [2]], ["A", "B", "A"])
    root = tree.root_
    assert (root.feature, root.kind, root.value) == (0, "categorical", 1.0)
    assert root.gain == pytest.approx(math.log2(3) - 2 / 3)


def test_ties_go_to_the_lowest_feature_then_categorical_then_smallest_value():
    # Two identical inputs: every split of input 1 has a twin on input 0 with the same gain.
    X = [(v, v) for v in (0, 1, 2, 3)]
    Y = [0, 1, 0, 0]
    tree = C45Tree.from_data(X, Y)
    assert (tree.root_.feature, tree.root_.kind, tree.root_.value) == (0, "categorical", 1.0)
    # Symmetric outcomes: x = 0 and x = 3 tie (and x > 2 with x = 3); the smallest value wins.
    tree = C45Tree.from_data([[0], [1], [2], [3]], [1, 0, 0, 1])
    assert (tree.root_.kind, tree.root_.value) == ("categorical", 0.0)


def test_a_branch_may_hold_a_single_experience_and_xor_is_not_split():
    # One odd cell among many: split until it stands alone (a prediction for one state).
    X = [(x, y) for x in range(4) for y in range(4)]
    Y = [1 if (x, y) == (2, 1) else 0 for x, y in X]
    tree = C45Tree.from_data(X, Y)
    assert tree.predict((2, 1)) == {1: 1.0}
    assert tree.predict((2, 2)) == {0: 1.0} and tree.predict((1, 1)) == {0: 1.0}
    # XOR: every single split has gain 0, so C4.5 keeps one stochastic leaf.
    xor = C45Tree.from_data([(0, 0), (0, 1), (1, 0), (1, 1)], [0, 1, 1, 0])
    assert xor.root_ == Leaf({0: 2, 1: 2})
    # Same input, different outcomes: no split can separate them.
    noisy = C45Tree.from_data([(1, 1)] * 3, [0, 1, 1])
    assert noisy.root_ == Leaf({0: 1, 1: 2})


# ------------------------------------------------------------------------------------------
# Every node holds the best split of its experiences (checked against a plain reference)
# ------------------------------------------------------------------------------------------
def reference_candidates(X, Y):
    """(gain, key, partition) of every split with two non-empty branches, in plain Python."""
    n, d = len(X), len(X[0])
    parent = entropy(Y)
    result = []
    for f in range(d):
        values = sorted({x[f] for x in X})
        tests = [("categorical", v, lambda x, f=f, v=v: x[f] == v) for v in values]
        tests += [("numeric", v, lambda x, f=f, v=v: x[f] > v) for v in values[:-1]]
        for kind, v, test in tests:
            yes = [y for x, y in zip(X, Y) if test(x)]
            no = [y for x, y in zip(X, Y) if not test(x)]
            if yes and no:
                gain = parent - len(yes) / n * entropy(yes) - len(no) / n * entropy(no)
                result.append((gain, (f, 0 if kind == "categorical" else 1, v), kind))
    return result


def assert_every_node_is_best(node, X, Y, min_gain=1e-9):
    candidates = reference_candidates(X, Y) if len(set(Y)) > 1 else []
    best = max((c[0] for c in candidates), default=0.0)
    if best <= min_gain:
        assert isinstance(node, Leaf)
        assert node.counts == dict(Counter(Y))
        return
    assert isinstance(node, Split)
    tied = sorted(c[1] for c in candidates if c[0] >= best - 1e-9)
    assert (node.feature, 0 if node.kind == "categorical" else 1, node.value) == tied[0]
    assert node.gain == pytest.approx(best, abs=1e-9)
    test = (lambda x: x[node.feature] > node.value) if node.kind == "numeric" else (
        lambda x: x[node.feature] == node.value
    )
    yes = [i for i, x in enumerate(X) if test(x)]
    no = [i for i, x in enumerate(X) if not test(x)]
    assert_every_node_is_best(node.true_branch, [X[i] for i in yes], [Y[i] for i in yes])
    assert_every_node_is_best(node.false_branch, [X[i] for i in no], [Y[i] for i in no])


experiences = st.integers(1, 3).flatmap(
    lambda d: st.lists(
        st.tuples(st.tuples(*[st.integers(0, 4)] * d), st.integers(-1, 1)), min_size=1, max_size=40
    )
)


@settings(max_examples=150, deadline=None)
@given(experiences)
def test_every_node_holds_the_best_split_of_its_experiences(data):
    X = [x for x, _ in data]
    Y = [y for _, y in data]
    tree = C45Tree.from_data(X, Y)
    assert_every_node_is_best(tree.root_, X, Y)


# ------------------------------------------------------------------------------------------
# Incremental == from scratch (issue 2)
# ------------------------------------------------------------------------------------------
def grid_of_inputs(X):
    """Every combination of the seen values and one unseen value beyond them, per input."""
    X = np.asarray(X)
    axes = [sorted(set(X[:, f].tolist())) + [X[:, f].max() + 1, X[:, f].min() - 0.5] for f in range(X.shape[1])]
    return np.array(list(itertools.product(*axes)), dtype=float)


def assert_same_tree(a: C45Tree, b: C45Tree, X):
    assert a.root_ == b.root_  # structure, tests, gains and leaf counts, exactly
    assert a.to_text() == b.to_text()
    grid = grid_of_inputs(X)
    outcomes_a, probabilities_a = a.predict_many(grid)
    outcomes_b, probabilities_b = b.predict_many(grid)
    np.testing.assert_array_equal(outcomes_a, outcomes_b)
    np.testing.assert_array_equal(probabilities_a, probabilities_b)


@settings(max_examples=250, deadline=None)
@given(
    st.integers(1, 3).flatmap(
        lambda d: st.lists(
            st.tuples(st.tuples(*[st.integers(0, 5)] * d), st.sampled_from([-1, 0, 1, 2])),
            min_size=1,
            max_size=60,
        )
    ),
    st.randoms(use_true_random=False),
)
def test_adding_one_by_one_in_any_order_gives_the_from_scratch_tree(data, random):
    X = [x for x, _ in data]
    Y = [y for _, y in data]
    scratch = C45Tree.from_data(X, Y)
    order = list(range(len(data)))
    random.shuffle(order)
    incremental = C45Tree()
    for i in order:
        incremental.add(X[i], Y[i])
    assert incremental.n_experiences_ == scratch.n_experiences_ == len(data)
    assert_same_tree(incremental, scratch, X)
    # add_many on a non-empty tree: the same again.
    half = len(data) // 2
    batched = C45Tree.from_data(X[:half], Y[:half]) if half else C45Tree()
    batched.add_many(X[half:], Y[half:])
    assert_same_tree(batched, scratch, X)


@pytest.mark.parametrize("seed", range(4))
def test_incremental_equals_from_scratch_on_bigger_noisy_data(seed):
    rng = np.random.default_rng(seed)
    n = 300
    X = np.column_stack([rng.integers(0, 4, n), rng.integers(0, 8, n), rng.integers(0, 8, n)])
    Y = np.where(X[:, 0] == 0, -1, np.where(X[:, 0] == 1, 1, 0))
    flip = rng.random(n) < 0.25
    Y[flip] = rng.integers(-1, 2, flip.sum())
    incremental = C45Tree()
    for x, y in zip(X, Y):
        incremental.add(x, y)
    scratch = C45Tree.from_data(X[::-1], Y[::-1])
    assert_same_tree(incremental, scratch, X)
    assert incremental.n_leaves_ > 10  # a real, bushy tree


def test_after_every_single_add_the_tree_is_the_from_scratch_tree():
    # Most adds skip the full split search where a gain-margin bound proves the test still
    # wins; checking after every add would catch a wrongly skipped search at once.
    rng = np.random.default_rng(11)
    n = 160
    X = np.column_stack([rng.integers(0, 3, n), rng.integers(0, 6, n), rng.integers(0, 6, n)])
    Y = np.where(X[:, 1] > 2, 1, 0)
    flip = rng.random(n) < 0.2
    Y[flip] = rng.integers(0, 3, flip.sum())
    tree = C45Tree()
    for i in range(n):
        tree.add(X[i], Y[i])
        assert tree.root_ == C45Tree.from_data(X[: i + 1], Y[: i + 1]).root_, f"after add {i}"


@pytest.mark.parametrize("seed", range(6))
def test_after_every_add_on_a_tiny_domain_of_repeated_inputs(seed):
    # RL-DT revisits the same state-actions: inputs repeat, outcomes are stochastic.
    rng = np.random.default_rng(100 + seed)
    n = 40
    X = rng.integers(0, 2, size=(n, 2))
    Y = rng.integers(-1, 2, size=n)
    tree = C45Tree()
    for i in range(n):
        tree.add(X[i], Y[i])
        assert tree.root_ == C45Tree.from_data(X[: i + 1], Y[: i + 1]).root_, f"after add {i}"


def test_float_inputs_and_outcomes_and_a_new_outcome_late():
    X = [(0.5, -2.0), (1.5, -2.0), (0.5, 3.25), (2.5, 3.25), (1.5, 3.25)]
    Y = [0.0, 1.5, 0.0, -1.0, 1.5]
    incremental = C45Tree()
    for x, y in zip(X, Y):
        incremental.add(x, y)
    incremental.add((9.0, 9.0), 7.5)  # a new input value and a new outcome
    scratch = C45Tree.from_data(X + [(9.0, 9.0)], Y + [7.5])
    assert_same_tree(incremental, scratch, X + [(9.0, 9.0)])


# ------------------------------------------------------------------------------------------
# Predictions
# ------------------------------------------------------------------------------------------
@pytest.fixture
def stochastic_tree():
    rng = np.random.default_rng(7)
    X = rng.integers(0, 5, size=(120, 2))
    Y = np.where(X[:, 0] > 2, 1, 0) + (rng.random(120) < 0.3).astype(int)  # 0, 1 or 2
    return C45Tree.from_data(X, Y), X, Y


def leaf_of(tree, x):
    node = tree.root_
    while isinstance(node, Split):
        node = node.true_branch if node.passes(x) else node.false_branch
    return node


def test_predict_returns_the_matched_leafs_distribution(stochastic_tree):
    tree, X, _ = stochastic_tree
    for x in X[:30]:
        prediction = tree.predict(x)
        leaf = leaf_of(tree, x)
        total = sum(leaf.counts.values())
        assert prediction == {o: c / total for o, c in leaf.counts.items()}
        assert sum(prediction.values()) == pytest.approx(1.0)
        assert tree.predict_mean(x) == pytest.approx(sum(o * c for o, c in leaf.counts.items()) / total)


def test_predict_many_agrees_with_predict_row_by_row(stochastic_tree):
    tree, X, _ = stochastic_tree
    rows = grid_of_inputs(X)
    outcomes, probabilities = tree.predict_many(rows)
    assert outcomes.tolist() == sorted(set(outcomes.tolist())) == tree.outcomes_
    assert probabilities.shape == (len(rows), len(outcomes))
    np.testing.assert_allclose(probabilities.sum(axis=1), 1.0)
    means = tree.predict_mean_many(rows)
    for row, p, mean in zip(rows, probabilities, means):
        expected = tree.predict(row)
        assert {o: q for o, q in zip(outcomes.tolist(), p.tolist()) if q} == pytest.approx(expected)
        assert mean == pytest.approx(tree.predict_mean(row))
    empty_outcomes, empty = tree.predict_many(np.zeros((0, 2)))
    assert empty.shape == (0, len(empty_outcomes))


def test_predict_mean_many_sums_each_row_in_outcome_order_whatever_its_place():
    """Each row's mean is sum_j p_j * v_j in outcome order from 0.0, bit for bit, and does not depend on the
    other rows asked with it: RL-DT's model computes the means of the rows that changed alone."""
    rng = np.random.default_rng(11)
    outcomes = [-1.0, 0.1, 1 / 3, 20.0, -7.25]
    X = rng.integers(0, 6, size=(300, 3))
    tree = C45Tree.from_data(X, [outcomes[k] for k in rng.integers(0, len(outcomes), size=len(X))])
    rows = rng.integers(0, 6, size=(97, 3)).astype(float)
    values, probabilities = tree.predict_many(rows)
    means = tree.predict_mean_many(rows)
    for p, mean in zip(probabilities.tolist(), means.tolist()):
        total = 0.0
        for q, v in zip(p, values.tolist()):
            total += q * v
        assert mean == total  # (exactly)
    some = rng.permutation(len(rows))[:13]
    assert tree.predict_mean_many(rows[some]).tolist() == means[some].tolist()


def test_bool_outcomes_mean_is_the_probability_of_true():
    tree = C45Tree.from_data([(0,), (0,), (0,), (1,)], [True, False, False, True])
    assert tree.predict_mean((0,)) == pytest.approx(1 / 3)
    np.testing.assert_allclose(tree.predict_mean_many([[0], [1]]), [1 / 3, 1.0])


def test_add_returns_whether_a_prediction_may_have_changed():
    tree = C45Tree()
    assert tree.add((0, 1), -1) is True  # first experience
    assert tree.add((0, 1), -1) is False  # deterministic leaf, same outcome: nothing new
    assert tree.add((0, 2), -1) is False  # same leaf, same outcome, another state
    assert tree.add((1, 1), 0) is True  # a new outcome: the tree splits on the action
    assert isinstance(tree.root_, Split)
    assert tree.add((1, 2), 0) is False
    assert tree.add((0, 1), -1) is False
    assert tree.add((1, 1), 0) is False
    assert tree.add((0, 1), 0) is True  # a stochastic outcome where there was none
    assert tree.add((0, 1), 0) is True  # the stochastic leaf's distribution moves again
    assert tree.add_many([(1, 2), (1, 1)], [0, 0]) is False
    # A pure leaf that saw two inputs, then a new outcome at one of them: it must split.
    other = C45Tree()
    other.add_many([(0, 0), (0, 1)], [-1, -1])
    assert other.add((0, 0), 0) is True
    assert other.root_ == C45Tree.from_data([(0, 0), (0, 1), (0, 0)], [-1, -1, 0]).root_
    assert isinstance(other.root_, Split)
    assert tree.add_many([(1, 2)], [5]) is True
    assert tree.n_experiences_ == 12


def test_leaf_counts_are_sorted_and_predict_keys_follow():
    tree = C45Tree()
    for y in (2, -1, 0, 2):
        tree.add((0,), y)
    assert list(tree.root_.counts) == [-1, 0, 2]
    assert list(tree.predict((0,))) == [-1, 0, 2]
    assert tree.outcomes_ == [-1, 0, 2]


def test_seeded_data_gives_identical_trees_and_add_order_does_not_matter():
    rng = np.random.default_rng(3)
    X = rng.integers(0, 6, size=(80, 3))
    Y = rng.integers(0, 3, size=80)
    a = C45Tree.from_data(X, Y)
    b = C45Tree.from_data(X[rng.permutation(80)], Y)  # different pairs: a different tree
    c = C45Tree.from_data(X[::-1], Y[::-1])
    assert a.root_ == c.root_
    assert a.root_ != b.root_


# ------------------------------------------------------------------------------------------
# Showing the tree
# ------------------------------------------------------------------------------------------
def gridworld_tree() -> C45Tree:
    """A Fig. 2-like tree of the change in x on a 5 x 4 grid, every (cell, action) seen once.

    Actions as in the gridworld env: 0 LEFT, 1 UP, 2 RIGHT, 3 DOWN; a wall on the east side of
    cells (1, 1) and (1, 2) blocks RIGHT from them and LEFT from (2, 1) and (2, 2).
    """
    X, Y = [], []
    east_walls = {(1, 1), (1, 2)}
    for action in range(4):
        for x in range(5):
            for y in range(4):
                if action == 0:
                    change = 0 if x == 0 or (x - 1, y) in east_walls else -1
                elif action == 2:
                    change = 0 if x == 4 or (x, y) in east_walls else 1
                else:
                    change = 0
                X.append((action, x, y))
                Y.append(change)
    return C45Tree.from_data(X, Y)


def test_to_text_prints_the_tests_and_leaves():
    tree = C45Tree.from_data(WALL_X, WALL_Y)
    text = tree.to_text(feature_names=["action", "s"], value_names={0: ["LEFT", "STAY"]})
    assert text.splitlines()[0].startswith("action = LEFT  (gain 0.549 bits, n=8)")
    assert "    yes: s = 0  (gain 0.811 bits, n=4)" in text
    assert "        no: -1  (n=3)" in text
    assert "    no: 0  (n=4)" in text
    assert str(tree) == tree.to_text()
    numeric = C45Tree.from_data([[0], [1], [2], [3]], [0, 0, 1, 1])
    assert numeric.to_text().splitlines()[0].startswith("x0 > 1")
    assert "+1" in numeric.to_text(outcome_format="{:+d}")
    assert "one" in numeric.to_text(outcome_format=lambda o: ["zero", "one"][o])
    stochastic = C45Tree.from_data([[0], [0], [0], [0]], [0, 1, 1, 1])
    assert stochastic.to_text() == "0: 25%, 1: 75%  (n=4)"
    assert "empty" in C45Tree().to_text()


def count_nodes(node) -> int:
    return 1 if isinstance(node, Leaf) else 1 + count_nodes(node.true_branch) + count_nodes(node.false_branch)


def test_plot_draws_one_box_per_node_and_yes_no_edges():
    tree = gridworld_tree()
    ax = tree.plot(feature_names=["action", "x", "y"], value_names={0: ["LEFT", "UP", "RIGHT", "DOWN"]})
    boxes = [t for t in ax.texts if t.get_bbox_patch() is not None and t.get_text() not in ("yes", "no")]
    n_nodes = count_nodes(tree.root_)
    assert len(boxes) == n_nodes
    assert [t.get_text() for t in ax.texts].count("yes") == n_nodes // 2
    assert [t.get_text() for t in ax.texts].count("no") == n_nodes // 2
    assert len(ax.lines) == n_nodes - 1
    assert boxes[0].figure is ax.figure
    labels = {t.get_text() for t in boxes}
    assert any(label.startswith("action = ") for label in labels)
    plt.close(ax.figure)
    _, own = plt.subplots()
    assert tree.plot(ax=own) is own
    plt.close(own.figure)


def test_gridworld_tree_has_the_fig2_shape():
    tree = gridworld_tree()
    root = tree.root_
    assert isinstance(root, Split) and root.feature == 0 and root.kind == "categorical"
    assert isinstance(root.false_branch, Split) and root.false_branch.feature == 0  # then the other move
    for action in (1, 3):  # UP and DOWN: no change in x, wherever the agent is
        assert all(tree.predict((action, x, y)) == {0: 1.0} for x in range(5) for y in range(4))
    assert tree.predict((0, 3, 0)) == {-1: 1.0}
    assert tree.predict((0, 2, 1)) == {0: 1.0}  # the wall: splits specific to these cells
    assert tree.predict((2, 1, 2)) == {0: 1.0}
    assert tree.predict((2, 1, 3)) == {1: 1.0}
    assert tree.predict((0, 0, 3)) == {0: 1.0}  # the border


# ------------------------------------------------------------------------------------------
# Bad input
# ------------------------------------------------------------------------------------------
def test_bad_input_gets_clear_errors():
    tree = C45Tree()
    with pytest.raises(ValueError, match="add experiences first"):
        tree.predict((0, 1))
    with pytest.raises(ValueError, match="add experiences first"):
        tree.predict_many([[0, 1]])
    with pytest.raises(ValueError, match="add experiences first"):
        tree.plot()
    tree.add((0, 1), 1)
    with pytest.raises(ValueError, match="earlier inputs had 2"):
        tree.add((0, 1, 2), 1)
    with pytest.raises(ValueError, match="earlier inputs had 2"):
        tree.predict((0,))
    with pytest.raises(ValueError, match="earlier inputs had 2"):
        tree.predict_many(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="must hold numbers"):
        tree.add(("left", 1), 1)
    with pytest.raises(ValueError, match="NaN"):
        tree.add((math.nan, 1), 1)
    with pytest.raises(ValueError, match="NaN"):
        tree.predict((math.inf, 1))
    with pytest.raises(ValueError, match="flat sequence"):
        tree.add([[0, 1]], 1)
    with pytest.raises(ValueError, match="2-D"):
        tree.predict_many([0, 1])
    with pytest.raises(ValueError, match="NaN"):
        tree.add((0, 1), math.nan)
    with pytest.raises(TypeError, match="not hashable"):
        tree.add((0, 1), [1])
    with pytest.raises(ValueError, match="one outcome per input"):
        tree.add_many([(0, 1), (1, 1)], [1])
    with pytest.raises(ValueError, match="one name per input"):
        tree.to_text(feature_names=["a"])
    with pytest.raises(ValueError, match="at least one feature"):
        C45Tree().add((), 1)
    assert tree.n_experiences_ == 1  # the rejected experiences were not stored
    words = C45Tree.from_data([(0,), (1,)], ["goal", "miss"])
    with pytest.raises(TypeError, match="numeric outcomes"):
        words.predict_mean((0,))
    with pytest.raises(TypeError, match="numeric outcomes"):
        words.predict_mean_many([[0]])


def test_the_gain_formula_is_the_gain_the_tree_computes():
    """information_gain (the formula a student reads) and the engine's fixed-point gain agree at every split."""
    from rldt_course.trees import information_gain

    rng = np.random.default_rng(5)
    X = rng.integers(0, 6, size=(400, 3))
    Y = np.where(X[:, 0] > 2, 1, 0) + np.where(rng.random(400) < 0.2, 1, 0)
    tree = C45Tree.from_data(X, Y.tolist())
    checked = 0
    for node, _ in tree._walk():
        if isinstance(node, Split):
            members = np.asarray(node._indices)
            passes = np.array([node.passes(x) for x in X[members]])
            counts = [np.bincount(Y[members][side], minlength=3) for side in (passes, ~passes)]
            assert node.gain == pytest.approx(information_gain(*counts), abs=1e-9)
            checked += 1
    assert checked > 5


def test_adding_keeps_the_margin_search_exact_on_two_valued_inputs():
    """Tests equivalent to the chosen one (x = min ~ x > min, two-valued inputs) are left out of the
    margin; the incremental tree still equals the tree grown from scratch."""
    rng = np.random.default_rng(11)
    X = np.column_stack([rng.integers(0, 2, 600), rng.integers(0, 3, 600), rng.integers(0, 5, 600)])
    Y = np.where(X[:, 0] == 1, X[:, 1], -1) + (rng.random(600) < 0.15)
    tree = C45Tree()
    for i, (x, y) in enumerate(zip(X.tolist(), Y.tolist())):
        tree.add(x, y)
        if i % 60 == 59:
            assert tree.to_text() == C45Tree.from_data(X[: i + 1], Y[: i + 1].tolist()).to_text()
