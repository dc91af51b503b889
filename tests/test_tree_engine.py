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


def test_a_growth_with_more_splits_than_its_first_buffer_of_tables_is_the_python_growth():
    """The compiled growth starts with room for the count tables of n / 2 splits (n experiences); its node loop
    (``_grow_nodes``) stops where the next split would have none, and goes on with a bigger buffer.  Alternating
    outcomes along one input need more splits than that: the tree is still the Python growth's, node for node."""
    X = [(x,) for x in range(200)]
    Y = [x % 2 for x in range(200)]
    tree = C45Tree()
    tree._statistics.store_many(X, Y)
    everything = np.arange(len(Y))
    grown = tree._statistics.grow(everything)
    assert len(grown.feature) > len(Y) // 2  # (the buffer was made bigger during the growth)
    compiled, reference = tree._grow(everything), tree._grow_in_python(everything)
    assert compiled == reference
    for x, y in pairs_of_nodes(compiled, reference):
        assert x._indices == y._indices


def test_a_branch_beside_a_smaller_leaf_takes_its_table_from_its_parent():
    """The compiled growth counts the table of a split whose smaller sibling is a leaf as its parent's table less
    the leaf's experiences (when that is less work than counting its own): the tables are the ones the Python
    growth counts.  The stream has such splits (checked on the Python tree), so that way is taken."""
    X, Y = random_experiences(3, 700)
    tree = C45Tree()
    tree._statistics.store_many(X, Y)
    statistics = tree._statistics
    everything = np.arange(len(Y))
    compiled, reference = tree._grow(everything), tree._grow_in_python(everything)
    assert compiled == reference
    n_cells = len(statistics.row_feature) * len(statistics.outcome_list)
    n_taken = 0
    for x, y in pairs_of_nodes(compiled, reference):
        if isinstance(x, Split):
            np.testing.assert_array_equal(statistics.tables[x._slot], statistics.tables[y._slot])
            for branch, sibling in ((x.true_branch, x.false_branch), (x.false_branch, x.true_branch)):
                small, large = len(sibling._indices), len(branch._indices)
                n_taken += (isinstance(branch, Split) and isinstance(sibling, Leaf) and small < large
                            and n_cells + 3 * small < 3 * large)
    assert n_taken > 0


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
    splices = unreachable_seen = 0
    for i, (x, y) in enumerate(zip(X.tolist(), Y)):
        tree.add(x, y)
        outcomes, probabilities, changed = tree._predict_all(queries)
        splices += len(tree._compiled.objects) > tree._compiled.n_nodes - tree._compiled.n_unreachable
        unreachable_seen = max(unreachable_seen, tree._compiled.n_unreachable)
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
            np.testing.assert_array_equal(changed, np.flatnonzero((previous[1] != probabilities).any(axis=1)))
        previous = (outcomes, probabilities.copy())
    assert unreachable_seen > 0  # subtrees were spliced in, not only flattened afresh
    assert splices


@pytest.mark.parametrize("seed", range(6))
def test_walk_and_count_takes_the_path_of_the_python_nodes(seed):
    X, Y = random_experiences(200 + seed, 300)
    tree = C45Tree.from_data(X[:-1], Y[:-1])
    statistics = tree._statistics
    compiled = tree._compile()
    index = statistics.store(X[-1].tolist(), Y[-1])
    sizes_before = {id(node): len(node._indices) for node, _ in tree._walk() if isinstance(node, Split)}
    walk, leaf, searched = statistics.walk_and_count(compiled, index)
    numbers, went_true, sizes, slots, _, certain = (np.asarray(row) for row in walk)
    unproved = ~certain.astype(bool)
    assert statistics.choices(searched, sizes[unproved].tolist()) == statistics.search_nodes(
        slots[unproved].tolist(), sizes[unproved].tolist())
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


def grown_by_adding(seed: int, n: int) -> tuple[C45Tree, np.ndarray, list]:
    """A tree grown one experience at a time (regrowing subtrees, reusing slots, splicing, flattening again)."""
    X, Y = random_experiences(300 + seed, n)
    tree = C45Tree()
    for x, y in zip(X.tolist(), Y):
        tree.add(x, y)
    return tree, X, Y


