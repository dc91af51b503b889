"""RL-DT's UPDATE-MODEL in one compiled call: one experience added to all of a model's C4.5 trees.

``models.TreeModel.add`` gives the same input ``x = <a, s_1, ..., s_n>`` to every tree of the
model (one per state feature, the reward tree, the termination tree), each with its own outcome.
Adding it tree by tree (``C45Tree.add``) costs mostly Python: checking ``x`` again for every
tree, looking up its values, and handing some thirty arrays to the compiled
``tree_engine.add_experience`` of each tree, which numba unpacks one argument at a time.

``TreeGroup.add`` does the same adds, with the same results, in one compiled call:

* Each tree's arrays are reachable through two **compiled views** (numba structrefs that share
  the arrays' memory): one of its ``TreeStatistics``, one of its flattened ``CompiledTree``.
  A view is made once and kept until its owner replaces one of the arrays (``tree_engine._Viewed``
  drops it then), and one compiled object holds every tree's views, so the call hands over one
  argument instead of thirty per tree.
* The call does, for each tree, what ``TreeStatistics.store`` and ``C45Tree.add`` do for an
  *ordinary* experience: one whose input values and outcome the tree has seen before and for
  which its buffers have room.  It writes the experience to the buffers, runs
  ``add_experience`` on the two views themselves (the kernels of ``tree_engine.add_experience_viewed``,
  compiled without numba's reference counting: see ``_register_view``) and counts the experience in
  the tree's own arrays; the tree's growth (``C45Tree._regrow``) and the rest of ``add`` then follow
  in Python, as ``add`` itself does them (``C45Tree._updated``).
* A tree the experience is not ordinary for is left untouched.  For an input value new to it or a
  full buffer, the group makes room as ``C45Tree.add`` would first (``TreeStatistics.make_room``:
  new rows, bigger buffers; trees given the same rows share one layout) and the call adds it
  again.  Anything else (a new outcome, the first experience, an input or outcome ``add`` would
  check the careful way) gets ``C45Tree.add`` itself.  The trees are independent, so each tree
  ends up exactly as ``C45Tree.add`` would leave it, whichever way it went.

``TreeGroup.add_transition`` is ``add`` for ``TreeModel.add``'s experience as the agents give it (a
state-action and the next state as Python ints): the call makes the input and the outcomes itself,
and is called without numba's dispatcher, so that a step costs one compiled call and little Python.
It also regrows the subtrees itself (``tree_engine._regrow_viewed``, what ``C45Tree._regrow`` runs,
with the trees' counts of nodes, leaves and slots moved in the views' count arrays); Python keeps
what the routing needs of each regrowth (``C45Tree._regrown``).  A regrowth the arrays are too small
for goes the careful way.  ``add_transition_changes`` gives the same flags as the bits of an int, and
``add_checked_transition`` is the same add for a caller that checked the experience itself (RL-DT's
observe, through ``TreeModel.add_counted``), counting the agent's visit in the same call.

A group is made only of ``C45Tree`` objects (exactly that class): a student's own tree, or a
subclass, gets its own ``add``.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np
from numba import types
from numba.core import cgutils, imputils
from numba.core.datamodel import default_manager, models
from numba.core.extending import infer_getattr, lower_getattr_generic, lower_setattr_generic
from numba.core.runtime.nrtdynmod import _meminfo_struct_type
from numba.core.typing.templates import AttributeTemplate
from numba.experimental import structref
from numba.typed import List

from rldt_course.jit import entry_point, leaf_njit, njit
from rldt_course.tree_engine import (LEAF_CHANGED, LEAF_SAME, NEEDS_ROOM, REGROW, CompiledTree, TreeStatistics, _Viewed,
                                     _first_changed_split, _regrow_viewed, count_experience, mostly_unreachable, path_depth,
                                     plain_input, what_was_found)
from rldt_course.trees import C45Tree

__all__ = ["TreeGroup"]

# An experience the compiled call left to ``C45Tree.add`` (the first value of a tree's result row).
NOT_ORDINARY = -1
# A tree's result row: what ``add_experience`` found, node, parent, true branch, leaf number (``_add_to_group``), then
# what ``_add_transition``'s regrowth returned (-1: none was made here), the new subtree's root, and where the old
# subtree's leaf numbers are in the group's buffer of them (start, how many), and whether replaced subtrees then take
# most of the tree's arrays (``CompiledTree.mostly_unreachable``, 1 or 0).
_RESULT_COLUMNS = 10
_NOT_REGROWN = -1
_EVERY_TREE = np.zeros(0, dtype=np.bool_)  # _add_to_group's ``only`` for every tree of the group
_NO_COUNTS = np.zeros((0, 0), dtype=np.int64)  # _add_transition's counts when it counts nothing
_NUMBERS = (int, float, bool)
_EXACT = 2**53  # integers up to this are exactly floats: compared as floats, they compare as Python compares them
# At most this many state tuples are remembered as checked by TreeGroup.add_transition (then it starts again).
_MAX_PLAIN_STATES = 1 << 14


# --------------------------------------------------------------------------------------------
# The compiled views
# --------------------------------------------------------------------------------------------
class _ViewType(types.StructRef):
    """A view's numba type: its fields typed as the values they hold, not as literals."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(kind)) for name, kind in fields)


