"""The kept routing of RL-DT's state-actions (``kept_routing.KeptRouting``) against routing from scratch.

At every step of seeded streams the kept leaves, the index of each leaf's rows, the kept
distributions and the rows reported as changed must be exactly what routing every input afresh
gives, through splices of regrown subtrees and through the tree being laid out again.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rldt_course import kept_routing
from rldt_course.kept_routing import KeptRouting, _sort_rows
from rldt_course.tree_engine import CompiledTree
from rldt_course.trees import C45Tree, Leaf, Split


def random_stream(seed: int, n: int):
    """Inputs <a, s1, s2> with repeats and noisy outcomes that make the tree regrow often."""
    rng = np.random.default_rng(seed)
    n_values = int(rng.integers(3, 9))
    X = np.column_stack([rng.integers(0, 3, n), rng.integers(0, n_values, n), rng.integers(0, n_values, n)])
    Y = np.where(X[:, 0] == 1, np.sign(X[:, 1] - X[:, 2]), -1) + (rng.random(n) < rng.uniform(0.05, 0.3))
    queries = np.array([(a, s1, s2) for a in range(3) for s1 in range(n_values) for s2 in range(n_values)],
                       dtype=np.float64)
    return X.astype(float).tolist(), Y.tolist(), queries


def assert_index_exact(routing: KeptRouting) -> None:
    """Every row is in the list of its leaf, once, and in no other list."""
    seen = np.zeros(len(routing.leaves), dtype=int)
    for leaf in range(len(routing.head)):
        row = routing.head[leaf]
        while row >= 0:
            assert routing.leaves[row] == leaf
            seen[row] += 1
            assert seen[row] == 1  # no row twice (no cycle)
            row = routing.link[row]
    np.testing.assert_array_equal(seen, 1)
    assert not routing.marked.any() and routing.counts[0] == 0 and not routing.sort_flags.any()


def check_against_scratch(tree: C45Tree, queries: np.ndarray, previous: np.ndarray | None, changed) -> np.ndarray:
    """The routing kept by ``tree`` for ``queries`` is a fresh routing, and ``changed`` the rows that differ."""
    routing = tree._routed
    compiled = tree._compiled
    assert routing.X is queries and routing.compiled is compiled
    np.testing.assert_array_equal(routing.leaves, compiled.route(queries))
    np.testing.assert_array_equal(routing.probabilities, compiled.leaf_probabilities[compiled.route(queries)])
    assert_index_exact(routing)
    if changed is not None and previous is not None and previous.shape == routing.probabilities.shape:
        np.testing.assert_array_equal(changed, np.flatnonzero((previous != routing.probabilities).any(axis=1)))
    return routing.probabilities.copy()


@pytest.mark.parametrize("seed", range(6))
def test_the_kept_routing_is_a_fresh_routing_at_every_step(seed):
    X, Y, queries = random_stream(700 + seed, 400)
    tree = C45Tree()
    previous, splices, kept, direct = None, 0, 0, 0
    for x, y in zip(X, Y):
        tree.add(x, y)
        splices += len(tree._splices)
        found = tree._routed._update_for if tree._routed is not None and tree._splices else None
        _, _, changed = tree._predict_all(queries)
        kept += changed is not None
        # (An update after a splice on the same arrays as the last one runs the compiled code found for them.)
        direct += found is not None and found is tree._routed._update_for and len(found) > 0
        previous = check_against_scratch(tree, queries, previous, changed)
    assert splices > 20 and kept > 300  # subtrees were replaced while the routing was kept
    assert direct > 5 and tree._routed._update_call is not kept_routing._update


@pytest.mark.parametrize("seed", range(4))
def test_the_kept_routing_stays_exact_when_the_tree_is_laid_out_again(seed, monkeypatch):
    """A layout after every regrowth, several adds (and layouts) between updates: the leaves are renumbered
    and the rows in replaced subtrees routed again before the layout."""
    monkeypatch.setattr(CompiledTree, "mostly_unreachable", property(lambda self: self.n_unreachable > 0))
    X, Y, queries = random_stream(800 + seed, 400)
    tree = C45Tree()
    previous, layouts, kept = None, 0, 0
    for i, (x, y) in enumerate(zip(X, Y)):
        compiled = tree._compiled
        tree.add(x, y)
        layouts += compiled is not None and tree._compiled is not compiled
        if i % 3:
            continue
        _, _, changed = tree._predict_all(queries)
        kept += changed is not None
        previous = check_against_scratch(tree, queries, previous, changed)
    assert layouts > 10 and kept > 50


def chain(depth: int) -> Split:
    """A tree that tests x_0 > 0, x_0 > 1, ... one below the other: ``depth`` splits deep."""
    node: Split | Leaf = Leaf({depth: 1})
    for value in range(depth - 1, -1, -1):
        node = Split(0, "numeric", float(value), 1.0, node, Leaf({value: 1}))
    return node


def test_rows_are_routed_again_through_subtrees_deeper_than_the_splitting_stack():
    """Rerouting splits a splice's rows node by node and walks rows down one by one past its stack's depth:
    a subtree of 100 splits still sends every row to its leaf."""
    depth = 100
    outcomes = list(range(depth + 1))
    compiled = CompiledTree.build(Leaf({0: 1}), outcomes)
    X = np.ascontiguousarray(np.arange(-1, depth + 2, dtype=np.float64)[:, None].repeat(2, axis=1))
    routing = KeptRouting(X, compiled)
    before = routing.probabilities.copy()
    dead = np.array([compiled.leaf_number[compiled.root]], dtype=np.int64)
    top = compiled._append(chain(depth))
    compiled.root = top
    changed = routing.update([(dead, top)], set())
    np.testing.assert_array_equal(routing.leaves, compiled.route(X))
    expected = compiled.leaf_probabilities[compiled.route(X)]
    np.testing.assert_array_equal(routing.probabilities, expected)
    np.testing.assert_array_equal(changed, np.flatnonzero((before != expected).any(axis=1)))
    assert len(np.unique(routing.leaves)) == depth + 1
    assert_index_exact(routing)


def test_an_update_names_only_rows_whose_distribution_changed():
    """Rows of a leaf whose counts changed but whose distribution did not (2:1 -> 4:2) are not reported."""
    tree = C45Tree()
    queries = np.array([[0.0, 0.0], [1.0, 0.0]])
    for x, y in [((0, 0), 0), ((0, 0), 0), ((0, 0), 1)]:
        tree.add(x, y)
    tree._predict_all(queries)
    for x, y in [((0, 0), 0), ((0, 0), 0), ((0, 0), 1)]:
        tree.add(x, y)
    _, probabilities, changed = tree._predict_all(queries)
    assert changed.size == 0
    tree.add((0, 0), 1)
    _, probabilities, changed = tree._predict_all(queries)
    np.testing.assert_array_equal(changed, [0, 1])  # one leaf holds both inputs
    assert math.isclose(probabilities[0, 1], 3 / 7)


@pytest.mark.parametrize("n_flags", [1, 7, 64, 1003, 2048])
def test_rows_are_sorted_and_the_flags_left_clear_with_or_without_padding(n_flags):
    # Many rows are sorted by flags read eight at a time where the flags fill whole words (as KeptRouting pads
    # them), one at a time otherwise: the same order either way, and every flag False afterwards.
    rng = np.random.default_rng(n_flags)
    for padded in (False, True):
        flags = np.zeros(-(-n_flags // 8) * 8 if padded else n_flags, dtype=np.bool_)
        for n in sorted({0, 1, min(n_flags, 48), min(n_flags, 49), n_flags // 2, n_flags}):
            for rows in (rng.choice(n_flags, n, replace=False), np.arange(n)[::-1], np.arange(n_flags - n, n_flags)):
                expected = np.sort(rows)
                rows = np.concatenate([rows.astype(np.int64), np.full(3, -7, dtype=np.int64)])  # (past n: untouched)
                _sort_rows(rows, n, flags)
                np.testing.assert_array_equal(rows[:n], expected)
                assert (rows[n:] == -7).all()
                assert not flags.any()
