"""The compiled parts of the C4.5 tree against their plain-Python statements (rldt_course/tree_engine.py).

The compiled growth (``TreeStatistics.grow``) must grow node for node the tree that
``C45Tree._grow_in_python`` grows; the flattened tree that is kept up to date by splicing in
regrown subtrees (``CompiledTree.splice``) must route every input as a tree flattened from
scratch and as the Python nodes do; ``walk_and_count`` must take the Python path.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from rldt_course.tree_engine import CompiledTree
from rldt_course.trees import C45Tree, Leaf, Split


def random_experiences(seed: int, n: int):
    """Inputs <a, s1, s2> with repeats and a noisy outcome of mixed kinds (ints, a late float)."""
    rng = np.random.default_rng(seed)
    n_values = int(rng.integers(2, 9))
    X = np.column_stack([rng.integers(0, 3, n), rng.integers(0, n_values, n), rng.integers(0, n_values, n)])
    Y = np.where(X[:, 0] == 1, np.sign(X[:, 1] - X[:, 2]), -1) + (rng.random(n) < rng.uniform(0, 0.3))
    outcomes = Y.tolist()
    if seed % 3 == 0:
        outcomes[n // 2] = 0.5  # a new, non-integer outcome half-way
    return X.astype(float), outcomes


def pairs_of_nodes(a, b):
    stack = [(a, b)]
    while stack:
        x, y = stack.pop()
        yield x, y
        if isinstance(x, Split) and isinstance(y, Split):
            stack.append((x.false_branch, y.false_branch))
            stack.append((x.true_branch, y.true_branch))


@pytest.mark.parametrize("seed", range(12))
def test_compiled_growth_is_the_python_growth(seed):
    X, Y = random_experiences(seed, 40 + 60 * seed)
    tree = C45Tree()
    tree._statistics.store_many(X, Y)
    statistics = tree._statistics
    everything = np.arange(len(Y))
    rng = np.random.default_rng(seed)
    subsets = [everything, np.sort(rng.choice(len(Y), size=len(Y) // 2, replace=False))]
    for indices in subsets:
        compiled = tree._grow(indices)
        reference = tree._grow_in_python(indices)
        assert compiled == reference  # tests, values, gains (bit for bit) and leaf counts
        for x, y in pairs_of_nodes(compiled, reference):
            assert x._indices == y._indices  # the same experiences, in arrival order
            if isinstance(x, Leaf):
                assert x._one_input == y._one_input
                continue
            # The same count table, branch counts and margin in the two nodes' slots.
            np.testing.assert_array_equal(statistics.tables[x._slot], statistics.tables[y._slot])
            np.testing.assert_array_equal(statistics.branch_counts[x._slot], statistics.branch_counts[y._slot])
            assert statistics.margins[x._slot] == statistics.margins[y._slot]


def python_leaf(tree: C45Tree, x) -> Leaf:
    node = tree.root_
    while isinstance(node, Split):
        node = node.true_branch if node.passes(x) else node.false_branch
    return node


@pytest.mark.parametrize("seed", range(8))
def test_the_spliced_flat_tree_routes_as_the_nodes_and_a_fresh_flattening(seed):
    """Adding one experience at a time while predicting all inputs after each add (as RL-DT's model
    does): the kept probabilities, the rows flagged as changed and the routing stay exact."""
    X, Y = random_experiences(100 + seed, 500)
    queries = np.ascontiguousarray(np.unique(X, axis=0))
    tree = C45Tree()
    previous = None
    splices = 0
    for i, (x, y) in enumerate(zip(X.tolist(), Y)):
        tree.add(x, y)
        outcomes, probabilities, changed = tree._predict_all(queries)
        splices += len(tree._compiled.objects) > tree._compiled.n_nodes - tree._compiled.n_unreachable
        expected_outcomes, expected = tree.predict_many(queries)
        np.testing.assert_array_equal(outcomes, expected_outcomes)
        np.testing.assert_array_equal(probabilities, expected)
        if i % 10 == 0:  # a tree flattened from scratch (a copy: flattening numbers the nodes it flattens)
            fresh = CompiledTree.build(copy.deepcopy(tree.root_), tree.outcomes_)
            np.testing.assert_array_equal(probabilities, fresh.leaf_probabilities[fresh.route(queries)])
        if i % 25 == 0:  # and the Python nodes agree, leaf by leaf
            for row, query in enumerate(queries.tolist()):
                leaf = python_leaf(tree, query)
                distribution = leaf.distribution()
                assert [distribution.get(o, 0.0) for o in outcomes.tolist()] == probabilities[row].tolist()
        if changed is not None and previous is not None and len(previous[0]) == len(outcomes):
            np.testing.assert_array_equal(changed, (previous[1] != probabilities).any(axis=1))
        previous = (outcomes, probabilities.copy())
    assert tree._compiled.n_unreachable > 0  # subtrees were spliced in, not only flattened afresh
    assert splices


@pytest.mark.parametrize("seed", range(6))
def test_walk_and_count_takes_the_path_of_the_python_nodes(seed):
    X, Y = random_experiences(200 + seed, 300)
    tree = C45Tree.from_data(X[:-1], Y[:-1])
    statistics = tree._statistics
    compiled = tree._compile()
    index = statistics.store(X[-1].tolist(), Y[-1])
    sizes_before = {id(node): len(node._indices) for node, _ in tree._walk() if isinstance(node, Split)}
    walk, leaf, n_uncertain = statistics.walk_and_count(compiled, index)
    numbers, went_true, sizes, slots, _, certain = (np.asarray(row) for row in walk)
    assert n_uncertain == len(certain) - int(certain.sum())
    path, node = [], tree.root_
    x = X[-1].tolist()
    while isinstance(node, Split):
        path.append((node, node.passes(x)))
        node = node.true_branch if node.passes(x) else node.false_branch
    assert [compiled.objects[n] for n in numbers.tolist()] == [split for split, _ in path]
    assert all(compiled.objects[n] is split for n, (split, _) in zip(numbers.tolist(), path))
    assert went_true.tolist() == [passes for _, passes in path]
    assert slots.tolist() == [split._slot for split, _ in path]
    assert sizes.tolist() == [sizes_before[id(split)] + 1 for split, _ in path]
    assert compiled.objects[leaf] is node