@pytest.mark.parametrize("seed", range(6))
def test_every_node_holds_the_experiences_routed_through_it(seed):
    """A split's experiences (grown ones sorted when asked, then the added ones) and a leaf's are exactly,
    in arrival order, the stored experiences whose input the tests above the node send to it."""
    tree, X, _ = grown_by_adding(seed, 400)
    reached: dict[int, list[int]] = {}
    for i, x in enumerate(X.tolist()):
        node = tree.root_
        while True:
            reached.setdefault(id(node), []).append(i)
            if isinstance(node, Leaf):
                break
            node = node.true_branch if node.passes(x) else node.false_branch
    compiled = tree._compile()
    n_splits = 0
    for node, _ in tree._walk():
        assert node._indices == reached[id(node)]
        assert node.n_experiences == len(reached[id(node)])
        if isinstance(node, Split):
            n_splits += 1
            assert node._index_array().tolist() == reached[id(node)]
            assert compiled.size[node._node] == node.n_experiences
    assert n_splits > 3


@pytest.mark.parametrize("seed", range(6))
def test_kept_count_tables_are_the_count_tables_of_the_node_experiences(seed):
    """After regrowths that freed slots (and reused them), each split's slot holds its experiences' count
    table (zeros elsewhere) and its branches' outcome counts."""
    tree, X, _ = grown_by_adding(seed, 400)
    statistics = tree._statistics
    assert statistics.free_slots or statistics.next_slot > sum(isinstance(n, Split) for n, _ in tree._walk())
    n_rows, n_outcomes = len(statistics.row_feature), len(statistics.outcome_list)
    for node, _ in tree._walk():
        if not isinstance(node, Split):
            continue
        members = node._index_array()
        expected = np.zeros_like(statistics.tables[node._slot])
        expected[:n_rows, :n_outcomes] = statistics.count_tables([members])[0]
        np.testing.assert_array_equal(statistics.tables[node._slot], expected)
        passes = np.array([node.passes(x) for x in X[members]])
        for branch, side in ((0, passes), (1, ~passes)):
            counts = np.bincount(statistics.outcome_column[members[side]], minlength=n_outcomes)
            np.testing.assert_array_equal(statistics.branch_counts[node._slot, branch, :n_outcomes], counts)


def test_allocating_many_slots_gives_the_slots_one_at_a_time_would():
    from rldt_course.tree_engine import TreeStatistics

    one, many = TreeStatistics(1e-12), TreeStatistics(1e-12)
    for statistics in (one, many):
        statistics.store_many([[0, 1], [1, 0]], [0, 1])
        statistics.next_slot = 6
        statistics.reserve_tables(6)
        statistics.free_slots = [4, 1, 5]
    assert many._allocate_slots(5) == [one._allocate_slot() for _ in range(5)] == [5, 1, 4, 6, 7]
    assert many.free_slots == one.free_slots == [] and many.next_slot == one.next_slot == 8
    assert many.tables.shape[0] >= 8


@pytest.mark.parametrize("seed", range(4))
def test_the_search_of_kept_nodes_is_best_splits(seed):
    tree, _, _ = grown_by_adding(seed, 300)
    statistics = tree._statistics
    splits = [node for node, _ in tree._walk() if isinstance(node, Split)]
    slots, sizes = [s._slot for s in splits], [s.n_experiences for s in splits]
    choices, _ = statistics.best_splits(statistics.tables, np.array(slots), np.array(sizes))
    packed = statistics.search_nodes(slots, sizes)
    assert len(packed) == len(choices) == len(splits)
    for choice, found in zip(choices, packed):
        assert (choice is None) == (found is None)
        if choice is not None:
            assert found == (choice.feature, choice.kind, choice.value, choice.gain, choice.margin)


