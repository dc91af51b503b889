"""RL-DT's trees updated together (tree_group): the same trees and flags as C45Tree.add tree by tree."""

import copy
import pickle

import numpy as np
import pytest

from benchmarks.experience_stream import load
from rldt_course import tree_group
from rldt_course.jit import leaf_njit, njit
from rldt_course.models import TreeModel
from rldt_course.spaces import StateSpace
from rldt_course.tree_group import TreeGroup
from rldt_course.trees import C45Tree


def _same_tree(grouped: C45Tree, alone: C45Tree) -> None:
    """The two trees are the same: text, predictions, experiences and the flattened arrays."""
    assert grouped.to_text() == alone.to_text()
    assert grouped.n_experiences_ == alone.n_experiences_ and grouped.outcomes_ == alone.outcomes_
    a, b = grouped._statistics, alone._statistics
    n = a.n_experiences
    np.testing.assert_array_equal(a.inputs[:n], b.inputs[:n])
    np.testing.assert_array_equal(a.rows[:n], b.rows[:n])
    np.testing.assert_array_equal(a.outcome_column[:n], b.outcome_column[:n])
    np.testing.assert_array_equal(a.margins[:a.next_slot], b.margins[:b.next_slot])
    c, d = grouped._compiled, alone._compiled
    assert c.root == d.root and c.n_nodes == d.n_nodes and c.n_experiences == d.n_experiences
    for name in ("feature", "low", "high", "gain", "size", "leaf_number"):
        np.testing.assert_array_equal(getattr(c, name)[:c.n_nodes], getattr(d, name)[:d.n_nodes])
    np.testing.assert_array_equal(c.leaf_counts[:c.n_leaves], d.leaf_counts[:d.n_leaves])
    np.testing.assert_array_equal(c.leaf_of[:n], d.leaf_of[:n])


def _replay(stream, n_trees: int, make=C45Tree):
    """Feed the same experiences to a group and to trees alone; every step's flags must agree.

    Returns the group, how many tree adds the compiled call did and left to ``C45Tree.add``, and how many of
    the call's adds it made room for first (``TreeStatistics.make_room``: a new input value, full buffers).
    """
    grouped = [make() for _ in range(n_trees)]
    alone = [make() for _ in range(n_trees)]
    group = TreeGroup(grouped)
    counted = {"left": 0, "room": 0}

    def counting(method, key):
        def call(*args):
            counted[key] += 1
            return method(*args)
        return call

    for tree in grouped:  # (the instances' own methods: the group calls them, the class stays C45Tree)
        tree.add = counting(tree.add, "left")
        tree._statistics.make_room = counting(tree._statistics.make_room, "room")
    for x, outcomes in stream:
        flags = group.add(x, outcomes)
        assert flags == [tree.add(x, y) for tree, y in zip(alone, outcomes)], (x, outcomes)
    for a, b in zip(grouped, alone):
        _same_tree(a, b)
    left = counted["left"]
    return group, n_trees * len(stream) - left, left, counted["room"]


def test_group_on_experiment_2s_stream_gives_the_trees_c45tree_add_gives():
    stream = load()
    n = 3000  # regrows, rebuilt layouts, buffer growth, new outcomes along the way
    inputs = stream["inputs"][:n].tolist()
    outcomes = np.column_stack([stream["changes"][:n], stream["rewards"][:n]]).tolist()
    terminated = stream["terminated"][:n].tolist()
    experiences = [(x, [int(c) for c in row[:-1]] + [float(row[-1]), bool(end)])
                   for x, row, end in zip(inputs, outcomes, terminated)]
    _, done, left, room = _replay(experiences, len(experiences[0][1]))
    assert done > 0.95 * (done + left) and room > 0  # (most adds are ordinary; new values get room and stay so)