def _register_view(view_type: type) -> type:
    """``structref.register(view_type)``, but with fields that compiled code without reference counting may read.

    numba's own reading of a structref's field asks for its runtime, so kernels compiled without it
    (``leaf_njit``) could not take a view.  This one finds the fields as numba's does (the payload the
    structref's memory block points to) and returns the field *borrowed* in such kernels: no count taken,
    none dropped, safe while the view holds the array, which a kernel that only reads fields and writes
    array elements never changes.  Where the runtime is on, it takes the count numba's reading takes.
    Writing a field (the views' constructors) is as numba's: it needs the runtime.

    Such kernels take views from compiled code only: handed one from Python, a kernel without the
    runtime never drops the count the view's unboxing took, and the view (with its arrays) is never freed.
    """
    default_manager.register(view_type, models.StructRefModel)

    @infer_getattr
    class _Fields(AttributeTemplate):
        key = view_type

        def generic_resolve(self, typ, attr):
            return typ.field_dict.get(attr)

    @lower_getattr_generic(view_type)
    def _read(context, builder, typ, value, attr):
        field = getattr(_payload(context, builder, typ, value), attr)
        return imputils.impl_ret_borrowed(context, builder, typ.field_dict[attr], field)

    @lower_setattr_generic(view_type)
    def _write(context, builder, signature, arguments, attr):
        typ, value_type = signature.args
        view, value = arguments
        payload = _payload(context, builder, typ, view)
        new = context.cast(builder, value, value_type, typ.field_dict[attr])
        old = getattr(payload, attr)
        context.nrt.incref(builder, value_type, new)
        context.nrt.decref(builder, value_type, old)  # (after the incref: the new value may be the old one)
        setattr(payload, attr, new)

    return view_type


def _payload(context, builder, typ, value):
    """The fields of structref ``value`` (of type ``typ``): the payload its memory block's data pointer points to,
    found as numba's runtime finds it (``NRT_MemInfo_data_fast``, on the memory block's layout numba defines)."""
    meminfo = cgutils.create_struct_proxy(typ)(context, builder, value=value).meminfo
    block = builder.bitcast(meminfo, _meminfo_struct_type.as_pointer())
    data = builder.load(cgutils.gep(builder, block, 0, _MEMINFO_DATA))
    payload_type = typ.get_data_type()
    data = builder.bitcast(data, context.data_model_manager[payload_type].get_value_type().as_pointer())
    return cgutils.create_struct_proxy(payload_type)(context, builder, ref=data)


# The data pointer's place in numba's memory block (refcount, destructor, its argument, data, size).
_MEMINFO_DATA = 3


@_register_view
class StatisticsViewType(_ViewType):
    """numba's type of a ``StatisticsView``."""


class StatisticsView(structref.StructRefProxy):
    """A ``TreeStatistics``' arrays as compiled code sees them (the same memory), with its layout and outcomes.

    ``outcome_values[k]`` is the outcome of table column k as a float (NaN where it is not a
    number a float holds exactly: no outcome given as a float finds it, so ``add`` decides).
    """


_STATISTICS_FIELDS = ("inputs", "rows", "outcome_column", "tables", "branch_counts", "margins", "xlogx", "order",
                      "block", "feature_of_row", "value_of_row", "row_feature", "row_value", "outcome_values", "min_gain",
                      "count", "free")
structref.define_constructor(StatisticsView, StatisticsViewType, list(_STATISTICS_FIELDS))
structref.define_boxing(StatisticsViewType, StatisticsView)


@_register_view
class TreeViewType(_ViewType):
    """numba's type of a ``TreeView``."""


class TreeView(structref.StructRefProxy):
    """A ``CompiledTree``'s arrays as compiled code sees them (the same memory); ``n_columns`` its outcome columns
    (-1: it keeps no ``table_column``, so it is never updated here)."""


_TREE_FIELDS = ("feature", "low", "high", "children", "is_leaf", "leaf_number", "slot", "size", "value", "numeric",
                "gain", "first", "one_input", "leaf_counts", "leaf_probabilities", "leaf_of", "table_column",
                "n_columns", "counters")
structref.define_constructor(TreeView, TreeViewType, list(_TREE_FIELDS))
structref.define_boxing(TreeViewType, TreeView)


@_register_view
class GroupViewType(_ViewType):
    """numba's type of a ``GroupView``."""