@pytest.mark.parametrize("seed", range(4))
def test_flattening_again_from_the_arrays_is_flattening_the_nodes(seed):
    """``CompiledTree.rebuilt`` (drops replaced subtrees, adds outcome columns) makes the arrays ``build`` makes."""
    tree, _, _ = grown_by_adding(seed, 300)
    compiled = tree._compile()
    outcomes = tree.outcomes_
    widened = sorted(outcomes + [-7, 99.5])  # outcomes no leaf has seen yet
    for targets in (outcomes, widened):
        rebuilt = compiled.rebuilt(targets)
        fresh = CompiledTree.build(copy.deepcopy(tree.root_), targets)
        assert rebuilt.n_nodes == fresh.n_nodes and rebuilt.n_leaves == fresh.n_leaves and rebuilt.n_unreachable == 0
        n, leaves = fresh.n_nodes, fresh.n_leaves
        for name in ("feature", "low", "high", "is_leaf", "leaf_number", "slot"):
            np.testing.assert_array_equal(getattr(rebuilt, name)[:n], getattr(fresh, name)[:n], err_msg=name)
        np.testing.assert_array_equal(rebuilt.children[:2 * n], fresh.children[:2 * n])
        splits = ~fresh.is_leaf[:n]
        np.testing.assert_array_equal(rebuilt.size[:n][splits], fresh.size[:n][splits])
        np.testing.assert_array_equal(rebuilt.leaf_probabilities[:leaves], fresh.leaf_probabilities[:leaves])
        np.testing.assert_array_equal(rebuilt.outcomes, fresh.outcomes)
        assert [node for node in rebuilt.objects] == [node for node in fresh.objects]
        assert [node._node for node in rebuilt.objects] == list(range(n))
        compiled = rebuilt


def test_the_shared_xlogx_table_is_the_table():
    from rldt_course.tree_engine import shared_xlogx_table, xlogx_table

    table = shared_xlogx_table(3000)
    assert len(table) >= 3000
    np.testing.assert_array_equal(table[:3000], xlogx_table(3000))
    assert shared_xlogx_table(10) is shared_xlogx_table(20)  # computed once, not per tree


@pytest.mark.parametrize("seed", range(6))
def test_nodes_made_from_the_flattened_tree_are_the_nodes_grown_in_python(seed):
    """``root_`` is made from the arrays ``add`` keeps (no node objects are kept while adding): after each
    batch of adds it is, node for node and with each node's experiences, the tree ``_grow_in_python``
    grows from scratch on the same experiences."""
    X, Y = random_experiences(400 + seed, 360)
    tree = C45Tree()
    for i, (x, y) in enumerate(zip(X.tolist(), Y)):
        tree.add(x, y)
        if i % 40 != 39:
            continue
        reference = C45Tree()
        reference._statistics.store_many(X[:i + 1], Y[:i + 1])
        python_root = reference._grow_in_python(np.arange(i + 1))
        root = tree.root_
        assert root == python_root  # tests, values, gains (bit for bit) and leaf counts
        compiled = tree._compiled
        for made, grown in pairs_of_nodes(root, python_root):
            assert made._indices == grown._indices
            assert made.n_experiences == grown.n_experiences
            assert compiled.objects[made._node] is made
            if isinstance(made, Leaf):
                assert made._one_input == grown._one_input
            else:
                assert compiled.slot[made._node] == made._slot
                assert compiled.size[made._node] == made.n_experiences


def test_the_nodes_read_are_the_tree_as_it_was_and_reading_again_gives_the_tree_now():
    X, Y = random_experiences(7, 200)
    tree = C45Tree()
    for x, y in zip(X[:150].tolist(), Y[:150]):
        tree.add(x, y)
    before = tree.root_
    assert tree.root_ is before  # made once, until the tree changes
    kept = copy.deepcopy(before)
    for x, y in zip(X[150:].tolist(), Y[150:]):
        tree.add(x, y)
    assert before == kept  # a picture of the tree when read: adding does not change it
    after = tree.root_
    assert after is not before and after == C45Tree.from_data(X, Y).root_
    assert sum(leaf.n_experiences for leaf, _ in tree._walk() if isinstance(leaf, Leaf)) == 200
    # predict, from the arrays, is the distribution of the leaf the nodes send the input to
    for x in X[::7].tolist():
        assert tree.predict(x) == python_leaf(tree, x).distribution()
    # a copy of the tree goes on as the tree does
    twin = copy.deepcopy(tree)
    for x, y in zip(X[:50].tolist(), Y[:50]):
        assert twin.add(x, y) == tree.add(x, y)
    assert twin.root_ == tree.root_ and twin.root_ is not tree.root_