@pytest.mark.parametrize("seed", range(3))
def test_group_falls_back_for_new_values_and_outcomes_and_full_buffers(seed):
    """Values and outcomes keep arriving (new rows and columns), and the stream outgrows every buffer."""
    rng = np.random.default_rng(seed)
    experiences = []
    for i in range(700):
        width = 2 + i // 50  # the inputs' ranges widen: new values late in the stream
        x = (int(rng.integers(0, 3)), int(rng.integers(0, width)), float(rng.integers(0, width)) / 2)
        noisy = rng.random() < 0.2
        change = int(rng.integers(-2, 3)) if noisy else int(x[0] - 1)
        reward = float(rng.integers(-3, 3 + i // 100))  # new rewards late in the stream
        experiences.append((x, [change, reward, bool(x[1] == 0 and x[0] == 2)]))
    group, done, left, room = _replay(experiences, 3)
    # Both ways, many times: the call made room for new values and bigger buffers, C45Tree.add took new outcomes.
    assert done > 0 and room > 50 and left > 10
    # The views followed the trees' arrays through every replacement.
    for tree in group.trees:
        _views_hold_the_arrays(tree)


def test_group_takes_inputs_and_outcomes_it_does_not_know_to_c45tree_add():
    experiences = [((0, 1), [1, -1.0]), ((0, 1), [1, -1.0]), ((1, 2), [0, -1.0]), ((1, 2), [0, 5.0]),
                   (np.array([1, 2]), [0, 5.0]),  # an array: checked the careful way
                   ((1.0, 2.0), [np.int64(0), np.float64(5.0)]),  # numpy outcomes
                   ((0, 2), ["left", -1.0]),  # a string outcome
                   ((0, 2), [2**60, -1.0]),  # an integer no float holds exactly
                   ((0, 1), [True, -1.0]), ((0, 2), [1, 0.0]), ((1, 1), [0.0, -0.0]), ((1, 1), [1, 5])]
    _, done, left, _ = _replay(experiences, 2)
    assert done > 0 and left > 0


def test_group_raises_what_c45tree_add_raises():
    group, alone = TreeGroup([C45Tree(), C45Tree()]), [C45Tree(), C45Tree()]
    group.add((0, 1), [0, 1.0])
    with pytest.raises(ValueError, match="NaN") as grouped_error:
        group.add((0, 1), [0, float("nan")])
    with pytest.raises(ValueError, match="NaN") as alone_error:
        alone[0].add((0, 1), 0)
        alone[1].add((0, 1), float("nan"))
    assert str(grouped_error.value) == str(alone_error.value)
    with pytest.raises(ValueError, match="3 values but earlier inputs had 2"):
        group.add((0, 1, 2), [0, 1.0])
    with pytest.raises(ValueError, match="one outcome per tree"):
        group.add((0, 1), [0])


def test_a_group_is_made_of_c45trees_only():
    class MyTree(C45Tree):
        pass

    assert TreeGroup.of([C45Tree(), MyTree()]) is None
    assert TreeGroup.of([]) is None
    with pytest.raises(TypeError, match="C45Tree"):
        TreeGroup([C45Tree(), object()])


class _CountingTree(C45Tree):
    """A student's tree: its own class, so the model adds to it tree by tree."""

    adds = 0

    def add(self, x, y):
        _CountingTree.adds += 1
        return super().add(x, y)


@pytest.mark.parametrize("factory, relative", [(_CountingTree, True), (None, True), (None, False)])
def test_tree_model_gives_the_same_model_with_and_without_the_group(factory, relative):
    stream = load()
    space = StateSpace((int(stream["inputs"][:, 1].max()) + 1, int(stream["inputs"][:, 2].max()) + 1))
    n_actions = int(stream["inputs"][:, 0].max()) + 1
    model = TreeModel(space, n_actions, tree_factory=factory, relative_effects=relative)
    reference = TreeModel(space, n_actions, relative_effects=relative)
    reference._tree_group = None
    _CountingTree.adds = 0
    for i in range(1500):
        action, *state = stream["inputs"][i].tolist()
        next_state = [s + c for s, c in zip(state, stream["changes"][i].tolist())]
        reward, end = float(stream["rewards"][i]), bool(stream["terminated"][i])
        trees = (*reference.feature_trees_, reference.reward_tree_, reference.termination_tree_)
        x = (action, *state)
        changes = [n - s for n, s in zip(next_state, state)] if relative else next_state
        expected = [tree.add(x, y) for tree, y in zip(trees, [*changes, reward, end])]
        assert model.add(tuple(state), action, reward, tuple(next_state), end) == any(expected)
    assert (model._tree_group is None) == (factory is not None)
    assert _CountingTree.adds == (1500 * 4 if factory is not None else 0)
    for mine, theirs in zip((*model.feature_trees_, model.reward_tree_, model.termination_tree_),
                            (*reference.feature_trees_, reference.reward_tree_, reference.termination_tree_)):
        assert mine.to_text() == theirs.to_text()
    np.testing.assert_array_equal(model.to_arrays().rewards, reference.to_arrays().rewards)
    # Trees swapped in after the first adds (as tests and notebooks do) are the ones added to.
    model.reward_tree_ = C45Tree()
    model.add((0, 0), 0, 1.0, (0, 0), False)
    assert model.reward_tree_.n_experiences_ == 1


def _transitions(seed: int, n: int):
    """RL-DT's experiences (action, state, reward, next state, end) whose values and rewards keep arriving."""
    rng = np.random.default_rng(seed)
    for i in range(n):
        width = 2 + i // 60  # new values late in the stream: views and layouts made again
        action, state = int(rng.integers(0, 3)), (int(rng.integers(0, width)), int(rng.integers(0, 4)))
        change = int(rng.integers(-1, 2)) if rng.random() < 0.25 else action - 1
        next_state = (state[0] + change, state[1])
        reward = float(state[0] == 0) - float(rng.random() < 0.1) + float(i // 150)  # new rewards now and then
        yield action, state, reward, next_state, bool(state[1] == 3 and action == 0)


@pytest.mark.parametrize("relative", [True, False])
@pytest.mark.parametrize("seed", range(2))
def test_add_transition_gives_the_trees_and_flags_add_gives(seed, relative, monkeypatch):
    """The compiled call that makes the input and outcomes itself (``add_transition``), and regrows where a test
    changed, against ``add`` with them made in Python, and against the trees alone, at every step."""
    regrown = _count_calls(monkeypatch, C45Tree, "_regrown")
    transitioned, added, alone = ([C45Tree() for _ in range(4)] for _ in range(3))
    group, reference = TreeGroup(transitioned), TreeGroup(added)
    made = 0
    for action, state, reward, next_state, end in _transitions(seed, 600):
        changes = [b - a for a, b in zip(state, next_state)] if relative else list(next_state)
        x, outcomes = (action, *state), (*changes, reward, end)
        flags = group.add_transition(action, state, next_state, reward, end, relative)
        if flags is None:  # (only before each tree has its first experience)
            flags = group.add(x, outcomes)
        else:
            made += 1
        assert flags == reference.add(x, outcomes) == [tree.add(x, y) for tree, y in zip(alone, outcomes)]
        for a, b, c in zip(transitioned, added, alone):
            _same_tree(a, b)
            _same_tree(a, c)
    assert made == 599 and group._transition_call is not None
    assert regrown["calls"] > 50  # (regrowths the compiled call made; those of ``reference`` it did not)


def _count_calls(monkeypatch, owner, name: str) -> dict:
    """Count the calls of ``owner.name`` (a method) in the returned dict: "calls", and "on", the objects called."""
    counted, method = {"calls": 0, "on": []}, getattr(owner, name)

    def counting(self, *args, **kwargs):
        counted["calls"] += 1
        counted["on"].append(self)
        return method(self, *args, **kwargs)

    monkeypatch.setattr(owner, name, counting)
    return counted


def test_a_regrowth_the_compiled_call_cannot_hold_is_left_to_the_tree(monkeypatch):
    """With no room for the old subtree's leaf numbers, ``add_transition`` regrows nothing itself and each tree
    regrows as ``C45Tree.add`` does: the same trees and flags at every step."""
    current_view = TreeGroup._current_view

    def without_room(self):
        view = current_view(self)
        self._dead_leaves = np.zeros(0, dtype=np.int64)
        return view

    monkeypatch.setattr(TreeGroup, "_current_view", without_room)
    regrown = _count_calls(monkeypatch, C45Tree, "_regrown")
    careful = _count_calls(monkeypatch, C45Tree, "_regrow")
    transitioned, alone = [C45Tree() for _ in range(4)], [C45Tree() for _ in range(4)]
    group = TreeGroup(transitioned)
    for action, state, reward, next_state, end in _transitions(0, 400):
        x, outcomes = (action, *state), (*[b - a for a, b in zip(state, next_state)], reward, end)
        flags = group.add_transition(action, state, next_state, reward, end, True)
        if flags is None:
            flags = group.add(x, outcomes)
        assert flags == [tree.add(x, y) for tree, y in zip(alone, outcomes)]
        for a, b in zip(transitioned, alone):
            _same_tree(a, b)
    assert regrown["calls"] == 0
    assert sum(any(tree is grouped for grouped in transitioned) for tree in careful["on"]) > 100


def test_nodes_read_before_a_group_add_show_the_tree_as_it_was_and_read_again_the_tree_as_it_is():
    """The compiled call counts each experience in the trees' own arrays (no Python runs per tree): the nodes a
    reader made before it still show the old counts, and the tree makes new ones when read again."""
    group, alone = TreeGroup([C45Tree() for _ in range(4)]), [C45Tree() for _ in range(4)]
    for action, state, reward, next_state, end in _transitions(3, 80):
        before = [tree.root_ for tree in group.trees if tree.root_ is not None]  # (none before the first add)
        counts = [node.n_experiences for node in before]
        changes = [b - a for a, b in zip(state, next_state)]
        outcomes = (*changes, reward, end)
        flags = group.add_transition(action, state, next_state, reward, end, True)
        if flags is None:
            group.add((action, *state), outcomes)
        for tree, y in zip(alone, outcomes):
            tree.add((action, *state), y)
        assert [node.n_experiences for node in before] == counts
        for grouped, single in zip(group.trees, alone):
            assert grouped.root_.n_experiences == single.root_.n_experiences == grouped.n_experiences_
            assert grouped._statistics.n_experiences == grouped._compiled.n_experiences == grouped.n_experiences_
            assert grouped.to_text() == single.to_text()


def test_add_transition_leaves_what_is_not_python_ints_to_the_caller():
    group, alone = TreeGroup([C45Tree() for _ in range(4)]), [C45Tree() for _ in range(4)]
    assert group.add_transition(0, (1, 2), (1, 3), 0.0, False, True) is None  # no tree has a first experience
    group.add((0, 1, 2), [0, 1, 0.0, False])
    for tree, y in zip(alone, [0, 1, 0.0, False]):
        tree.add((0, 1, 2), y)
    n = group.trees[0].n_experiences_
    for action, state, next_state, reward in [
            (0.0, (1, 2), (1, 3), 0.0), (0, (1.0, 2), (1, 3), 0.0), (0, (1, 2), (1, np.int64(3)), 0.0),
            (0, [1, 2], (1, 3), 0.0), (0, (1, 2), (1, 3), 1), (0, (1, 2, 3), (1, 3, 3), 0.0), (0, (1,), (1,), 0.0),
            (0, (2**60, 2), (1, 3), 0.0), (True, (1, 2), (1, 3), 0.0)]:
        assert group.add_transition(action, state, next_state, reward, False, True) is None
    assert all(tree.n_experiences_ == n for tree in group.trees)  # nothing added
    expected = [tree.add((0, 1, 2), y) for tree, y in zip(alone, [1, 1, 0.5, False])]
    assert group.add_transition(0, (1, 2), (2, 3), 0.5, False, True) == expected == [True, False, True, False]


def test_add_transition_checks_each_state_tuple_it_has_not_seen(monkeypatch):
    """A state tuple found to be Python ints is remembered as that very object (it cannot change); any other
    tuple is checked, however equal: (1.0, 2) == (1, 2) and True == 1, yet they go to the caller."""
    monkeypatch.setattr(tree_group, "_MAX_PLAIN_STATES", 4)
    group = TreeGroup([C45Tree() for _ in range(4)])
    group.add((0, 1, 2), [0, 1, 0.0, False])
    state, next_state = (1, 2), (1, 3)
    assert group.add_transition(0, state, next_state, 0.0, False, True) is not None
    assert group._plain_states == {id(state): state, id(next_state): next_state}
    n = group.trees[0].n_experiences_
    for other in [(1.0, 2), (True, 2), (1, np.int64(2)), (1, 2.0)]:
        assert other == state
        assert group.add_transition(0, other, next_state, 0.0, False, True) is None
        assert group.add_transition(0, state, other, 0.0, False, True) is None
    assert group.trees[0].n_experiences_ == n  # none of them added
    assert group.add_transition(0, state, next_state, 0.0, False, True) is not None  # the remembered ones
    for i in range(3):  # at most _MAX_PLAIN_STATES remembered: then it starts again
        assert group.add_transition(0, (1, 2 + i), (1, 3 + i), 0.0, False, True) is not None
        assert len(group._plain_states) <= 4
    for twin in (copy.deepcopy(group), pickle.loads(pickle.dumps(group))):  # ids are this process's objects'
        assert twin._plain_states == {}


def test_a_tree_with_views_copies_and_pickles():
    group = TreeGroup([C45Tree(), C45Tree()])
    for i in range(40):
        group.add((i % 3, i % 5), [i % 2, float(i % 3 == 0)])
    tree = group.trees[0]
    assert tree._statistics._view is not None and tree._compiled._view is not None
    twins = (copy.deepcopy(tree), pickle.loads(pickle.dumps(tree)))
    changed = tree.add((1, 1), 1)
    for twin in twins:
        assert twin._statistics._view is None and twin._compiled._view is None
        assert twin.add((1, 1), 1) == changed
        assert twin.to_text() == tree.to_text()


@njit
def _view_data(statistics, tree):  # pragma: no cover
    return (statistics.inputs.ctypes.data, statistics.rows.ctypes.data, statistics.outcome_column.ctypes.data,
            statistics.tables.ctypes.data, statistics.branch_counts.ctypes.data, statistics.margins.ctypes.data,
            statistics.xlogx.ctypes.data, tree.feature.ctypes.data, tree.children.ctypes.data,
            tree.leaf_counts.ctypes.data, tree.leaf_probabilities.ctypes.data, tree.leaf_of.ctypes.data)


def _views_hold_the_arrays(tree: C45Tree) -> None:
    """A tree's views, where kept, share the memory of the arrays the tree keeps now."""
    statistics, compiled = tree._statistics, tree._compiled
    if statistics._view is None or compiled._view is None:
        return
    arrays = (statistics.inputs, statistics.rows, statistics.outcome_column, statistics.tables,
              statistics.branch_counts, statistics.margins, statistics.xlogx, compiled.feature, compiled.children,
              compiled.leaf_counts, compiled.leaf_probabilities, compiled.leaf_of)
    assert list(_view_data(statistics._view, compiled._view)) == [array.ctypes.data for array in arrays]


def test_a_replaced_array_drops_the_view():
    group = TreeGroup([C45Tree()])
    for i in range(10):
        group.add((i % 2, i % 3), [i % 2])
    compiled = group.trees[0]._compiled
    view = compiled._view
    assert view is not None and view._type == tree_group._TREE_VIEW
    compiled._reserve(4 * len(compiled.feature), 0)  # every node array replaced by a larger one
    assert compiled._view is None
    group.add((1, 1), [1])
    assert compiled._view is not None and compiled._view is not view
    _views_hold_the_arrays(group.trees[0])


def test_a_model_copies_and_pickles_and_its_copy_learns_on_its_own():
    model = TreeModel(StateSpace((3, 4)), 2)
    for i in range(60):
        model.add((i % 3, i % 4), i % 2, float(i % 5), ((i + 1) % 3, i % 4), False)
    before = model.reward_tree_.to_text()
    for twin in (copy.deepcopy(model), pickle.loads(pickle.dumps(model))):
        for i in range(30):
            twin.add((i % 3, 3), 1, 7.0, (i % 3, 0), True)
        assert model.reward_tree_.n_experiences_ == 60 and model.reward_tree_.to_text() == before
        assert twin.reward_tree_.n_experiences_ == 90 and twin._tree_group.trees[-2] is twin.reward_tree_
        assert twin.termination_tree_.outcomes_ == [False, True]


def test_trees_of_a_group_may_differ_in_min_gain_and_in_what_they_saw():
    rng = np.random.default_rng(7)
    grouped = [C45Tree(min_gain=0.0), C45Tree(min_gain=0.05)]
    alone = [C45Tree(min_gain=0.0), C45Tree(min_gain=0.05)]
    group = TreeGroup(grouped)
    for i in range(400):
        x = (int(rng.integers(0, 3)), int(rng.integers(0, 6)))
        outcomes = [int(x[0] == 1 or rng.random() < 0.1), float(x[1] > 2)]
        if i % 37 == 5:  # a tree added to on its own: the trees hold different experiences from then on
            assert grouped[0].add(x, outcomes[0]) == alone[0].add(x, outcomes[0])
            continue
        assert group.add(x, outcomes) == [tree.add(x, y) for tree, y in zip(alone, outcomes)]
    assert grouped[0].n_experiences_ != grouped[1].n_experiences_
    for a, b in zip(grouped, alone):
        _same_tree(a, b)


def test_trees_of_a_group_that_number_their_rows_differently_find_their_own_rows():
    # The compiled call checks the table rows the tree before found first (trees that saw the same inputs number
    # them alike); a tree that saw other values first numbers them otherwise and must find its own.
    rng = np.random.default_rng(11)
    grouped, alone = [C45Tree() for _ in range(3)], [C45Tree() for _ in range(3)]
    for trees in (grouped, alone):
        trees[1].add((7, 9), 1)  # values the others never see: tree 1's rows are numbered from 2 on
    group = TreeGroup(grouped)
    compiled = 0
    for _ in range(300):
        x = (int(rng.integers(0, 3)), int(rng.integers(0, 4)))
        outcomes = [int(x[0] == 1), int(x[1] > 1 or rng.random() < 0.2), float(x[0] == x[1])]
        group._results[:, 0] = tree_group.NOT_ORDINARY
        assert group.add(x, outcomes) == [tree.add(x, y) for tree, y in zip(alone, outcomes)]
        compiled += (group._results[:, 0] != tree_group.NOT_ORDINARY).all()
    assert compiled > 250  # (the first adds of each value are C45Tree.add's)
    rows = [tree._statistics.value_row for tree in grouped]
    assert rows[0] == rows[2] and rows[1][0][0] != rows[0][0][0]
    for a, b in zip(grouped, alone):
        _same_tree(a, b)


def test_trees_that_got_the_same_new_rows_share_one_layout_and_the_others_make_their_own():
    """A new input value reaches every tree of a group: the call makes room for it in each (new rows) and the trees
    whose rows are alike take one layout, as the tree before them made it; a tree numbering its rows otherwise lays
    out its own.  Each is the layout its rows give."""
    from rldt_course.tree_engine import CandidateLayout

    grouped, alone = [C45Tree() for _ in range(3)], [C45Tree() for _ in range(3)]
    for trees in (grouped, alone):
        trees[1].add((7, 9), 1)  # tree 1 numbers its rows otherwise
    group = TreeGroup(grouped)
    rng = np.random.default_rng(5)
    for i in range(200):
        x = (int(rng.integers(0, 2 + i // 40)), int(rng.integers(0, 3)))  # new values now and then
        outcomes = [int(x[0] == 1), int(x[1] > 1), float(x[0] == x[1])]
        assert group.add(x, outcomes) == [tree.add(x, y) for tree, y in zip(alone, outcomes)]
    statistics = [tree._statistics for tree in grouped]
    assert statistics[0]._layout is statistics[2]._layout and statistics[1]._layout is not statistics[0]._layout
    for one in statistics:
        fresh = CandidateLayout.build(one.row_feature, one.row_value)
        for name in ("order", "row_feature", "row_value", "block", "feature_of_row", "value_of_row"):
            np.testing.assert_array_equal(getattr(one._layout, name), getattr(fresh, name))
    for a, b in zip(grouped, alone):
        _same_tree(a, b)


@pytest.mark.parametrize("seed", range(2))
def test_a_regrowth_through_the_views_is_the_regrowth_without_them(seed, monkeypatch):
    """While a group's views are current, a regrowth hands the arrays over in them (``_regrow_viewed``); the trees
    are at every step the trees that regrow with the arrays one by one (trees alone keep no views)."""
    from rldt_course import tree_engine

    calls = {"viewed": 0, "one by one": 0}
    viewed, one_by_one = tree_engine._regrow_viewed, tree_engine._regrow_in_place

    def counted_viewed(*args):
        calls["viewed"] += 1
        return viewed(*args)

    def counted_one_by_one(*args):
        calls["one by one"] += 1
        return one_by_one(*args)

    monkeypatch.setattr(tree_engine, "_regrow_viewed", counted_viewed)
    monkeypatch.setattr(tree_engine, "_regrow_in_place", counted_one_by_one)
    rng = np.random.default_rng(seed)
    grouped = [C45Tree() for _ in range(3)]
    alone = [C45Tree() for _ in range(3)]
    group = TreeGroup(grouped)
    for i in range(500):
        width = 2 + i // 60  # new values now and then: layouts rebuilt, views made again
        x = (int(rng.integers(0, 3)), int(rng.integers(0, width)), int(rng.integers(0, 4)))
        change = int(rng.integers(-1, 2)) if rng.random() < 0.25 else int(x[0] - 1)
        outcomes = [change, float(x[1] == 0) - float(rng.random() < 0.1), bool(x[2] == 3 and x[0] == 0)]
        assert group.add(x, outcomes) == [tree.add(x, y) for tree, y in zip(alone, outcomes)], i
        for a, b in zip(grouped, alone):
            _same_tree(a, b)
    assert calls["viewed"] > 50 and calls["one by one"] > 50  # (the trees alone regrew one by one)
    for tree in group.trees:
        _views_hold_the_arrays(tree)


def test_the_result_rows_say_no_regrowth_unless_this_call_made_one():
    """``results[t, 5]`` is the status of a regrowth the last compiled call made, ``_NOT_REGROWN`` otherwise: also
    after a call where every tree saw a pure leaf's outcome again (it returns early), not the status left from an
    earlier call's regrowth."""
    group = TreeGroup([C45Tree() for _ in range(4)])
    regrowths = quiet_after_regrowth = 0
    last_regrew = False
    for action, state, reward, next_state, end in _transitions(0, 600):
        flags = group.add_transition(action, state, next_state, reward, end, True)
        if flags is None:
            group.add((action, *state), (*[b - a for a, b in zip(state, next_state)], reward, end))
            continue
        statuses = group._results[:, 5]
        regrew = bool((statuses != tree_group._NOT_REGROWN).any())
        if not any(flags):
            assert not regrew  # nothing changed, nothing regrown: no status of an earlier call left
            quiet_after_regrowth += last_regrew
        regrowths += regrew
        last_regrew = regrew
    assert regrowths > 20 and quiet_after_regrowth > 0  # (the case that left a stale status happened)


@leaf_njit
def _read_without_counting(tree, statistics, node):  # compiled without numba's reference counting
    tree.size[node] += 1  # (an element written through a field read)
    return tree.feature[node], tree.size[node], statistics.inputs.shape[0], statistics.min_gain, tree.n_columns


@njit
def _read(tree, statistics, node, counting):
    """The fields read with the reference counting on (``counting``), else by ``_read_without_counting``, called from
    compiled code as the engine calls such kernels (a view handed to one from Python is never released)."""
    if not counting:
        return _read_without_counting(tree, statistics, node)
    tree.size[node] += 1
    return tree.feature[node], tree.size[node], statistics.inputs.shape[0], statistics.min_gain, tree.n_columns


def test_kernels_with_and_without_reference_counting_read_the_views_fields_and_keep_their_counts():
    """The views' fields read as borrowed where the runtime is off (``tree_group._register_view``), counted where it
    is on: both read the arrays themselves, and once the views are gone the arrays are held by nothing else
    (a count taken and not dropped would keep them; one dropped and not taken would free them early)."""
    import gc
    import sys

    tree = C45Tree()
    for i in range(30):
        tree.add((i % 3, i % 5), i % 2)
    compiled, statistics = tree._compiled, tree._statistics
    sizes, inputs = compiled.size, statistics.inputs
    before = sys.getrefcount(sizes), sys.getrefcount(inputs)
    tree_view_, statistics_view_ = tree_group.tree_view(compiled), tree_group.statistics_view(statistics)
    root = compiled.root
    size = int(sizes[root])
    for k in range(1000):
        feature, new_size, n_rows, min_gain, n_columns = _read(tree_view_, statistics_view_, root, k % 2 == 1)
        assert (feature, new_size, n_rows, min_gain, n_columns) == (
            compiled.feature[root], size + k + 1, len(inputs), statistics.min_gain, len(compiled.outcomes))
    assert sizes[root] == size + 1000  # (the very array: not a copy)
    compiled._view = statistics._view = None
    del tree_view_, statistics_view_
    gc.collect()
    assert (sys.getrefcount(sizes), sys.getrefcount(inputs)) == before