class GroupView(structref.StructRefProxy):
    """Every tree's two views in one object (compiled code takes one argument, not one per view)."""


structref.define_constructor(GroupView, GroupViewType, ["statistics", "trees"])
structref.define_boxing(GroupViewType, GroupView)


@njit
def _statistics_view(inputs, rows, outcome_column, tables, branch_counts, margins, xlogx, order, block,
                     feature_of_row, value_of_row, row_feature, row_value, outcome_values, min_gain, count,
                     free):  # pragma: no cover
    return StatisticsView(inputs, rows, outcome_column, tables, branch_counts, margins, xlogx, order, block,
                          feature_of_row, value_of_row, row_feature, row_value, outcome_values, min_gain, count, free)


@njit
def _tree_view(feature, low, high, children, is_leaf, leaf_number, slot, size, value, numeric, gain, first,
               one_input, leaf_counts, leaf_probabilities, leaf_of, table_column, n_columns,
               counters):  # pragma: no cover
    return TreeView(feature, low, high, children, is_leaf, leaf_number, slot, size, value, numeric, gain, first,
                    one_input, leaf_counts, leaf_probabilities, leaf_of, table_column, n_columns, counters)


@njit
def _group_view(statistics_view, tree_view):  # pragma: no cover
    """A group view holding one tree's views (``_set_member`` puts the others in)."""
    statistics = List()
    statistics.append(statistics_view)
    trees = List()
    trees.append(tree_view)
    return GroupView(statistics, trees)


@njit
def _set_member(group, t, statistics_view, tree_view):  # pragma: no cover
    """Tree t's views in the group view (t at most the number of trees in it so far)."""
    if t == len(group.statistics):
        group.statistics.append(statistics_view)
        group.trees.append(tree_view)
    else:
        group.statistics[t] = statistics_view
        group.trees[t] = tree_view


def _as_float(outcome: Any) -> float:
    """An outcome as the float that compares with others as Python compares it; NaN if there is none."""
    kind = type(outcome)
    if kind is float:
        return outcome
    if (kind is int or kind is bool) and -_EXACT <= outcome <= _EXACT:
        return float(outcome)
    return math.nan  # (matches nothing: such an outcome is looked up by ``add`` itself)


def _array(dtype: Any, ndim: int) -> types.Array:
    return types.Array(dtype, ndim, "C")


# What each field of a view is, as the engine makes the arrays (C-contiguous, writable): every tree's views
# must have these types to sit in one group.  An array made otherwise gives a view of another type, and then
# the trees add one by one (``C45Tree.add``).
_STATISTICS_VIEW = StatisticsViewType(list(zip(_STATISTICS_FIELDS, (
    _array(types.float64, 2), _array(types.int64, 2), _array(types.int64, 1), _array(types.int32, 3),
    _array(types.int64, 3), _array(types.int64, 1), _array(types.int64, 1), _array(types.int64, 1),
    _array(types.int64, 1), _array(types.int64, 1), _array(types.float64, 1), _array(types.int64, 1),
    _array(types.float64, 1), _array(types.float64, 1), types.float64, _array(types.int64, 1),
    _array(types.int64, 1)))))
_TREE_VIEW = TreeViewType(list(zip(_TREE_FIELDS, (
    _array(types.int64, 1), _array(types.float64, 1), _array(types.float64, 1), _array(types.int64, 1),
    _array(types.boolean, 1), _array(types.int64, 1), _array(types.int64, 1), _array(types.int64, 1),
    _array(types.float64, 1), _array(types.boolean, 1), _array(types.int64, 1), _array(types.int64, 1),
    _array(types.boolean, 1), _array(types.int64, 2), _array(types.float64, 2), _array(types.int64, 1),
    _array(types.int64, 1), types.int64, _array(types.int64, 1)))))


def statistics_view(statistics: TreeStatistics) -> StatisticsView | None:
    """The kept view of ``statistics``, made again if one of its arrays was replaced since (None: arrays
    not as the engine makes them)."""
    view = statistics._view
    if view is None:
        layout = statistics.layout()  # (before the view: making the layout drops the view)
        outcome_values = np.array([_as_float(outcome) for outcome in statistics.outcome_list], dtype=np.float64)
        view = _statistics_view(statistics.inputs, statistics.rows, statistics.outcome_column, statistics.tables,
                                statistics.branch_counts, statistics.margins, statistics.xlogx, layout.order,
                                layout.block, layout.feature_of_row, layout.value_of_row, layout.row_feature,
                                layout.row_value, outcome_values, float(statistics.min_gain), statistics.count,
                                statistics._free)
        if view._type != _STATISTICS_VIEW:
            return None
        statistics._view = view
    return view