@pytest.mark.parametrize("seed", range(4))
def test_the_kept_routing_survives_laying_the_tree_out_again(seed, monkeypatch):
    """Laying the arrays out again after every regrowth (as happens when replaced subtrees fill them) keeps
    the routing of the inputs: the probabilities and the rows flagged as changed stay those of a fresh routing."""
    monkeypatch.setattr(CompiledTree, "mostly_unreachable", property(lambda self: self.n_unreachable > 0))
    X, Y = random_experiences(500 + seed, 400)
    queries = np.ascontiguousarray(np.unique(X, axis=0))
    tree = C45Tree()
    previous, kept = None, 0
    for i, (x, y) in enumerate(zip(X.tolist(), Y)):
        tree.add(x, y)
        if i % 3:  # several adds (and layouts) between predictions too
            continue
        outcomes, probabilities, changed = tree._predict_all(queries)
        np.testing.assert_array_equal(probabilities, tree.predict_many(queries)[1])
        if changed is not None and previous is not None and len(previous[0]) == len(outcomes):
            np.testing.assert_array_equal(changed, np.flatnonzero((previous[1] != probabilities).any(axis=1)))
            kept += 1
        previous = (outcomes, probabilities.copy())
    assert tree._compiled.n_unreachable == 0  # laid out again after the last regrowth
    assert kept > 50  # the routing was kept (not routed afresh) across the layouts


def checked_regrowths(seed: int, monkeypatch) -> dict[str, int]:
    """Add a stream one experience at a time, checking every regrowth against ``_grow_in_python``: the new
    subtree is, node for node, with each node's experiences, count table and branch counts, the subtree grown
    in Python from its experiences; the nodes it kept (old node numbers) have margins that are still bounds
    (at most the exact margin), the new ones the exact margin.  How many regrowths and kept nodes there were."""
    from rldt_course.tree_engine import TreeStatistics

    X, Y = random_experiences(seed, 300)
    tree = C45Tree()
    checked = {"regrowths": 0, "kept": 0, "kept on the path": 0}
    regrow = TreeStatistics.regrow

    def checked_regrow(statistics, compiled, top, parent, went_true, added):
        n_before = compiled.n_nodes
        splice = regrow(statistics, compiled, top, parent, went_true, added)
        if splice is None:
            return splice
        new_top = splice[1]
        compiled.forget_objects()
        grown = compiled.objects[new_top]
        reference = C45Tree()  # the same experiences, grown in Python (its own slots)
        reference._statistics.store_many(statistics.inputs[:statistics.n_experiences],
                                         [statistics.outcome_list[c]
                                          for c in statistics.outcome_column[:statistics.n_experiences]])
        python = reference._grow_in_python(compiled.members(new_top))
        assert grown == python  # tests, values, gains (bit for bit) and leaf counts
        n_rows, n_outcomes = len(statistics.row_feature), len(statistics.outcome_list)
        python_statistics = reference._statistics
        column_order = [python_statistics.outcome_index[o] for o in statistics.outcome_list]
        row_order = [python_statistics.value_row[f][v] for f, v in zip(statistics.row_feature, statistics.row_value)]
        for made, expected in pairs_of_nodes(grown, python):
            assert made._indices == expected._indices
            kept = made._node < n_before
            checked["kept"] += kept
            if isinstance(made, Leaf):
                assert made._one_input == expected._one_input
                checked["kept on the path"] += kept and added in made._indices
                continue
            table = statistics.tables[made._slot, :n_rows, :n_outcomes]
            python_table = python_statistics.tables[expected._slot][np.ix_(row_order, column_order)]
            np.testing.assert_array_equal(table, python_table)
            np.testing.assert_array_equal(statistics.branch_counts[made._slot, :, :n_outcomes],
                                          python_statistics.branch_counts[expected._slot][:, column_order])
            margin, exact = statistics.margins[made._slot], python_statistics.margins[expected._slot]
            assert margin <= exact if kept else margin == exact
        checked["regrowths"] += 1
        return splice

    monkeypatch.setattr(TreeStatistics, "regrow", checked_regrow)
    for x, y in zip(X.tolist(), Y):
        tree.add(x, y)
    assert tree.root_ == C45Tree.from_data(X, Y).root_
    return checked