def tree_view(compiled: CompiledTree) -> TreeView | None:
    """The kept view of ``compiled``, made again if one of its arrays was replaced since (None: arrays not as
    the engine makes them)."""
    view = compiled._view
    if view is None:
        table_column = compiled.table_column
        n_columns = len(compiled.outcomes)
        if table_column is None:  # (a tree flattened from nodes: not one C45Tree keeps)
            table_column, n_columns = np.zeros(0, dtype=np.int64), -1
        view = _tree_view(compiled.feature, compiled.low, compiled.high, compiled.children, compiled.is_leaf,
                          compiled.leaf_number, compiled.slot, compiled.size, compiled.value, compiled.numeric,
                          compiled.gain, compiled.first, compiled.one_input, compiled.leaf_counts,
                          compiled.leaf_probabilities, compiled.leaf_of, table_column, n_columns, compiled.counters)
        if view._type != _TREE_VIEW:
            return None
        compiled._view = view
    return view


# --------------------------------------------------------------------------------------------
# The compiled call
# --------------------------------------------------------------------------------------------
@leaf_njit
def _row_of_value(block, order, value_of_row, f, value):  # pragma: no cover
    """The table row of input ``f`` = ``value`` (-1: a value the tree has not seen), by bisection of the layout."""
    if f + 1 >= block.shape[0]:
        return -1
    low, high = block[f], block[f + 1]
    while low < high:
        middle = (low + high) // 2
        if value_of_row[order[middle]] < value:
            low = middle + 1
        else:
            high = middle
    if low < block[f + 1] and value_of_row[order[low]] == value:
        return order[low]
    return -1


@njit
def _add_to_group(group, x, outcomes, rows, results, only):  # pragma: no cover
    """Add ``x`` with ``outcomes[t]`` to tree t of the group, each tree for which the experience is ordinary
    (``only``, bool per tree: only the trees it marks, their rows of ``results`` alone written; empty: every tree).

    Tree t's experience gets the index its statistics' count gives, and is counted there and in its flattened
    tree (both ``n_experiences``) once added.  ``rows`` is scratch for one input's table rows.  Per tree,
    ``results[t]`` is ``add_experience``'s (what was found, node, parent, true branch, leaf number), or ``NOT_ORDINARY``
    first when the tree was left untouched.  Each tree is checked fully before it is written to.
    Returns whether every tree found ``LEAF_SAME`` (the most common step: nothing else to do).
    """
    every_statistics, every_tree = group.statistics, group.trees
    n_same = 0
    # The trees of a group mostly number their table rows alike (they see the same inputs in the same order), so
    # the rows one tree found are checked first in the next: a row holding this input and value is the one.
    rows_known = False
    for t in range(results.shape[0]):
        if only.shape[0] and not only[t]:
            continue
        results[t, 0] = NOT_ORDINARY
        statistics = every_statistics[t]
        tree = every_tree[t]
        index, rows_known, root, n_outcomes, depth = _stored(statistics, tree, x, outcomes[t], rows, rows_known)
        if index < 0:
            continue
        # add_experience_viewed, its kernels called here (each compiled call with the runtime on counts its
        # arguments, and this runs for every tree at every step).
        walk = np.empty((6, depth), dtype=np.int64)
        status, leaf, number, first_uncertain = count_experience(tree, statistics, root, index, n_outcomes, walk)
        changed = -1
        if first_uncertain >= 0:
            changed = _first_changed_split(tree, statistics, walk, first_uncertain, n_outcomes)
        found, node, parent, went_true, leaf = what_was_found(walk, status, leaf, number, changed)
        _count_added(statistics, tree, index)
        results[t, 0] = found
        results[t, 1] = node
        results[t, 2] = parent
        results[t, 3] = went_true
        results[t, 4] = leaf
        n_same += found == LEAF_SAME
    return n_same == results.shape[0]