@pytest.mark.parametrize("seed", range(8))
def test_a_regrowth_keeps_unchanged_subtrees_and_is_the_python_growth(seed, monkeypatch):
    checked = checked_regrowths(600 + seed, monkeypatch)
    assert checked["regrowths"] > 10 and checked["kept"] > 0


def test_regrowths_keep_nodes_on_the_added_experiences_path_too(monkeypatch):
    """Over a few streams, some regrowths keep the leaf the added experience reached (confirmed: it cannot split,
    and the tests above it are still the best), and the trees stay exact."""
    assert sum(checked_regrowths(seed, monkeypatch)["kept on the path"] for seed in range(700, 704)) > 0


@pytest.mark.parametrize("seed", range(4))
def test_a_split_the_bound_calls_certain_keeps_the_test_a_full_search_finds(seed):
    """The bound of ``add_along_path`` against the search: on a random stream, before each add, a copy of the tree
    walks the new experience down; every split it calls certain must be one whose full search (``search_nodes``)
    finds its own test again."""
    X, Y = random_experiences(300 + seed, 400)
    tree = C45Tree()
    n_certain = 0
    for i, (x, y) in enumerate(zip(X.tolist(), list(Y))):
        if i >= 20:
            twin = copy.deepcopy(tree)
            statistics = twin._statistics
            compiled = twin._compile()
            index = statistics.store(x, y)
            compiled.reserve_experiences(index + 1)
            walk, _, _ = statistics.walk_and_count(compiled, index)
            numbers, _, sizes, slots, _, certain = (np.asarray(row) for row in walk)
            proved = certain.astype(bool)
            found = statistics.search_nodes(slots[proved].tolist(), sizes[proved].tolist())
            for number, choice in zip(numbers[proved].tolist(), found):
                node = compiled.objects[number]
                assert choice is not None and choice[:3] == (node.feature, node.kind, node.value), f"add {i}"
            n_certain += int(proved.sum())
        tree.add(x, y)
    assert n_certain > 100  # the bound proved many splits


def test_candidate_layout_sorts_the_rows_by_input_then_value():
    """The split search's order of the distinct (input, value) rows, whatever order they arrived in."""
    from rldt_course.tree_engine import CandidateLayout

    rng = np.random.default_rng(2)
    pairs = sorted({(int(f), float(v)) for f, v in zip(rng.integers(0, 4, 60), rng.integers(-5, 20, 60) / 2)})
    arrival = [pairs[i] for i in rng.permutation(len(pairs))]
    row_feature, row_value = [f for f, _ in arrival], [v for _, v in arrival]
    layout = CandidateLayout.build(row_feature, row_value)
    assert [arrival[row] for row in layout.order.tolist()] == pairs
    assert layout.row_feature.tolist() == [f for f, _ in pairs] and layout.row_value.tolist() == [v for _, v in pairs]
    assert layout.block.tolist() == [sum(f < g for f, _ in pairs) for g in range(5)]
    assert layout.feature_of_row.tolist() == row_feature and layout.value_of_row.tolist() == row_value
    assert all(a.dtype == np.int64 for a in (layout.order, layout.row_feature, layout.block, layout.feature_of_row))