# The per-tree work of _add_to_group, compiled without reference counting (leaf_njit, on the views' fields read
# as borrowed, see _register_view): the checks and writes read some twenty fields of the two views.
@leaf_njit
def _stored(statistics, tree, x, outcome, rows, rows_known):  # pragma: no cover
    """``TreeStatistics.store``'s writes of input ``x`` with ``outcome`` if the experience is ordinary for the tree:
    (its index, -1 if it is not, and nothing was written; whether ``rows`` holds ``x``'s table rows; the tree's root;
    its number of outcomes; the depth of ``x``'s path, ``path_depth``)."""
    d = rows.shape[0]
    index = statistics.count[0]
    inputs, xlogx, outcome_values = statistics.inputs, statistics.xlogx, statistics.outcome_values
    leaf_of, table_column = tree.leaf_of, tree.table_column
    n_outcomes = outcome_values.shape[0]
    # Room in the buffers, and no column missing in the flattened tree (store and add would make them).
    if (inputs.shape[1] != d or index >= inputs.shape[0] or index + 1 >= xlogx.shape[0]
            or index >= leaf_of.shape[0] or tree.n_columns != n_outcomes or table_column.shape[0] != n_outcomes):
        return -1, rows_known, -1, n_outcomes, 0
    column = -1
    for k in range(n_outcomes):
        if outcome_values[k] == outcome:
            column = k
            break
    if column < 0:  # a new outcome (or one to check the careful way)
        return -1, rows_known, -1, n_outcomes, 0
    value_of_row, feature_of_row = statistics.value_of_row, statistics.feature_of_row
    if rows_known:
        for f in range(d):
            row = rows[f]
            if row >= value_of_row.shape[0] or feature_of_row[row] != f or value_of_row[row] != x[f]:
                rows_known = False
                break
    if not rows_known:
        order, block = statistics.order, statistics.block
        for f in range(d):
            rows[f] = _row_of_value(block, order, value_of_row, f, x[f])
            if rows[f] < 0:  # a new input value
                return -1, False, -1, n_outcomes, 0
        rows_known = True
    # TreeStatistics.store's writes (then C45Tree.add's compiled bookkeeping, add_experience_viewed).
    input_rows = statistics.rows
    for f in range(d):
        inputs[index, f] = x[f]
        input_rows[index, f] = rows[f]
    statistics.outcome_column[index] = column
    root = tree.counters[1]
    return index, rows_known, root, n_outcomes, path_depth(tree, x, root)


@leaf_njit
def _count_added(statistics, tree, index):  # pragma: no cover
    """The experience ``index`` counted, in the tree's statistics and its flattened tree (their n_experiences)."""
    statistics.count[0] = index + 1
    tree.counters[0] = index + 1


@njit
def _add_transition(group, action, state, next_state, reward, terminated, relative, results, dead_leaves, counts,
                    count_row, count_column):  # pragma: no cover
    """``_add_to_group`` of RL-DT's experience, its input and outcomes made here: x = <action, state>, and the
    outcome of feature tree i the change next_state[i] - state[i] (``relative``) or next_state[i], then the
    reward and the termination flag, each as the float ``_as_float`` makes of it (NaN: a change too large to be
    exactly a float).  The values are integers of at most 2**53 in magnitude (``TreeGroup.add_transition``).

    Then the growth ``C45Tree._updated`` starts where a tree's test changed (``REGROW``) or a leaf that may
    split saw a new distribution (``LEAF_CHANGED``): the regrowth of ``TreeStatistics.regrow``
    (``_regrow_viewed``), its counts moved in the views.  ``results[t, 5:]`` say what it returned
    (``_NOT_REGROWN`` where none was made here, whatever the call returns), and the old subtree's leaf numbers
    are copied to ``dead_leaves``, the trees one after the other (a tree whose leaves might not fit is left to
    ``C45Tree``).

    Returns which trees found more than ``LEAF_SAME``, bit t for tree t (0: every tree found it, the most
    common step), or -1 when a tree was left untouched (``NOT_ORDINARY``) or there are too many trees for the
    bits: then ``results`` tells, tree by tree, and nothing was regrown.

    ``counts[count_row, count_column]`` is counted up by one first, unless ``count_row`` is -1 (RL-DT's visits).
    """
    if count_row >= 0:
        counts[count_row, count_column] += 1
    n = len(state)
    x = np.empty(n + 1)
    outcomes = np.empty(n + 2)
    x[0] = action
    for i in range(n):
        x[i + 1] = state[i]
        outcome = next_state[i] - state[i] if relative else next_state[i]
        outcomes[i] = outcome if -_EXACT <= outcome <= _EXACT else np.nan
    outcomes[n] = reward
    outcomes[n + 1] = 1.0 if terminated else 0.0
    every_same = _add_to_group(group, x, outcomes, np.empty(n + 1, dtype=np.int64), results, _EVERY_TREE)
    for t in range(results.shape[0]):  # (none regrown yet: no row keeps the status of an earlier call)
        results[t, 5] = _NOT_REGROWN
    if every_same:
        return 0
    if results.shape[0] > 62:
        return -1
    changed = 0
    for t in range(results.shape[0]):
        if results[t, 0] == NOT_ORDINARY:
            return -1
        if results[t, 0] != LEAF_SAME:
            changed |= 1 << t
    at = 0
    for t in range(results.shape[0]):
        found = results[t, 0]
        tree = group.trees[t]
        # (A tree without its table columns regrows the careful way; its leaves fit: at most all it numbered.)
        if (found != REGROW and found != LEAF_CHANGED) or tree.n_columns < 0 \
                or dead_leaves.shape[0] - at < tree.leaf_probabilities.shape[0]:
            continue
        statistics = group.statistics[t]
        status, new_top, _, _, _, _, _, leaves = _regrow_viewed(statistics, tree, results[t, 1], results[t, 2],
                                                                results[t, 3] != 0, statistics.count[0] - 1)
        results[t, 5] = status
        results[t, 6] = new_top
        results[t, 7] = at
        results[t, 8] = leaves.shape[0]
        # (CompiledTree.mostly_unreachable, read here rather than through its counted properties in Python)
        results[t, 9] = mostly_unreachable(tree.counters[2], tree.counters[4])
        for i in range(leaves.shape[0]):
            dead_leaves[at + i] = leaves[i]
        at += leaves.shape[0]
    return changed


# --------------------------------------------------------------------------------------------
# The group
# --------------------------------------------------------------------------------------------
class TreeGroup:
    """C4.5 trees that learn from the same inputs, each with its own outcomes: RL-DT's model trees.

    Parameters
    ----------
    trees : sequence of C45Tree
        The trees, exactly ``C45Tree`` objects (see ``of``).
    """

    def __init__(self, trees: Sequence[C45Tree]) -> None:
        self.trees = tuple(trees)
        for tree in self.trees:
            if type(tree) is not C45Tree:
                raise TypeError(f"a TreeGroup holds C45Tree objects, got {type(tree).__name__}: add to it tree by tree")
        self._statistics = [tree._statistics for tree in self.trees]  # (a tree keeps its statistics for good)
        self._results = np.zeros((len(self.trees), _RESULT_COLUMNS), dtype=np.int64)
        self._dead_leaves = np.zeros(0, dtype=np.int64)  # _add_transition's copies of regrown subtrees' leaf numbers
        self._rows = np.zeros(0, dtype=np.int64)
        self._members: list[tuple] = []  # per tree, the two views in the group view
        self._group: GroupView | None = None
        self._checked_at = -1  # _Viewed.assignments when the group's views were last found current
        self._compiled: list[CompiledTree] = []  # each tree's flattened tree, as the group view holds it
        self._transition_call: Any = None  # the compiled code add_transition calls (jit.entry_point)
        # The state tuples add_transition found to be Python ints that fit, by id, each held here (so that its id
        # is not given to another object while it is): a tuple and its ints never change, and the agents hand
        # over the same tuple for a state again and again (spaces.LastStateIndex), so it is checked once.
        self._plain_states: dict[int, tuple] = {}

    def __getstate__(self) -> dict:
        # The compiled views reach the arrays of these very trees: a copy makes its own from its own trees.
        # (Ids are of this process's objects: a copy checks its states again.)
        state = self.__dict__.copy()
        state.update(_members=[], _group=None, _checked_at=-1, _compiled=[], _transition_call=None, _plain_states={})
        return state

    @classmethod
    def of(cls, trees: Sequence[Any]) -> TreeGroup | None:
        """A group of these trees, or None when one is not a ``C45Tree`` (then each tree adds on its own)."""
        trees = tuple(trees)
        if not trees or any(type(tree) is not C45Tree for tree in trees):
            return None
        return cls(trees)

    def add(self, x: Sequence[float], outcomes: Sequence[Hashable]) -> list[bool]:
        """Add input ``x`` to every tree, with ``outcomes[t]`` to tree t: ``[tree.add(x, y) for ...]``, the same
        trees and the same flags (True where the tree's predictions may have changed, see ``C45Tree.add``)."""
        trees = self.trees
        if len(outcomes) != len(trees):
            raise ValueError(f"got {len(outcomes)} outcomes for {len(trees)} trees: give one outcome per tree")
        values = plain_input(x, self._statistics[0].n_features)
        if values is None or not self._views_current():
            return [tree.add(x, y) for tree, y in zip(trees, outcomes)]  # checked the careful way, or a first add
        # The compiled call's arguments: each outcome as a float (_as_float, inline).
        as_floats = []
        for y in outcomes:
            kind = type(y)
            if kind is float:
                as_floats.append(y)
            elif (kind is int or kind is bool) and -_EXACT <= y <= _EXACT:
                as_floats.append(float(y))
            else:
                as_floats.append(math.nan)
        every_same = _add_to_group(self._group, tuple(values), tuple(as_floats), self._rows, self._results,
                                   _EVERY_TREE)
        flags = self._added(every_same)
        if None in flags:
            self._add_left(flags, values, as_floats, x, outcomes)
        return flags

    def add_transition(self, action: int, state: tuple[int, ...], next_state: tuple[int, ...], reward: float,
                       terminated: bool, relative: bool) -> list[bool] | None:
        """``TreeModel.add``'s experience: ``add((action, *state), (*changes, reward, terminated))``, the change of
        feature i being ``next_state[i] - state[i]`` (``relative``) or ``next_state[i]``, with the same trees and
        flags.  None, with nothing added, unless the action and the states' values are Python ints and the reward
        a Python float (as the agents give them) that fit the trees: the caller then adds it the general way.

        The common step (every step of the agents but a group's first) costs one compiled call
        (``_add_transition``, which makes the input and the outcomes) and little Python around it.
        """
        changed = self.add_transition_changes(action, state, next_state, reward, terminated, relative)
        if changed is None:
            return None
        return [bool(changed >> t & 1) for t in range(len(self.trees))]

    def add_transition_changes(self, action: int, state: tuple[int, ...], next_state: tuple[int, ...], reward: float,
                               terminated: bool, relative: bool) -> int | None:
        """``add_transition`` with its flags as the bits of an int, bit t for tree t (0: no tree's predictions
        changed, the most common step); None, with nothing added, where ``add_transition`` gives None."""
        if _Viewed.assignments != self._checked_at and self._current_view() is None:  # (_views_current, inline)
            return None
        n = len(self._rows) - 1  # the state features
        if (type(action) is not int or type(reward) is not float or type(state) is not tuple
                or type(next_state) is not tuple or len(state) != n or len(next_state) != n
                or len(self.trees) != n + 2 or not -_EXACT <= action <= _EXACT):
            return None
        plain = self._plain_states
        if plain.get(id(state)) is not state or plain.get(id(next_state)) is not next_state:
            # (Python ints only: the compiled call would take a float or one too large without a word, as an int.)
            for value in (*state, *next_state):
                if type(value) is not int or not -_EXACT <= value <= _EXACT:
                    return None
            if len(plain) >= _MAX_PLAIN_STATES:
                plain.clear()
            plain[id(state)], plain[id(next_state)] = state, next_state
        return self.add_checked_transition(action, state, next_state, reward, bool(terminated), bool(relative),
                                           _NO_COUNTS, -1, 0)

    def add_checked_transition(self, action: int, state: tuple[int, ...], next_state: tuple[int, ...], reward: float,
                               terminated: bool, relative: bool, counts: np.ndarray, count_row: int,
                               count_column: int) -> int | None:
        """``add_transition_changes`` for a caller that has checked what it checks: the action a Python int, the
        states tuples of as many Python ints as the trees have state features, all of at most 2**53 in magnitude,
        the reward a Python float, ``terminated`` and ``relative`` bools.  (RL-DT's observe: its state space makes
        the states, and it checks the action and the reward.)

        ``counts[count_row, count_column]`` (int64 (S, A), C-ordered and writeable) is counted up by one in the same
        call where the experience is added (RL-DT's visits; ``count_row`` -1: nothing counted).  None, with nothing
        added or counted, where the group's compiled views cannot be made (a tree's first experience).
        """
        if _Viewed.assignments != self._checked_at and self._current_view() is None:  # (_views_current, inline)
            return None
        call = self._transition_call
        if call is None:  # the first: through the dispatcher, which finds (or compiles) the code
            arguments = (self._group, action, state, next_state, reward, terminated, relative, self._results,
                         self._dead_leaves, counts, count_row, count_column)
            changed = _add_transition(*arguments)
            self._transition_call = entry_point(_add_transition, arguments)
        else:  # with arguments of the very same types (see jit.entry_point)
            changed = call(self._group, action, state, next_state, reward, terminated, relative, self._results,
                           self._dead_leaves, counts, count_row, count_column)
        if not changed:
            return 0
        if changed < 0:  # the results tree by tree
            flags = self._added(False)
            if None in flags:  # a tree left untouched: the experience as TreeModel.add makes it, and as the call did
                x = (action, *state)
                changes = [b - a for a, b in zip(state, next_state)] if relative else list(next_state)
                outcomes = (*changes, reward, bool(terminated))
                self._add_left(flags, [float(v) for v in x], [_as_float(y) for y in outcomes], x, outcomes)
            return sum(1 << t for t, flag in enumerate(flags) if flag)
        # Every tree's experience counted (by the call), and regrown where its test changed or a leaf may split;
        # then the rest of C45Tree.add where a tree found more than a pure leaf seeing its outcome again.
        flags = 0
        t = 0
        while changed:  # (the trees of the bits set, one row each: mostly one tree)
            if changed & 1:
                (found, node, parent, went_true, leaf, status, new_top, start, n_dead,
                 mostly_unreachable) = self._results[t].tolist()
                if status == _NOT_REGROWN or status == NEEDS_ROOM:  # (nothing changed: the growth as add does it)
                    if self.trees[t]._updated(found, node, parent, went_true != 0, leaf):
                        flags |= 1 << t
                else:
                    dead = self._dead_leaves[start:start + n_dead].copy()
                    self.trees[t]._regrown(found, leaf, status, new_top, dead, mostly_unreachable != 0)
                    flags |= 1 << t
            changed >>= 1
            t += 1
        return flags

    def _added(self, every_same: bool) -> list[bool | None]:
        """What ``C45Tree.add`` does besides the compiled call (which returned ``every_same`` and counted each
        experience it added): the flags, None for a tree it left untouched."""
        if every_same:
            # Every tree's experience reached a pure leaf of its outcome (the most common step): no prediction changed.
            return [False] * len(self.trees)
        flags: list[bool | None] = []
        for tree, (found, node, parent, went_true, leaf) in zip(self.trees, self._results[:, :5].tolist()):
            if found == NOT_ORDINARY:
                flags.append(None)
                continue
            # (LEAF_SAME, the most common: a pure leaf saw its outcome again, no prediction changed.)
            flags.append(found != LEAF_SAME and tree._updated(found, node, parent, went_true != 0, leaf))
        return flags

    def _add_left(self, flags: list, values: list[float], as_floats: list[float], x: Sequence[float],
                  outcomes: Sequence[Hashable]) -> None:
        """The trees the compiled call left untouched (flag None), for an input value new to them or full buffers
        (most of the time): made room for (``TreeStatistics.make_room``, what ``C45Tree.add`` does first) and added by
        the call again, ``values`` with ``as_floats`` (``x`` and ``outcomes`` as it takes them); what it leaves
        still (an outcome new to a tree) goes to ``C45Tree.add``.  Each tree ends as ``C45Tree.add`` leaves it."""
        # (An outcome new to the tree, or one it would refuse, goes to C45Tree.add untouched: it checks first.)
        left = [t for t, flag in enumerate(flags)
                if flag is None and type(outcomes[t]) in _NUMBERS and outcomes[t] in self._statistics[t].outcome_index]
        made_room = []  # (trees that got the same new rows share a layout: the views below read it)
        for t in left:
            tree = self.trees[t]
            tree._statistics.make_room(tree._compiled, values)
            tree._statistics.layout(made_room)
            made_room.append(tree._statistics)
        if left and self._views_current():  # (made again for the arrays replaced)
            only = np.zeros(len(self.trees), dtype=np.bool_)
            only[left] = True
            _add_to_group(self._group, tuple(values), tuple(as_floats), self._rows, self._results, only)
            for t in left:
                found, node, parent, went_true, leaf = self._results[t, :5].tolist()
                if found != NOT_ORDINARY:
                    flags[t] = found != LEAF_SAME and self.trees[t]._updated(found, node, parent, went_true != 0, leaf)
        self._add_one_by_one(flags, x, outcomes)

    def _add_one_by_one(self, flags: list, x: Sequence[float], outcomes: Sequence[Hashable]) -> None:
        """``C45Tree.add`` for the trees whose flag is None (the trees are independent: in any order)."""
        for t, flag in enumerate(flags):
            if flag is None:
                flags[t] = self.trees[t].add(x, outcomes[t])

    def _views_current(self) -> bool:
        """Whether the group's compiled view holds every tree's current arrays, made again where needed (False: a
        tree has no flattened tree yet, or its arrays are not as the engine makes them).

        They stay current while no viewed array was replaced anywhere since they were checked; a new flattened
        tree assigns its arrays too, so ``_compiled`` still holds each tree's flattened tree then.
        """
        return _Viewed.assignments == self._checked_at or self._current_view() is not None

    def _current_view(self) -> GroupView | None:
        """The group's compiled view, with tree t's views made again where its arrays (or its flattened tree) were
        replaced since, and each tree's flattened tree (``_compiled``) as the views hold them (None: a tree has no
        flattened tree yet, or its arrays are not as the engine makes them)."""
        members = self._members
        every_compiled = []
        for t, tree in enumerate(self.trees):
            statistics, compiled = tree._statistics, tree._compiled
            if compiled is None or compiled.node_types is None:  # (a first add; C45Tree.add's forget_objects)
                return None
            every_compiled.append(compiled)
            statistics_view_, tree_view_ = statistics._view, compiled._view
            if t < len(members) and members[t][0] is statistics_view_ and members[t][1] is tree_view_ \
                    and statistics_view_ is not None and tree_view_ is not None:
                continue
            statistics_view_, tree_view_ = statistics_view(statistics), tree_view(compiled)
            if statistics_view_ is None or tree_view_ is None:
                return None
            if self._group is None:
                self._group = _group_view(statistics_view_, tree_view_)
            else:
                _set_member(self._group, t, statistics_view_, tree_view_)
            if t < len(members):
                members[t] = (statistics_view_, tree_view_)
            else:
                members.append((statistics_view_, tree_view_))
        self._compiled = every_compiled
        room = sum(len(compiled.leaf_probabilities) for compiled in every_compiled)  # (every leaf number of them all)
        if len(self._dead_leaves) < room:
            self._dead_leaves = np.zeros(2 * room, dtype=np.int64)
        n_features = self._statistics[0].n_features
        if len(self._rows) != n_features:
            self._rows = np.zeros(n_features, dtype=np.int64)
        self._checked_at = _Viewed.assignments
        return self._group
