"""The engine behind ``rldt_course.trees.C45Tree``: fixed-point gains, the split search compiled, routing.

``trees.py`` states C4.5 (information gain, the split search, growing and updating a tree); this
module is the machinery that makes it fast and exact.  A student reads ``trees.py``; nothing here
changes which tree is grown.

* **The statistics** (``TreeStatistics``): the experiences in arrival order, and per split node
  a count table ``[input value, outcome]`` and the outcome counts of its two branches.
* **Fixed-point entropies.**  Entropy sums ``sum_k c_k log2 c_k`` are kept as integers in units
  of 2**-32 bit (``xlogx_table``), so every gain is an exact integer and the same counts always
  give the same gain, in any order of summation: a tree grown from scratch and one updated an
  experience at a time choose the same tests.
* **The split search** (``best_splits``) scores every binary test ``x = v`` and ``x > v`` of every
  input from a node's count table ``[input value, outcome]``, in one compiled pass per node
  (numba), and reports the best test, its gain and its *margin*: how much more it gains than any
  test that divides the experiences differently.
* **The bound** (``add_along_path``) lets ``add`` skip the search at a node whose test provably
  still wins; ``walk_and_count`` walks a new experience down the flattened tree and applies it
  along the path in one compiled call.
* **Growth** (``TreeStatistics.grow``): ``C45Tree._grow_in_python``, the growth of a subtree as
  the algorithm states it, compiled (the same tests, gains and experiences, node for node).
  A *regrowth* (``TreeStatistics.regrow``) keeps the nodes of the subtree it replaces whose
  experiences did not change, as they are: the same experiences grow the same subtree.
* **The tree** (``CompiledTree``): the tree flattened into arrays, which is how ``C45Tree`` keeps it
  while it learns (``add_experience`` does one add's bookkeeping on it in one compiled call; the
  ``Split`` / ``Leaf`` objects are made from the arrays only when the tree is read), and routes
  many inputs at once.
  A regrown subtree is spliced in, so only the inputs that reached the replaced one are routed again
  (``kept_routing`` keeps the routing of RL-DT's state-actions between changes);
  when replaced subtrees fill most of the arrays, or a new outcome needs a column, the arrays are
  laid out again from themselves (``CompiledTree.rebuilt``), not from the Python nodes.
* **Checks** of inputs and outcomes at the public boundary (``plain_input``, ``as_input_matrix``, ...).
* **Views**: the arrays of ``TreeStatistics`` and ``CompiledTree`` that ``add_experience`` works on
  are ``_Viewed`` attributes, so that ``rldt_course.tree_group`` may keep compiled views of them
  (RL-DT's trees updated in one call) and learn when one was replaced.

The compiled functions (numba, cached on disk after the first run) compute with integers or in
the same order of operations as the numpy code they replaced, so results are bit-identical.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from numbers import Real
from typing import Any, NamedTuple

import numpy as np

from rldt_course.jit import entry_point, leaf_njit, njit

# Entropies are sums of c * log2(c) over counts c.  We keep those terms as integers in units of
# 2**-32 (rounded once, per count, in `xlogx_table`), so every sum is exact and does not depend on
# the order of its terms: the same counts always give bit-identical gains, whether a node was
# grown from scratch or updated one experience at a time.
FIXED_POINT_SCALE = 2**32
# Two gains closer than this (in units of 2**-32 bit * experiences, i.e. about 6e-8 / n bits at a
# node of n experiences) are a tie.  It absorbs the rounding of the fixed-point terms, so splits
# with mathematically equal gains are always ordered by the tie-break rule, never by rounding.
TIE_TOLERANCE = 256
# The fixed-point terms are rounded: a bound never trusts the last few units.
ROUNDING = 16
# Gain of a "split" that leaves one branch empty (far below any real gain, no overflow).
INVALID = -(2**62)

NUMERIC = "numeric"
CATEGORICAL = "categorical"


def xlogx_table(size: int, previous: np.ndarray | None = None) -> np.ndarray:
    """round(c * log2(c) * 2**32) for c = 0 .. size-1, as int64 (exact sums, see above).

    Computed with Python's math.log2 one count at a time, so an entry never depends on the
    table's size or on how it was grown.
    """
    start = 0 if previous is None else len(previous)
    new = [round(c * math.log2(c) * FIXED_POINT_SCALE) if c > 1 else 0 for c in range(start, size)]
    table = np.array(new, dtype=np.int64)
    return table if previous is None else np.concatenate([previous, table])


# Room for the first 4,096 experiences of a node from the start: a tree whose table grows gets new arrays, and
# its compiled views are made again (``tree_group``), so a table that starts small is regrown a dozen times.
_shared_xlogx = xlogx_table(1 << 12)


def shared_xlogx_table(size: int) -> np.ndarray:
    """``xlogx_table`` of at least ``size`` entries, computed once for every tree (the entries never differ)."""
    global _shared_xlogx
    if len(_shared_xlogx) < size:
        # Writable, so the compiled functions see one array type, but no tree ever writes to it.
        _shared_xlogx = xlogx_table(max(size, 2 * len(_shared_xlogx)), _shared_xlogx)
    return _shared_xlogx


# --------------------------------------------------------------------------------------------
# The split search
# --------------------------------------------------------------------------------------------
@dataclass
class CandidateLayout:
    """The distinct input values sorted by (input, value): where each input's candidate tests are.

    ``order[i]`` is the count-table row of sorted position i; input f's values occupy the sorted
    positions ``block[f] .. block[f + 1] - 1``.  The tie-break order of the tests is: input, then
    ``x = v`` before ``x > v``, then value.
    """

    order: np.ndarray  # sorted position -> table row
    row_feature: np.ndarray  # sorted position -> its input
    row_value: np.ndarray  # sorted position -> its value
    block: np.ndarray  # input -> first sorted position of its block (and one past the end)
    feature_of_row: np.ndarray  # table row -> its input
    value_of_row: np.ndarray  # table row -> its value

    @classmethod
    def build(cls, row_feature: list[int], row_value: list[float]) -> CandidateLayout:
        feature_of_row = np.array(row_feature, dtype=np.int64)
        value_of_row = np.array(row_value, dtype=np.float64)
        order = np.lexsort((value_of_row, feature_of_row)).astype(np.int64)  # by input, then value (all distinct)
        features = feature_of_row[order]
        n_features = int(features[-1]) + 1 if len(features) else 0
        block = np.searchsorted(features, np.arange(n_features + 1), side="left").astype(np.int64)
        return cls(order, features, value_of_row[order], block, feature_of_row, value_of_row)


@leaf_njit
def _best_splits_kernel(tables, slots, n_outcomes, sizes, order, block, xlogx, thresholds,
                        found, position, numeric, chosen_gain, margin, yes_counts, totals, gains,
                        cumulative):  # pragma: no cover
    """(``gains``: room for 2 * rows, ``cumulative`` for ``n_outcomes`` integers, the caller's scratch.)"""
    n_rows = order.shape[0]
    for p in range(slots.shape[0]):
        table = tables[slots[p]]
        n = sizes[p]
        # Outcome counts of the node: any one input's values partition its experiences.
        for k in range(n_outcomes):
            totals[p, k] = 0
        for i in range(block[0], block[1]):
            for k in range(n_outcomes):
                totals[p, k] += table[order[i], k]
        parent = xlogx[n]
        for k in range(n_outcomes):
            parent -= xlogx[totals[p, k]]
        # n * gain of every test, in tie-break order: per input, x = v by value, then x > v by value.
        for f in range(block.shape[0] - 1):
            start, end = block[f], block[f + 1]
            width = end - start
            for k in range(n_outcomes):
                cumulative[k] = 0
            for i in range(start, end):
                row = order[i]
                side_size = 0
                for k in range(n_outcomes):
                    side_size += table[row, k]
                if side_size == 0:  # a value not seen at this node (most, deep in the tree): no test
                    gains[2 * start + (i - start)] = INVALID
                    gains[2 * start + width + (i - start)] = INVALID
                    continue
                side_terms = 0
                other_terms = 0
                below_size = 0
                below_terms = 0
                above_terms = 0
                for k in range(n_outcomes):
                    c = table[row, k]
                    side_terms += xlogx[c]
                    other_terms += xlogx[totals[p, k] - c]
                    cumulative[k] += c
                    below_size += cumulative[k]
                    below_terms += xlogx[cumulative[k]]
                    above_terms += xlogx[totals[p, k] - cumulative[k]]
                # x = v: the experiences with value v against the rest.
                if side_size > 0 and n - side_size > 0:
                    gains[2 * start + (i - start)] = parent - (
                        xlogx[side_size] - side_terms + xlogx[n - side_size] - other_terms)
                else:
                    gains[2 * start + (i - start)] = INVALID
                # x > v, only for values v seen at the node (an unseen v splits as the seen one below it).
                if side_size > 0 and below_size > 0 and n - below_size > 0:
                    gains[2 * start + width + (i - start)] = parent - (
                        xlogx[below_size] - below_terms + xlogx[n - below_size] - above_terms)
                else:
                    gains[2 * start + width + (i - start)] = INVALID
        best = INVALID
        for c in range(2 * n_rows):
            if gains[c] > best:
                best = gains[c]
        first = 0
        for c in range(2 * n_rows):
            if gains[c] >= best - TIE_TOLERANCE:
                first = c
                break
        found[p] = not (best <= thresholds[p])
        chosen = gains[first]
        chosen_gain[p] = chosen
        gains[first] = INVALID
        # Which input and value: find the block holding candidate `first`.
        f = 0
        while 2 * block[f + 1] <= first:
            f += 1
        start, end = block[f], block[f + 1]
        width = end - start
        is_numeric = first - 2 * start >= width
        j = start + (first - 2 * start) - (width if is_numeric else 0)
        position[p] = j
        numeric[p] = is_numeric
        if not is_numeric:
            # Tests that divide the node exactly as x = v does tie with it forever (see
            # trees.C45Tree: x = min ~ x > min, x = max ~ x > second largest, any test of a
            # two-valued input): they are no rival, leave them out of the margin.
            lowest, highest, second, n_values = -1, -1, -1, 0
            for i in range(start, end):
                present = False
                for k in range(n_outcomes):
                    if table[order[i], k] > 0:
                        present = True
                        break
                if present:
                    if lowest < 0:
                        lowest = i
                    second = highest
                    highest = i
                    n_values += 1
            if j == lowest:
                gains[2 * start + width + (j - start)] = INVALID
            if j == highest and n_values >= 2:
                gains[2 * start + width + (second - start)] = INVALID
            if n_values == 2:
                other = highest if j == lowest else lowest
                gains[2 * start + (other - start)] = INVALID
        runner_up = INVALID
        for c in range(2 * n_rows):
            if gains[c] > runner_up:
                runner_up = gains[c]
        margin[p] = chosen - runner_up
        # The true branch's outcome counts: x = v, or x > v (everything above v in the block).
        for k in range(n_outcomes):
            if is_numeric:
                below = 0
                for i in range(start, j + 1):
                    below += table[order[i], k]
                yes_counts[p, k] = totals[p, k] - below
            else:
                yes_counts[p, k] = table[order[j], k]


@dataclass
class SplitSearch:
    """The best test of each node of a batch, as ``best_splits`` returns it (one entry per node)."""

    found: np.ndarray  # bool: some test gains more than min_gain
    feature: np.ndarray
    numeric: np.ndarray  # bool: x > value (else x = value)
    value: np.ndarray
    gain: np.ndarray  # n * gain, fixed point
    margin: np.ndarray  # lead over any test that divides the node differently, fixed point
    true_counts: np.ndarray  # (nodes, outcomes) outcome counts of the true branch
    totals: np.ndarray  # (nodes, outcomes) outcome counts of the node


def best_splits(tables: np.ndarray, slots: np.ndarray, n_outcomes: int, sizes: np.ndarray, layout: CandidateLayout,
                xlogx: np.ndarray, min_gain: float) -> SplitSearch:
    """Search every test ``x = v`` / ``x > v`` of the nodes whose count tables are ``tables[slots]``.

    Parameters
    ----------
    tables : int array of shape (slots, distinct values, outcomes)
        ``tables[s, r, k]``: experiences at the node of slot s whose input ``row_feature[r]``
        equals ``row_value[r]`` and whose outcome is column k.
    slots : int array
        The nodes to search.
    n_outcomes : int
        Number of outcome columns in use.
    sizes : int array
        Number of experiences at each node searched.
    layout : CandidateLayout
        The distinct values in sorted order.
    xlogx : int array
        ``xlogx_table`` of at least ``max(sizes) + 1`` entries.
    min_gain : float
        A node is split only when its best test gains more than this (bits).
    """
    n = len(slots)
    sizes = np.ascontiguousarray(sizes, dtype=np.int64)
    thresholds = np.maximum(TIE_TOLERANCE, min_gain * sizes * FIXED_POINT_SCALE)
    found = np.zeros(n, dtype=np.bool_)
    position = np.zeros(n, dtype=np.int64)
    numeric = np.zeros(n, dtype=np.bool_)
    gain = np.zeros(n, dtype=np.int64)
    margin = np.zeros(n, dtype=np.int64)
    true_counts = np.zeros((n, n_outcomes), dtype=np.int64)
    totals = np.zeros((n, n_outcomes), dtype=np.int64)
    _best_splits_kernel(tables, np.ascontiguousarray(slots, dtype=np.int64), n_outcomes, sizes, layout.order,
                        layout.block, xlogx, thresholds, found, position, numeric, gain, margin, true_counts, totals,
                        np.empty(2 * len(layout.order), dtype=np.int64), np.empty(n_outcomes, dtype=np.int64))
    return SplitSearch(found, layout.row_feature[position], numeric, layout.row_value[position], gain, margin,
                       true_counts, totals)


@njit
def _search_nodes(tables, slots, n_outcomes, sizes, order, block, xlogx, min_gain):  # pragma: no cover
    """``best_splits`` for a few nodes of the kept tables, packed: per node (found, table row of the
    tested value, numeric, n * gain, margin)."""
    n = slots.shape[0]
    thresholds = np.empty(n, dtype=np.float64)
    for p in range(n):
        thresholds[p] = max(float(TIE_TOLERANCE), min_gain * sizes[p] * FIXED_POINT_SCALE)
    # The kernel writes every entry of its outputs and scratch: one allocation per kind of array, each row of
    # it one output (this runs at every add that searches a node).
    flags = np.empty((2, n), dtype=np.bool_)
    found, numeric = flags[0], flags[1]
    chosen = np.empty((3, n), dtype=np.int64)
    position, gain, margin = chosen[0], chosen[1], chosen[2]
    counts = np.empty((2, n, n_outcomes), dtype=np.int64)
    scratch = np.empty(2 * order.shape[0] + n_outcomes, dtype=np.int64)
    _best_splits_kernel(tables, slots, n_outcomes, sizes, order, block, xlogx, thresholds, found, position, numeric,
                        gain, margin, counts[0], counts[1], scratch[:2 * order.shape[0]],
                        scratch[2 * order.shape[0]:])
    packed = np.empty((n, 5), dtype=np.int64)
    for p in range(n):
        packed[p, 0] = found[p]
        packed[p, 1] = order[position[p]]
        packed[p, 2] = numeric[p]
        packed[p, 3] = gain[p]
        packed[p, 4] = margin[p]
    return packed


# --------------------------------------------------------------------------------------------
# One more experience along a path: the count tables and the bound
# --------------------------------------------------------------------------------------------
@njit
def add_along_path(tables, branch_counts, margins, slots, sizes, went_true, rows, column, n_outcomes, xlogx,
                   min_gain, gains, certain):  # pragma: no cover
    """Count one experience (table rows ``rows``, outcome ``column``) at each split of its path.

    For each node on the path: add it to the node's count table and to the branch it went to,
    compute the exact n * gain of the node's test (``gains``) and whether the test provably
    still wins (``certain``: it still gains more than ``min_gain`` and the bound keeps it ahead),
    lowering the stored margin by the bound:

    For any candidate test c, n * gain(c) = H_parent - S(c), where S(c) is the sum of h(counts)
    over c's two branches.  The lead of the chosen test b over c is S(c) - S(b).  One more
    experience adds to one branch of every candidate, and h never shrinks when an item is added,
    so S(c) does not decrease and the lead shrinks by at most the growth of S(b), the ``cost``,
    known exactly.  While the lead stays above the tie tolerance, no new input value reached the
    node (which would allow new tests) and b still gains enough, b is provably still the best
    test, without searching.
    """
    for d in range(slots.shape[0]):
        slot = slots[d]
        table = tables[slot]
        # A value this node had not seen allows new tests: the node must be searched.
        new_value = False
        for r in rows:
            seen = 0
            for k in range(n_outcomes):
                seen += table[r, k]
            if seen == 0:
                new_value = True
            table[r, column] += 1
        branch = 0 if went_true[d] else 1
        # How much h(counts) = N log2 N - sum_k c_k log2 c_k of that branch grows (the test's cost).
        size = 0
        for k in range(n_outcomes):
            size += branch_counts[slot, branch, k]
        same = branch_counts[slot, branch, column]
        cost = xlogx[size + 1] - xlogx[size] - xlogx[same + 1] + xlogx[same]
        branch_counts[slot, branch, column] += 1
        # Exact n * gain of the node's test now: h(node) - h(true branch) - h(false branch).
        parent = xlogx[sizes[d]]
        children = 0
        for b in range(2):
            branch_size = 0
            for k in range(n_outcomes):
                branch_size += branch_counts[slot, b, k]
                children -= xlogx[branch_counts[slot, b, k]]
            children += xlogx[branch_size]
        for k in range(n_outcomes):
            parent -= xlogx[branch_counts[slot, 0, k] + branch_counts[slot, 1, k]]
        gains[d] = parent - children
        margin = margins[slot] - cost - ROUNDING
        margins[slot] = margin
        threshold = max(float(TIE_TOLERANCE), min_gain * sizes[d] * FIXED_POINT_SCALE)
        certain[d] = (not new_value) and margin > TIE_TOLERANCE and gains[d] > threshold



class _TreeArrays(NamedTuple):
    """The arrays of a ``CompiledTree`` an add reads and writes, by the names of its compiled view's fields."""

    feature: np.ndarray
    low: np.ndarray
    high: np.ndarray
    children: np.ndarray
    is_leaf: np.ndarray
    leaf_number: np.ndarray
    slot: np.ndarray
    size: np.ndarray
    value: np.ndarray
    numeric: np.ndarray
    gain: np.ndarray
    first: np.ndarray
    one_input: np.ndarray
    leaf_counts: np.ndarray
    leaf_probabilities: np.ndarray
    leaf_of: np.ndarray
    table_column: np.ndarray


class _StatisticsArrays(NamedTuple):
    """The arrays (and layout, ``min_gain``) of a ``TreeStatistics`` an add reads and writes, by the names of
    its compiled view's fields."""

    inputs: np.ndarray
    rows: np.ndarray
    outcome_column: np.ndarray
    tables: np.ndarray
    branch_counts: np.ndarray
    margins: np.ndarray
    xlogx: np.ndarray
    order: np.ndarray
    block: np.ndarray
    feature_of_row: np.ndarray
    value_of_row: np.ndarray
    min_gain: float


# The add itself is written once, on two objects holding the arrays (``tree``, ``statistics``): the compiled
# views ``tree_group`` keeps, or the tuples ``walk_and_count`` and ``add_experience`` make of their arguments
# (``_arrays``).  Its work is in kernels compiled without reference counting (``leaf_njit``): every field read of
# a view, and every view of an array, took and dropped a count (two atomic operations), some 85 of them per tree
# at every add (``benchmarks.bench_refcounts``).  They allocate nothing: the walk's rows are made by their callers.
@leaf_njit
def path_depth(tree, x, root):  # pragma: no cover
    """The number of splits on the path of input ``x`` (one row of inputs) from node ``root`` down to a leaf."""
    depth = 0
    node = root
    while not tree.is_leaf[node]:
        value = x[tree.feature[node]]
        node = tree.children[2 * node + (1 if (value >= tree.low[node]) != (value > tree.high[node]) else 0)]
        depth += 1
    return depth


@leaf_njit
def _depth_of(tree, statistics, root, index):  # pragma: no cover
    """``path_depth`` of experience ``index``."""
    return path_depth(tree, statistics.inputs[index], root)


@leaf_njit
def _count_path(tree, statistics, root, index, n_outcomes, walk):  # pragma: no cover
    """Walk experience ``index`` from ``root``, counting it at every split on the way (``add_along_path``): ``walk``
    ((6, the path's depth), as ``path_depth`` gives it) gets one column per split (node, went true, size, slot,
    n * gain, certain).  Returns the leaf reached."""
    inputs = statistics.inputs
    column = statistics.outcome_column[index]
    went_true, sizes, slots, gains, certain = walk[1], walk[2], walk[3], walk[4], walk[5]
    node = root
    for d in range(walk.shape[1]):
        value = inputs[index, tree.feature[node]]
        passes = (value >= tree.low[node]) != (value > tree.high[node])
        walk[0, d] = node
        went_true[d] = passes
        tree.size[node] += 1
        slots[d] = tree.slot[node]
        sizes[d] = tree.size[node]
        node = tree.children[2 * node + (1 if passes else 0)]
    add_along_path(statistics.tables, statistics.branch_counts, statistics.margins, slots, sizes, went_true,
                   statistics.rows[index], column, n_outcomes, statistics.xlogx, statistics.min_gain, gains, certain)
    return node


@njit
def _walk_and_count_path(tree, statistics, root, index, n_outcomes):  # pragma: no cover
    """The walk and the counting of ``walk_and_count_viewed``, without its search: (the walk's rows, the leaf)."""
    # One array for the whole walk (one allocation, not one per row: this runs at every add).
    walk = np.empty((6, _depth_of(tree, statistics, root, index)), dtype=np.int64)
    return walk, _count_path(tree, statistics, root, index, n_outcomes, walk)


@njit
def walk_and_count_viewed(tree, statistics, root, index, n_outcomes):  # pragma: no cover
    """``walk_and_count`` on the arrays of ``tree`` and ``statistics`` (see ``add_experience_viewed``)."""
    walk, node = _walk_and_count_path(tree, statistics, root, index, n_outcomes)
    depth = walk.shape[1]
    slots, sizes, certain = walk[3], walk[2], walk[5]
    n_uncertain = 0
    for d in range(depth):
        n_uncertain += not certain[d]
    if n_uncertain == 0:  # most adds: every test on the path proved, nothing searched (no rows: a view, not
        return walk, node, walk[:0]  # an allocation)
    searched = np.empty((2, n_uncertain), dtype=np.int64)  # (rows: slot, size; one allocation)
    to_search, sizes_searched = searched[0], searched[1]
    p = 0
    for d in range(depth):
        if not certain[d]:
            to_search[p] = slots[d]
            sizes_searched[p] = sizes[d]
            p += 1
    return walk, node, _search_nodes(statistics.tables, to_search, n_outcomes, sizes_searched, statistics.order,
                                     statistics.block, statistics.xlogx, statistics.min_gain)


@njit
def _arrays(feature, low, high, children, is_leaf, leaf_number, node_slot, node_size, node_value, node_numeric,
             node_gain, leaf_first, leaf_one_input, leaf_counts, leaf_probabilities, leaf_of, table_column, inputs,
             tables, branch_counts, margins, input_rows, outcome_column, xlogx, min_gain, order, block,
             feature_of_row, value_of_row):  # pragma: no cover
    """The arrays as the two tuples ``walk_and_count_viewed`` and ``add_experience_viewed`` read."""
    return (_TreeArrays(feature, low, high, children, is_leaf, leaf_number, node_slot, node_size, node_value,
                        node_numeric, node_gain, leaf_first, leaf_one_input, leaf_counts, leaf_probabilities, leaf_of,
                        table_column),
            _StatisticsArrays(inputs, input_rows, outcome_column, tables, branch_counts, margins, xlogx, order, block,
                              feature_of_row, value_of_row, min_gain))


@njit
def walk_and_count(feature, low, high, children, is_leaf, leaf_number, node_slot, node_size, node_value,
                   node_numeric, node_gain, leaf_first, leaf_one_input, leaf_counts, leaf_probabilities, leaf_of,
                   table_column, root, inputs, index, tables, branch_counts, margins, input_rows, outcome_column,
                   n_outcomes, xlogx, min_gain, order, block, feature_of_row, value_of_row):  # pragma: no cover
    """Walk experience ``index`` down the flattened tree, count it at every split on the way, and
    search again the splits whose test is not proved to win (the arguments of ``add_experience``).

    Returns one array of rows, per split node of the path: its node number, the branch taken
    (1: true), its size, its slot, the n * gain of its test and whether the test provably still
    wins (``add_along_path``); then the leaf reached; then the search (``_search_nodes``, layout
    ``order``, ``block``) of the unproved splits, in path order (no rows when every split is proved).
    """
    tree, statistics = _arrays(feature, low, high, children, is_leaf, leaf_number, node_slot, node_size, node_value,
                               node_numeric, node_gain, leaf_first, leaf_one_input, leaf_counts, leaf_probabilities,
                               leaf_of, table_column, inputs, tables, branch_counts, margins, input_rows,
                               outcome_column, xlogx, min_gain, order, block, feature_of_row, value_of_row)
    return walk_and_count_viewed(tree, statistics, root, index, n_outcomes)


# What ``add_experience`` found (its first return value).
LEAF_SAME = 0  # the leaf saw its one outcome again: no prediction changed
LEAF_ONE_INPUT = 1  # the leaf's distribution changed; its experiences share one input, so it cannot split
LEAF_CHANGED = 2  # the leaf's distribution changed and it may now split: grow it again
REGROW = 3  # the best test of a split on the path changed: regrow its subtree


@njit
def add_experience_viewed(tree, statistics, root, index, n_outcomes):  # pragma: no cover
    """``add_experience`` on the arrays of ``tree`` and ``statistics``: the compiled views of a flattened tree
    and its statistics (``tree_group``), or the tuples ``add_experience`` makes of its arguments."""
    walk = np.empty((6, _depth_of(tree, statistics, root, index)), dtype=np.int64)
    status, leaf, number, first_uncertain = count_experience(tree, statistics, root, index, n_outcomes, walk)
    # The splits not proved to keep their test are searched again: the first whose best test is not its own
    # is regrown.
    changed = -1 if first_uncertain < 0 else _first_changed_split(tree, statistics, walk, first_uncertain, n_outcomes)
    return what_was_found(walk, status, leaf, number, changed)


@leaf_njit
def count_experience(tree, statistics, root, index, n_outcomes, walk):  # pragma: no cover
    """``add_experience_viewed`` up to its search, ``walk`` made for the path (``path_depth``): (what the leaf found,
    ``LEAF_SAME``, ``LEAF_ONE_INPUT`` or ``LEAF_CHANGED``; the leaf; its number; the position in the walk of the
    first split to search, -1 if none)."""
    leaf = _count_path(tree, statistics, root, index, n_outcomes, walk)
    status, number, first_uncertain = _count_at_leaf(tree, statistics, walk, leaf, index)
    return status, leaf, number, first_uncertain


@leaf_njit
def what_was_found(walk, status, leaf, number, changed):  # pragma: no cover
    """``add_experience``'s answer from the walk, what the leaf found (``status``), the leaf, its number and the
    search's answer (``changed``: ``_first_changed_split``'s, -1 if nothing changed or nothing was searched)."""
    if changed == 0:
        return REGROW, walk[0, 0], -1, False, number
    if changed > 0:
        return REGROW, walk[0, changed], walk[0, changed - 1], walk[1, changed - 1] != 0, number
    depth = walk.shape[1]
    if depth == 0:
        return status, leaf, -1, False, number
    return status, leaf, walk[0, depth - 1], walk[1, depth - 1] != 0, number


@leaf_njit
def _count_at_leaf(tree, statistics, walk, leaf, index):  # pragma: no cover
    """After ``_count_path``: each split's n * gain from the walk, and experience ``index`` at ``leaf`` (its
    ``leaf_of``, whether the leaf's experiences still share one input, its outcome count and, when the leaf is not
    pure, its distribution).  Returns (``LEAF_SAME``, ``LEAF_ONE_INPUT`` or ``LEAF_CHANGED``, the leaf's number,
    the position in the walk of the first split not proved to keep its test, -1 if none)."""
    depth = walk.shape[1]
    for d in range(depth):
        tree.gain[walk[0, d]] = walk[4, d]
    # The leaf (if a split above it is regrown, the leaf goes with its subtree: its counts do not matter).
    tree.leaf_of[index] = leaf
    number = tree.leaf_number[leaf]
    inputs = statistics.inputs
    if tree.one_input[leaf]:
        other = tree.first[leaf]
        for f in range(inputs.shape[1]):
            if inputs[index, f] != inputs[other, f]:
                tree.one_input[leaf] = False
                break
    counts = tree.leaf_counts[number]
    counts[tree.table_column[statistics.outcome_column[index]]] += 1
    n_seen, total = 0, 0
    for k in range(counts.shape[0]):
        if counts[k] > 0:
            n_seen += 1
            total += counts[k]
    if n_seen == 1:
        status = LEAF_SAME
    else:
        row = tree.leaf_probabilities[number]
        for k in range(counts.shape[0]):
            row[k] = counts[k] / total
        status = LEAF_ONE_INPUT if tree.one_input[leaf] else LEAF_CHANGED
    for d in range(depth):
        if not walk[5, d]:
            return status, number, d
    return status, number, -1


@njit
def _first_changed_split(tree, statistics, walk, first, n_outcomes):  # pragma: no cover
    """Search the splits of the walk not proved to keep their test (``walk_and_count_viewed``'s rows), in path order
    from position ``first`` (the first of them): the position of the first whose best test is not its own (-1:
    none).  The splits searched before it keep their test and take the search's gain and margin; those after it
    are not searched (its subtree is regrown: what they would find is not used)."""
    order = statistics.order
    n_rows = order.shape[0]
    # One node per search (the kernel's outputs for a batch of one), made once per add that searches.
    ints = np.empty((5, 1), dtype=np.int64)
    slot, size, position, gain, margin = ints[0], ints[1], ints[2], ints[3], ints[4]
    flags = np.empty((2, 1), dtype=np.bool_)
    found, numeric = flags[0], flags[1]
    threshold = np.empty(1, dtype=np.float64)
    counts = np.empty((2, 1, n_outcomes), dtype=np.int64)
    scratch = np.empty(2 * n_rows + n_outcomes, dtype=np.int64)
    # The fields, and the scratch's parts, read once (each read or view in the loop would be counted at every node).
    tables, block, xlogx, min_gain = statistics.tables, statistics.block, statistics.xlogx, statistics.min_gain
    yes, totals, gains_scratch, cumulative_scratch = counts[0], counts[1], scratch[:2 * n_rows], scratch[2 * n_rows:]
    for d in range(first, walk.shape[1]):
        if walk[5, d]:
            continue
        node = walk[0, d]
        slot[0], size[0] = walk[3, d], walk[2, d]
        threshold[0] = max(float(TIE_TOLERANCE), min_gain * size[0] * FIXED_POINT_SCALE)
        _best_splits_kernel(tables, slot, n_outcomes, size, order, block, xlogx, threshold, found, position, numeric,
                            gain, margin, yes, totals, gains_scratch, cumulative_scratch)
        row_of_value = order[position[0]]
        if not (found[0] and statistics.feature_of_row[row_of_value] == tree.feature[node]
                and statistics.value_of_row[row_of_value] == tree.value[node] and numeric[0] == tree.numeric[node]):
            return d
        tree.gain[node] = gain[0]
        statistics.margins[tree.slot[node]] = margin[0]
    return -1


@njit
def add_experience(feature, low, high, children, is_leaf, leaf_number, node_slot, node_size, node_value,
                   node_numeric, node_gain, leaf_first, leaf_one_input, leaf_counts, leaf_probabilities, leaf_of,
                   table_column, root, inputs, index, tables, branch_counts, margins, input_rows, outcome_column,
                   n_outcomes, xlogx, min_gain, order, block, feature_of_row, value_of_row):  # pragma: no cover
    """``C45Tree.add``'s bookkeeping for experience ``index`` on the flattened tree, in one call.

    It counts it at every split of its path, as ``walk_and_count`` does (writing each split's n * gain),
    and searches the splits not proved to keep their test, in path order down to the first whose test
    changed (``_first_changed_split``); a searched split whose best test is its own takes the search's gain
    and margin.  The leaf reached gets the experience (``leaf_of``), its outcome count and, when it is not
    pure, its distribution ``count / total``.  Returns (what was
    found: ``LEAF_SAME`` ... ``REGROW``, the node to grow again (the first split on the path whose
    test changed, else the leaf), its parent (-1: the root), whether it is its parent's true
    branch, the leaf's number).
    """
    tree, statistics = _arrays(feature, low, high, children, is_leaf, leaf_number, node_slot, node_size, node_value,
                               node_numeric, node_gain, leaf_first, leaf_one_input, leaf_counts, leaf_probabilities,
                               leaf_of, table_column, inputs, tables, branch_counts, margins, input_rows,
                               outcome_column, xlogx, min_gain, order, block, feature_of_row, value_of_row)
    return add_experience_viewed(tree, statistics, root, index, n_outcomes)


@njit
def _members_under(children, is_leaf, leaf_of, n_experiences, top):  # pragma: no cover
    """The experiences (ascending) in the leaves under node ``top``."""
    marked = np.zeros(is_leaf.shape[0], dtype=np.bool_)
    stack = np.empty(is_leaf.shape[0] + 1, dtype=np.int64)
    stack[0] = top
    depth = 1
    while depth > 0:
        depth -= 1
        node = stack[depth]
        if is_leaf[node]:
            marked[node] = True
        else:
            stack[depth] = children[2 * node]
            stack[depth + 1] = children[2 * node + 1]
            depth += 2
    members = np.empty(n_experiences, dtype=np.int64)
    n = 0
    for i in range(n_experiences):
        leaf = leaf_of[i]
        if leaf >= 0 and marked[leaf]:
            members[n] = i
            n += 1
    return members[:n].copy()


@njit
def _old_subtree(children, is_leaf, n_nodes, leaf_of, n_experiences, top, added):  # pragma: no cover
    """The subtree under node ``top`` that a regrowth replaces, as ``_grow_kernel`` reads it to keep its parts.

    Returns its experiences (ascending, as ``_members_under``) and its nodes numbered in pre-order
    from 0 (``top``): ``local_of`` (node number -> that number, for its nodes only), ``old_node`` (the
    inverse), ``old_parent``, ``old_size`` (experiences under each), ``old_end`` (one past the
    last node of each one's subtree: node j is under node i when ``i <= j < old_end[i]``), and
    ``tainted``: the nodes on the path of experience ``added`` (-1: none), which the add that
    stored it counted but did not finish updating, so they may differ from their growth.
    """
    # (The arrays have room for more nodes than there are.)  Which nodes are in the subtree is a byte per node,
    # which the scan of every experience below reads: a small array stays in the cache.  It is shifted by one
    # (``inside[leaf + 1]``), so that an experience in no leaf (-1) reads the first entry, which is 0.  Only the
    # subtree's entries of local_of are written, and only they are read (here, by _grow_kernel and _replaced_parts).
    inside = np.zeros(n_nodes + 1, dtype=np.uint8)
    local_of = np.empty(n_nodes, dtype=np.int64)
    old_node = np.empty(n_nodes, dtype=np.int64)
    old_parent = np.empty(n_nodes, dtype=np.int64)
    stack = np.empty(n_nodes + 1, dtype=np.int64)
    parents = np.empty(n_nodes + 1, dtype=np.int64)
    stack[0], parents[0] = top, -1
    depth, n_old = 1, 0
    while depth > 0:
        depth -= 1
        node = stack[depth]
        inside[node + 1] = 1
        local_of[node] = n_old
        old_node[n_old] = node
        old_parent[n_old] = parents[depth]
        if not is_leaf[node]:
            stack[depth], parents[depth] = children[2 * node], n_old
            stack[depth + 1], parents[depth + 1] = children[2 * node + 1], n_old
            depth += 2
        n_old += 1
    # The scan of every experience (the regrowth's one pass over all of them) without a branch: each is written
    # as the next member and kept when it is one.  A test per experience would be mispredicted at most members,
    # which are scattered among the others in arrival order.
    members = np.empty(n_experiences, dtype=np.int64)
    n = 0
    for i in range(n_experiences):
        members[n] = i
        n += inside[leaf_of[i] + 1]
    old_size = np.zeros(n_old, dtype=np.int64)
    for m in range(n):
        old_size[local_of[leaf_of[members[m]]]] += 1
    old_end = np.empty(n_old, dtype=np.int64)
    for j in range(n_old):
        old_end[j] = j + 1
    for j in range(n_old - 1, 0, -1):  # children come after their parent in pre-order
        old_size[old_parent[j]] += old_size[j]
        old_end[old_parent[j]] = max(old_end[old_parent[j]], old_end[j])
    tainted = np.zeros(n_old, dtype=np.bool_)
    if added >= 0 and inside[leaf_of[added] + 1]:
        j = local_of[leaf_of[added]]
        while j >= 0:
            tainted[j] = True
            j = old_parent[j]
    return (members[:n].copy(), local_of, old_node[:n_old].copy(), old_parent[:n_old].copy(), old_size, old_end,
            tainted)


# --------------------------------------------------------------------------------------------
# Growing a subtree, compiled
# --------------------------------------------------------------------------------------------
@leaf_njit
def _grow_nodes(perm, scratch, stack, start, end, true_child, false_child, split_of, parent_of, one_input, counts,
                reused, tables, feature, numeric, value, gain, margin, true_counts, slot, size, threshold, found,
                position, is_numeric, chosen_gain, chosen_margin, yes, totals, gains_scratch,
                cumulative_scratch, rows, outcome_column, n_rows, n_outcomes, order, block, row_feature,
                row_value, value_of_row, xlogx, min_gain, reusing, leaf_of, local_of, old_node, old_parent,
                old_size, old_end, tainted, kept_tables, kept_slot, free, n_free, next_slot, n_slotted, d, top,
                n_nodes, n_splits, n_kept):  # pragma: no cover
    """``_grow_kernel``'s growth, node after node from its stack (``top`` pending), compiled without reference
    counting: each node made views of the tables it counted in, and each view took and dropped a count, some
    thousand at a large regrowth.  It stops before a node when ``tables`` has no room for one more count table of
    a split with no slot (the caller gives it a bigger one, and it goes on from there).
    Returns (``top``: 0 once every node is grown, ``n_nodes``, ``n_splits``, ``n_kept``)."""
    while top > 0:
        if n_splits - n_slotted == tables.shape[0]:  # no room for one more count table with no slot: the caller's
            return top, n_nodes, n_splits, n_kept
        top -= 1
        node = stack[top]
        lo, hi = start[node], end[node]
        size_here = hi - lo
        same_as = -1  # the old node with the same experiences, if any
        if reusing:
            # The one old node that may hold the same experiences: the ancestor of the first one's old
            # leaf with as many experiences (sizes grow strictly towards the root).  It does when every
            # one of them is under it.  (The root's is the old root: it is what is regrown.)
            j = local_of[leaf_of[perm[lo]]]
            while old_size[j] < size_here and old_parent[j] >= 0:
                j = old_parent[j]
            if node == 0:
                same_as = 0
            elif old_size[j] == size_here:
                same_as = j
                for i in range(lo, hi):
                    mine = local_of[leaf_of[perm[i]]]
                    if mine < j or mine >= old_end[j]:
                        same_as = -1
                        break
            if same_as > 0 and not tainted[same_as]:
                reused[node] = old_node[same_as]
                n_kept += old_end[same_as] - same_as
                continue
        first = outcome_column[perm[lo]]
        pure = True
        for i in range(lo + 1, hi):
            if outcome_column[perm[i]] != first:
                pure = False
                break
        # Do its experiences all have the same input?  Then no test can split them (now or ever).
        same = True
        for i in range(lo + 1, hi):
            for f in range(d):
                if rows[perm[i], f] != rows[perm[lo], f]:
                    same = False
                    break
            if not same:
                break
        if pure or same:  # one outcome, or one input (every test would leave a branch empty): a leaf
            for i in range(lo, hi):
                counts[node, outcome_column[perm[i]]] += 1
            one_input[node] = same
            continue
        store, at = _table_place(n_splits, kept_tables, free, n_free, next_slot, n_slotted, tables)
        table = store[at]
        # Its count table: its parent's less its sibling's, when the sibling was split (so counted)
        # and that is less work than counting its experiences (the same integers either way).
        # (A kept sibling split has its table in its slot.)  Or, less work still, the table of the old
        # split with the same experiences (the add counted the new experience in it too).  Or, when the
        # sibling is the smaller branch, grown already but not split (a leaf), its parent's less its
        # sibling's experiences: counting those is less work than counting its own.
        parent_node = parent_of[node]
        sibling_split = -1
        kept_sibling = -1
        sibling_size = size_here  # (no sibling: counting its own experiences is the least work)
        sibling = -1
        if parent_node >= 0:
            sibling = true_child[parent_node] if false_child[parent_node] == node else false_child[parent_node]
            sibling_split = split_of[sibling]
            if reused[sibling] >= 0 and kept_slot[reused[sibling]] >= 0:
                kept_sibling = kept_slot[reused[sibling]]
            # The smaller branch is grown first (the true one when they are as large): is the sibling done?
            if end[sibling] - start[sibling] < size_here or (end[sibling] - start[sibling] == size_here
                                                              and node == false_child[parent_node]):
                sibling_size = end[sibling] - start[sibling]
        counting_costs_more = size_here * d > n_rows * n_outcomes
        if same_as >= 0 and kept_slot[old_node[same_as]] >= 0 and counting_costs_more:
            kept_table = kept_tables[kept_slot[old_node[same_as]]]
            for r in range(n_rows):
                for k in range(n_outcomes):
                    table[r, k] = kept_table[r, k]
        elif (sibling_split >= 0 or kept_sibling >= 0) and counting_costs_more:
            parent_store, parent_at = _table_place(split_of[parent_node], kept_tables, free, n_free, next_slot,
                                                   n_slotted, tables)
            parent_table = parent_store[parent_at]
            if sibling_split >= 0:
                sibling_store, sibling_at = _table_place(sibling_split, kept_tables, free, n_free, next_slot,
                                                         n_slotted, tables)
                sibling_table = sibling_store[sibling_at]
            else:
                sibling_table = kept_tables[kept_sibling]
            for r in range(n_rows):
                for k in range(n_outcomes):
                    table[r, k] = parent_table[r, k] - sibling_table[r, k]
        elif n_rows * n_outcomes + sibling_size * d < size_here * d:
            parent_store, parent_at = _table_place(split_of[parent_node], kept_tables, free, n_free, next_slot,
                                                   n_slotted, tables)
            parent_table = parent_store[parent_at]
            for r in range(n_rows):
                for k in range(n_outcomes):
                    table[r, k] = parent_table[r, k]
            for i in range(start[sibling], end[sibling]):
                member = perm[i]
                column = outcome_column[member]
                for f in range(d):
                    table[rows[member, f], column] -= 1
        else:
            table[:n_rows, :n_outcomes] = 0
            for i in range(lo, hi):
                member = perm[i]
                column = outcome_column[member]
                for f in range(d):
                    table[rows[member, f], column] += 1
        slot[0] = at
        size[0] = size_here
        threshold[0] = max(float(TIE_TOLERANCE), min_gain * size_here * FIXED_POINT_SCALE)
        _best_splits_kernel(store, slot, n_outcomes, size, order, block, xlogx, threshold, found, position,
                            is_numeric, chosen_gain, chosen_margin, yes, totals, gains_scratch, cumulative_scratch)
        for k in range(n_outcomes):
            counts[node, k] = totals[0, k]
        if not found[0]:  # no test gains enough: a leaf (of several inputs)
            one_input[node] = False
            continue
        # A split: record its test and divide its experiences, keeping their order, true branch first.
        s = n_splits
        n_splits += 1
        split_of[node] = s
        f = row_feature[position[0]]
        v = row_value[position[0]]
        feature[s], numeric[s], value[s] = f, is_numeric[0], v
        gain[s], margin[s] = chosen_gain[0], chosen_margin[0]
        for k in range(n_outcomes):
            true_counts[s, k] = yes[0, k]
        # Without a branch per experience (which side it goes to is as good as random, so a branch would be
        # mispredicted about every other time): each is written to both sides and kept on the one it goes to.
        # (perm is overwritten only at positions already read.)
        n_true = 0
        n_false = 0
        if is_numeric[0]:
            for i in range(lo, hi):
                member = perm[i]
                goes = value_of_row[rows[member, f]] > v
                perm[lo + n_true] = member
                scratch[n_false] = member
                n_true += goes
                n_false += not goes
        else:
            tested = order[position[0]]  # the row of x = v
            for i in range(lo, hi):
                member = perm[i]
                goes = rows[member, f] == tested
                perm[lo + n_true] = member
                scratch[n_false] = member
                n_true += goes
                n_false += not goes
        for i in range(n_false):
            perm[lo + n_true + i] = scratch[i]
        t, e = n_nodes, n_nodes + 1
        n_nodes += 2
        true_child[node], false_child[node] = t, e
        start[t], end[t] = lo, lo + n_true
        start[e], end[e] = lo + n_true, hi
        _new_node(t, node, true_child, false_child, split_of, parent_of, one_input, counts, reused)
        _new_node(e, node, true_child, false_child, split_of, parent_of, one_input, counts, reused)
        # The smaller branch is grown first (popped first), so the larger one can take its count
        # table as the difference.  The order only numbers the nodes; the subtree is the same.
        small, large = (t, e) if n_true <= n_false else (e, t)
        stack[top] = large
        stack[top + 1] = small
        top += 2
    return top, n_nodes, n_splits, n_kept


@njit
def _grow_kernel(members, rows, outcome_column, n_rows, n_outcomes, order, block, row_feature, row_value,
                 value_of_row, xlogx, min_gain, leaf_of, local_of, old_node, old_parent, old_size, old_end, tainted,
                 kept_tables, kept_slot, free, n_free, next_slot):  # pragma: no cover
    """``C45Tree._grow`` compiled: the subtree of ``members``, as arrays (see ``GrownSubtree``).

    When it replaces an old subtree (``_old_subtree``; ``old_node`` empty: none), a node whose
    experiences are exactly those of an old node that is not ``tainted`` is that node: the growth
    of the same experiences is the same subtree (the tree is a function of its experiences), which
    is there already, with its count tables (``kept_tables[kept_slot[node]]``).  Such a node is
    not grown again; ``reused`` names it.

    A regrowth (``kept_tables``: the statistics' tables) counts the splits' tables in the slots they will
    have, the free ones (``free[:n_free]``, the last first) and then those from ``next_slot`` on (see
    ``_regrow_in_place``), instead of copying them there afterwards; only the splits past the last slot (then
    the arrays must make room and the regrowth is done again) have theirs in the returned ``tables``.
    """
    n = members.shape[0]
    reusing = old_node.shape[0] > 0
    n_kept = 0  # old nodes kept, with the subtrees under them
    perm = members.copy()
    scratch = np.empty(n, dtype=np.int64)
    # The tests are read from the experiences' table rows (a row is one input's one value, ``value_of_row`` of
    # the CandidateLayout), which the counting reads anyway, not from their inputs: the experiences of a subtree
    # are scattered among all of them, and one array of them read again and again stays in the cache where two
    # would not.
    # Room for every node and split the growth can make (n experiences make at most 2n - 1 nodes, n - 1 splits),
    # left uninitialized: each node's entries are written when it is made (by _grow_nodes, which cannot make arrays).
    capacity = 2 * n + 1
    start = np.empty(capacity, dtype=np.int64)
    end = np.empty(capacity, dtype=np.int64)
    true_child = np.empty(capacity, dtype=np.int64)
    false_child = np.empty(capacity, dtype=np.int64)
    split_of = np.empty(capacity, dtype=np.int64)
    parent_of = np.empty(capacity, dtype=np.int64)
    one_input = np.empty(capacity, dtype=np.bool_)
    counts = np.empty((capacity, n_outcomes), dtype=np.int64)
    reused = np.empty(capacity, dtype=np.int64)
    split_capacity = max(1, n)
    n_slotted = 0  # the splits that count their table in its slot (none in a growth from scratch)
    if kept_tables.shape[1] >= n_rows and kept_tables.shape[2] >= n_outcomes and kept_tables.shape[1] > 0:
        n_slotted = n_free + max(0, kept_tables.shape[0] - next_slot)
    # The tables of the splits with no slot: each is written before it is read.  (The one array the loop may
    # replace by a bigger one: room for all of them could be megabytes, mostly unused.)
    tables = np.empty((max(16, n // 2) if n_slotted == 0 else 1, n_rows, n_outcomes), dtype=np.int32)
    feature = np.empty(split_capacity, dtype=np.int64)
    numeric = np.empty(split_capacity, dtype=np.bool_)
    value = np.empty(split_capacity, dtype=np.float64)
    gain = np.empty(split_capacity, dtype=np.int64)
    margin = np.empty(split_capacity, dtype=np.int64)
    true_counts = np.empty((split_capacity, n_outcomes), dtype=np.int64)
    # One-node batches for the split search.
    slot = np.zeros(1, dtype=np.int64)
    size = np.zeros(1, dtype=np.int64)
    threshold = np.zeros(1, dtype=np.float64)
    found = np.zeros(1, dtype=np.bool_)
    position = np.zeros(1, dtype=np.int64)
    is_numeric = np.zeros(1, dtype=np.bool_)
    chosen_gain = np.zeros(1, dtype=np.int64)
    chosen_margin = np.zeros(1, dtype=np.int64)
    yes = np.zeros((1, n_outcomes), dtype=np.int64)
    totals = np.zeros((1, n_outcomes), dtype=np.int64)
    gains_scratch = np.empty(2 * order.shape[0], dtype=np.int64)
    cumulative_scratch = np.empty(n_outcomes, dtype=np.int64)
    d = rows.shape[1]

    n_nodes = 1
    n_splits = 0
    start[0], end[0] = 0, n
    _new_node(0, -1, true_child, false_child, split_of, parent_of, one_input, counts, reused)
    stack = np.empty(n + 1, dtype=np.int64)  # nodes to grow; at most one pending per experience
    stack[0] = 0
    top = 1
    while True:
        top, n_nodes, n_splits, n_kept = _grow_nodes(
            perm, scratch, stack, start, end, true_child, false_child, split_of, parent_of, one_input, counts, reused,
            tables, feature, numeric, value, gain, margin, true_counts, slot, size, threshold, found, position,
            is_numeric, chosen_gain, chosen_margin, yes, totals, gains_scratch, cumulative_scratch, rows,
            outcome_column, n_rows, n_outcomes, order, block, row_feature, row_value, value_of_row, xlogx, min_gain,
            reusing, leaf_of, local_of, old_node, old_parent, old_size, old_end, tainted, kept_tables, kept_slot,
            free, n_free, next_slot, n_slotted, d, top, n_nodes, n_splits, n_kept)
        if top == 0:
            break
        tables = _grown_rows(tables, 2 * tables.shape[0])
    return (perm, start[:n_nodes], end[:n_nodes], true_child[:n_nodes], false_child[:n_nodes], split_of[:n_nodes],
            one_input[:n_nodes], counts[:n_nodes], tables[:max(0, n_splits - n_slotted)], feature[:n_splits],
            numeric[:n_splits],
            value[:n_splits], gain[:n_splits], margin[:n_splits], true_counts[:n_splits], reused[:n_nodes], n_kept)


@njit(inline="always")
def _new_node(node, parent, true_child, false_child, split_of, parent_of, one_input, counts, reused):  # pragma: no cover
    """A node of ``_grow_kernel``'s new subtree as it starts: no children, no split, not one input, no counts."""
    true_child[node] = false_child[node] = split_of[node] = reused[node] = -1
    parent_of[node] = parent
    one_input[node] = False
    for k in range(counts.shape[1]):
        counts[node, k] = 0


@njit
def _table_place(s, slot_tables, free, n_free, next_slot, n_slotted, own_tables):  # pragma: no cover
    """Where ``_grow_kernel`` counts the table of its split ``s``: (array, index), the slot it will have in
    ``slot_tables`` (the first ``n_slotted`` splits), else a row of the growth's own ``own_tables``."""
    if s >= n_slotted:
        return own_tables, s - n_slotted
    if s < n_free:
        return slot_tables, free[n_free - 1 - s]
    return slot_tables, next_slot + (s - n_free)


@njit
def _grown_rows(array, capacity):  # pragma: no cover
    """A copy of ``array`` with ``capacity`` rows, the new ones zero."""
    grown = np.zeros((capacity,) + array.shape[1:], dtype=array.dtype)
    grown[: array.shape[0]] = array
    return grown


@njit
def _store_grown_tables(tables, branch_counts, margins, slots, grown_tables, true_counts, counts, split_of,
                        margin):  # pragma: no cover
    """Copy the count tables, branch counts and margins of a grown subtree's splits into their slots."""
    n_rows, n_outcomes = grown_tables.shape[1], grown_tables.shape[2]
    for s in range(slots.shape[0]):
        # A reused slot still holds its previous node's table, but only where this one is written: tables only
        # ever gain rows and columns, so past the ones in use every slot is zero (as reserve_tables made it).
        tables[slots[s], :n_rows, :n_outcomes] = grown_tables[s]
    _store_branch_counts(branch_counts, margins, slots, true_counts, counts, split_of, margin)


@leaf_njit
def _store_branch_counts(branch_counts, margins, slots, true_counts, counts, split_of, margin):  # pragma: no cover
    """The branch counts and margins of a grown subtree's splits, in their slots."""
    n_outcomes = true_counts.shape[1]
    for i in range(split_of.shape[0]):
        s = split_of[i]
        if s < 0:
            continue
        slot = slots[s]
        for k in range(n_outcomes):
            branch_counts[slot, 0, k] = true_counts[s, k]
            branch_counts[slot, 1, k] = counts[i, k] - true_counts[s, k]
        margins[slot] = margin[s]


# What ``_regrow_in_place`` did (its first return value).
REGROWN = 0  # the new subtree is in place
STAYS_A_LEAF = 1  # the node was a leaf and grew into a leaf: nothing changed
NEEDS_ROOM = 2  # the arrays are too small for the new subtree: nothing changed, make room and call again


@njit
def _regrow_in_place(feature, low, high, children, is_leaf, leaf_number, node_slot, node_size, node_value,
                     node_numeric, node_gain, leaf_first, leaf_one_input, leaf_probabilities, leaf_counts, leaf_of,
                     table_column, n_nodes, n_leaves, n_experiences, top, parent, went_true, added, tables,
                     branch_counts, margins, free, n_free, next_slot, rows, outcome_column, n_rows, n_outcomes,
                     order, block, row_feature, row_value, value_of_row, xlogx, min_gain):  # pragma: no cover
    """``TreeStatistics.regrow`` in one call: grow the subtree of node ``top`` of the flattened tree again
    from its experiences, keeping the old subtree's nodes whose experiences are unchanged (``_grow_kernel``;
    ``added``: see ``_old_subtree``), and put it in place of the old one.

    The new splits take slots from the free ones (``free[:n_free]``, the last first) and then from
    ``next_slot`` on, with their count tables, branch counts and margins (``_store_grown_tables``); the new
    nodes are appended to the tree's arrays (``_append_grown_kernel``) and hung under ``parent`` (-1: the
    root); the slots of the old splits not kept are freed.  Returns (``REGROWN``, ``STAYS_A_LEAF`` or
    ``NEEDS_ROOM``, the new subtree's root node, nodes of the old subtree not kept, nodes and leaves
    appended, ``n_free``, ``next_slot``, the old subtree's leaf numbers); with ``NEEDS_ROOM`` nothing
    was changed (but margins, which only become exact) and the counts are what the arrays must make room for
    besides what they hold (nodes, leaves, slots past ``next_slot``).
    """
    members, local_of, old_node, old_parent, old_size, old_end, tainted = _old_subtree(
        children, is_leaf, n_nodes, leaf_of, n_experiences, top, added)
    if added >= 0 and tainted[0]:
        _confirm_path(tainted, local_of[leaf_of[added]], old_node, old_parent, old_size, node_slot, node_gain,
                      leaf_number, leaf_counts, leaf_one_input, tables, margins, rows[added], min_gain)
    (perm, start, end, true_child, false_child, split_of, one_input, counts, grown_tables, split_feature,
     split_numeric, split_value, split_gain, split_margin, true_counts, reused, n_kept) = _grow_kernel(
        members, rows, outcome_column, n_rows, n_outcomes, order, block, row_feature, row_value, value_of_row, xlogx,
        min_gain, leaf_of, local_of, old_node, old_parent, old_size, old_end, tainted, tables, node_slot, free, n_free,
        next_slot)
    no_leaves = np.empty(0, dtype=np.int64)
    if is_leaf[top] and split_of[0] < 0:
        return STAYS_A_LEAF, top, 0, 0, 0, n_free, next_slot, no_leaves
    n_splits = split_feature.shape[0]
    n_new = 0
    for i in range(reused.shape[0]):
        n_new += reused[i] < 0
    n_new_leaves = n_new - n_splits
    n_fresh = max(0, n_splits - n_free)  # slots past next_slot
    if (n_nodes + n_new > feature.shape[0] or n_leaves + n_new_leaves > leaf_counts.shape[0]
            or next_slot + n_fresh > tables.shape[0]):
        return NEEDS_ROOM, top, 0, n_new, n_new_leaves, n_free, n_fresh, no_leaves
    leaves, n_dead, dead_slots = _replaced_parts(is_leaf, leaf_number, node_slot, local_of, old_node, old_parent,
                                                 reused)
    slots = np.empty(n_splits, dtype=np.int64)
    for s in range(n_splits):
        if n_free > 0:
            n_free -= 1
            slots[s] = free[n_free]
        else:
            slots[s] = next_slot
            next_slot += 1
    # (The growth counted the splits' tables in these very slots.)
    _store_branch_counts(branch_counts, margins, slots, true_counts, counts, split_of, split_margin)
    for i in range(dead_slots.shape[0]):  # (free has room for every slot)
        free[n_free] = dead_slots[i]
        n_free += 1
    split_above = np.empty(n_splits, dtype=np.float64)
    for s in range(n_splits):
        split_above[s] = np.nextafter(split_value[s], math.inf)
    _append_grown_kernel(feature, low, high, children, is_leaf, leaf_number, node_slot, node_size, node_value,
                         node_numeric, node_gain, leaf_first, leaf_one_input, leaf_probabilities, leaf_counts,
                         leaf_of, n_nodes, n_leaves, perm, split_of, true_child, false_child, start, end, counts,
                         one_input, split_feature, split_numeric, split_value, split_above, split_gain, slots,
                         table_column, reused, np.empty(split_of.shape[0], dtype=np.int64))
    if parent >= 0:
        children[2 * parent + (1 if went_true else 0)] = n_nodes
    return REGROWN, n_nodes, n_dead, n_new, n_new_leaves, n_free, next_slot, leaves


@njit
def _regrow_viewed(statistics, tree, top, parent, went_true, added):  # pragma: no cover
    """``_regrow_in_place`` on the compiled views of the statistics and the flattened tree (``tree_group.statistics_view``,
    ``tree_group.tree_view``): one argument each instead of some forty, each of which a compiled call unpacks on its
    own.  The counts it reads and moves (the tree's nodes, leaves, unreachable nodes and root, the free and next
    slots) are read from the views' count arrays and, once a subtree was regrown, written there: what
    ``TreeStatistics.regrow`` does after ``_regrow_in_place``.  Returns what ``_regrow_in_place`` returns."""
    count, counters = statistics.count, tree.counters
    result = _regrow_in_place(tree.feature, tree.low, tree.high, tree.children, tree.is_leaf, tree.leaf_number,
                              tree.slot, tree.size, tree.value, tree.numeric, tree.gain, tree.first, tree.one_input,
                              tree.leaf_probabilities, tree.leaf_counts, tree.leaf_of, tree.table_column, counters[2],
                              counters[3], counters[0], top, parent, went_true, added, statistics.tables,
                              statistics.branch_counts, statistics.margins, statistics.free, count[1], count[2],
                              statistics.rows, statistics.outcome_column, statistics.feature_of_row.shape[0],
                              statistics.outcome_values.shape[0], statistics.order, statistics.block,
                              statistics.row_feature, statistics.row_value, statistics.value_of_row, statistics.xlogx,
                              statistics.min_gain)
    status, new_top, n_dead, n_new, n_new_leaves, n_free, next_slot, _ = result
    if status == REGROWN:
        count[1] = n_free
        count[2] = next_slot
        counters[4] += n_dead
        counters[2] += n_new
        counters[3] += n_new_leaves
        if parent < 0:
            counters[1] = new_top
    return result


@leaf_njit
def _confirm_path(tainted, leaf, old_node, old_parent, old_size, node_slot, node_gain, leaf_number, leaf_counts,
                  leaf_one_input, tables, margins, added_rows, min_gain):  # pragma: no cover
    """Clear ``tainted`` (see ``_old_subtree``) from the bottom of the added experience's path (old subtree
    node ``leaf`` and up) for as long as the nodes are what their growth would be: the leaf cannot split
    (one outcome or one input), and each split's test provably still wins, as ``add_along_path`` found
    (below the regrown node, the add stopped before it looked): no input value new at the node (the added
    experience's rows ``added_rows`` counted more than once), the lowered margin above the tie tolerance and
    the gain enough.  The subtree's root is left alone: it is regrown."""
    node = old_node[leaf]
    if not leaf_one_input[node]:
        n_seen = 0
        for k in range(leaf_counts.shape[1]):
            n_seen += leaf_counts[leaf_number[node], k] > 0
        if n_seen > 1:
            return
    tainted[leaf] = False
    j = old_parent[leaf]
    while j > 0:
        node = old_node[j]
        table = tables[node_slot[node]]
        for r in added_rows:
            seen = 0
            for k in range(table.shape[1]):
                seen += table[r, k]
            if seen == 1:  # only the added experience has this value: new tests, it was searched
                return
        threshold = max(float(TIE_TOLERANCE), min_gain * old_size[j] * FIXED_POINT_SCALE)
        if not (margins[node_slot[node]] > TIE_TOLERANCE and node_gain[node] > threshold):
            return
        tainted[j] = False
        j = old_parent[j]


_NO_OLD_NODES = np.zeros(0, dtype=np.int64)
_NO_OLD_FLAGS = np.zeros(0, dtype=np.bool_)
_NO_OLD_TABLES = np.zeros((0, 0, 0), dtype=np.int32)


class GrownSubtree(NamedTuple):
    """A subtree ``grow_subtree`` grew: its nodes in arrays, node 0 the root, children after their parent.

    Leaf i holds the experiences ``members[start[i]:end[i]]`` (in their order in ``indices``); a
    split holds those of the leaves under it, ``end[i] - start[i]`` of them.  Node i is a split
    when ``split_of[i] >= 0``: then ``true_child[i]``/``false_child[i]`` are its branches and
    row ``split_of[i]`` of the split arrays its test, n * gain, margin, count table and the
    outcome counts of its true branch.  ``counts[i]`` are the node's outcome counts per table
    column; ``one_input[i]`` (leaves) whether all its experiences have the same input.
    A regrowth keeps parts of the subtree it replaces: node i is the old subtree's node
    ``reused[i]`` when that is not -1 (neither split nor leaf here, nothing else about it is
    filled in); ``n_kept`` old nodes are kept so, counting the nodes under them.
    """

    members: np.ndarray
    start: np.ndarray
    end: np.ndarray
    true_child: np.ndarray
    false_child: np.ndarray
    split_of: np.ndarray
    one_input: np.ndarray
    counts: np.ndarray
    tables: np.ndarray
    feature: np.ndarray
    numeric: np.ndarray
    value: np.ndarray
    gain: np.ndarray
    margin: np.ndarray
    true_counts: np.ndarray
    reused: np.ndarray
    n_kept: int


# --------------------------------------------------------------------------------------------
# Arrays a compiled view holds
# --------------------------------------------------------------------------------------------
class _Viewed:
    """An array attribute that a compiled view of its owner holds (``rldt_course.tree_group``).

    The view shares the arrays' memory, so writes in place reach it; an array *replaced* (grown,
    laid out again) would not, so assigning the attribute drops the owner's view (``_view``), to
    be made again when next needed.  Reading is a plain attribute read: with no ``__get__``,
    Python returns the instance's own value.
    """

    # How many times any viewed attribute of any object was assigned: while it stays the same, every view
    # made before is current (a new CompiledTree or TreeStatistics assigns its arrays too).
    assignments = 0

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __set__(self, instance: Any, value: Any) -> None:
        attributes = instance.__dict__
        attributes[self.name] = value
        attributes["_view"] = None
        _Viewed.assignments += 1


def _counted(array: str, index: int, doc: str) -> property:
    """An int attribute kept as element ``index`` of the owner's int64 array ``array``, where compiled code reads and
    writes it through the owner's view (``tree_group``'s group add counts the experiences it adds there)."""

    def get(self: Any) -> int:
        return self.__dict__[array].item(index)  # (a Python int, without a numpy scalar on the way)

    def put(self: Any, value: int) -> None:
        self.__dict__[array][index] = value

    return property(get, put, doc=doc)


def _viewed(*names: str):
    """Class decorator: these attributes are ``_Viewed``, and the view is left out of pickles and copies."""

    def decorate(cls: type) -> type:
        for name in names:
            descriptor = _Viewed()
            descriptor.__set_name__(cls, name)
            setattr(cls, name, descriptor)

        def __getstate__(self) -> dict:
            state = self.__dict__.copy()
            state["_view"] = None  # compiled code's objects are made again, not copied
            return state

        cls.__getstate__ = __getstate__
        return cls

    return decorate


# --------------------------------------------------------------------------------------------
# Routing many inputs at once
# --------------------------------------------------------------------------------------------
# The arrays ``add_experience`` reads and writes (``tree_group`` keeps a compiled view of them).
@_viewed("feature", "low", "high", "children", "is_leaf", "leaf_number", "slot", "size", "value", "numeric", "gain",
         "first", "one_input", "leaf_of", "leaf_probabilities", "leaf_counts", "table_column", "counters")
class CompiledTree:
    """The tree flattened into arrays: what ``C45Tree`` keeps of its nodes, and how it routes many inputs at once.

    Every test is written as ``(x >= low) != (x > high)``: ``x > v`` has ``low`` just above v
    and ``high = inf``; ``x = v`` has ``low = high = v``.  Node ``root`` is the root;
    ``children[2i]`` is where node i's false branch is, ``children[2i + 1]`` its true branch, and
    a leaf is its own child.  A regrown subtree is appended (``TreeStatistics.regrow``) and what it did not
    keep of the one it replaced left unreachable, so a tree that changes in one place is not flattened again.

    For a tree ``C45Tree`` grows, the arrays are the tree: each split's test and n * gain, each
    leaf's outcome counts and whether its experiences share one input, and the leaf holding each
    experience.  The ``Split`` / ``Leaf`` objects a reader sees (``objects``, ``C45Tree.root_``)
    are made from them when first asked for, and made again after the tree changed; ``add``
    never needs them.  A tree flattened from nodes (``build``) keeps the nodes it was given.
    """

    def __init__(self, outcomes: list[Hashable], node_types: tuple[type, type] | None = None) -> None:
        self._view: Any = None  # a compiled view of the arrays (tree_group), dropped when one is replaced
        self.outcomes = np.array(outcomes)
        self.outcome_list = list(outcomes)  # the outcomes themselves (numpy may have converted them above)
        self.column = {outcome: k for k, outcome in enumerate(outcomes)}  # outcome -> its column
        self.node_types = node_types  # (Split, Leaf): what ``objects`` makes
        # [0] the experiences in ``leaf_of``, [1] the root's node number, [2] the nodes in the arrays, [3] the leaf
        # numbers given out, [4] the nodes of replaced subtrees still in the arrays (``n_experiences``, ``root``,
        # ``n_nodes``, ``n_leaves``, ``n_unreachable``): in an array, which the compiled group add (tree_group)
        # counts in as it adds and regrows, through the tree's view.
        self.counters = np.zeros(5, dtype=np.int64)
        self._objects_at = 0  # n_experiences when ``_objects`` was made
        self.feature = np.zeros(0, dtype=np.int64)  # per node (0 for leaves)
        self.low = np.zeros(0)
        self.high = np.zeros(0)
        self.children = np.zeros(0, dtype=np.int64)
        self.is_leaf = np.zeros(0, dtype=np.bool_)
        self.leaf_number = np.zeros(0, dtype=np.int64)  # per node: its row in leaf_probabilities (-1 for splits)
        self.slot = np.zeros(0, dtype=np.int64)  # per split node: its slot in TreeStatistics (-1 for leaves)
        self.size = np.zeros(0, dtype=np.int64)  # per split node: how many experiences reached it
        self.value = np.zeros(0)  # per split node: the tested value
        self.numeric = np.zeros(0, dtype=np.bool_)  # per split node: x > value (else x = value)
        self.gain = np.zeros(0, dtype=np.int64)  # per split node: n * gain of its test, fixed point
        self.first = np.zeros(0, dtype=np.int64)  # per leaf node: its first experience
        self.one_input = np.zeros(0, dtype=np.bool_)  # per leaf node: all its experiences have one input
        self.leaf_of = np.full(0, -1, dtype=np.int64)  # per experience: the leaf node holding it
        self.leaf_probabilities = np.zeros((0, len(outcomes)))  # (leaves, outcomes), rows past n_leaves unused
        self.leaf_counts = np.zeros((0, len(outcomes)), dtype=np.int64)  # (leaves, outcomes) outcome counts
        self.table_column: np.ndarray | None = None  # TreeStatistics' outcome column -> column here
        self.renumbered: np.ndarray | None = None  # made by ``rebuilt``: old leaf number -> leaf number here
        self._objects: list[Any] | None = []  # node number -> the Split or Leaf (None: made when asked for)

    n_experiences = _counted("counters", 0, "How many experiences ``leaf_of`` holds.")
    root = _counted("counters", 1, "The root's node number.")
    n_nodes = _counted("counters", 2, "How many nodes the arrays hold (reachable or not).")
    n_leaves = _counted("counters", 3, "How many leaf numbers were given out.")
    n_unreachable = _counted("counters", 4, "How many of the nodes belong to replaced subtrees.")

    @classmethod
    def build(cls, root: Any, outcomes: list[Hashable]) -> CompiledTree:
        """Flatten the tree under ``root`` (nodes with ``feature``/``kind``/``value`` and branches, leaves with ``counts``).

        Flattening writes each node's number into the node (``node._node``).
        """
        compiled = cls(outcomes)
        compiled.root = compiled._append(root)
        return compiled

    @classmethod
    def grown(cls, grown: GrownSubtree, slots: list[int], outcomes: list[Hashable], outcome_list: list[Hashable],
              n_experiences: int, node_types: tuple[type, type]) -> CompiledTree:
        """The tree ``TreeStatistics.grow`` grew, flattened from its arrays (``outcome_list``: the statistics' columns)."""
        compiled = cls(outcomes, node_types)
        compiled._objects = None
        compiled.table_column = np.array([compiled.column[outcome] for outcome in outcome_list], dtype=np.int64)
        compiled.reserve_experiences(n_experiences)
        compiled.root = compiled._append_grown(grown, slots)
        return compiled

    # ---------------------------------------------------------------- the nodes as objects
    @property
    def objects(self) -> list[Any]:
        """Node number -> its ``Split`` or ``Leaf`` (None for the nodes of replaced subtrees).

        Made again once an experience was added since (the nodes show counts), however it was added.
        """
        if not self._objects_current():
            self._objects = self._make_objects()
            self._objects_at = int(self.counters[0])
        return self._objects

    def _objects_current(self) -> bool:
        """Whether ``_objects`` shows the tree as it is: made, and no experience added since (a tree flattened from
        nodes keeps the nodes it was given)."""
        return self._objects is not None and (self.node_types is None or self._objects_at == self.counters[0])

    def forget_objects(self) -> None:
        """The arrays changed: the node objects made before are a picture of the tree as it was."""
        if self.node_types is not None:
            self._objects = None

    def _make_objects(self) -> list[Any]:
        """``Split`` / ``Leaf`` objects of the reachable nodes, from the arrays, with their experiences."""
        split_type, leaf_type = self.node_types  # type: ignore[misc]
        objects: list[Any] = [None] * self.n_nodes
        order = _preorder(self.children, self.is_leaf, self.root).tolist()
        # Each leaf's experiences, ascending (arrival order).
        holding = self.leaf_of[:self.n_experiences]
        experiences = np.flatnonzero(holding >= 0)
        by_leaf = experiences[np.argsort(holding[experiences], kind="stable")]
        leaves_sorted = holding[by_leaf]
        members: dict[int, np.ndarray] = {}
        outcome_list, scale = self.outcome_list, FIXED_POINT_SCALE
        children, feature, value = self.children.tolist(), self.feature.tolist(), self.value.tolist()
        for node in reversed(order):  # children before their parent
            if self.is_leaf[node]:
                begin, end = np.searchsorted(leaves_sorted, [node, node + 1]).tolist()
                mine = members[node] = by_leaf[begin:end]
                counts = self.leaf_counts[self.leaf_number[node]].tolist()
                leaf = leaf_type({outcome_list[k]: c for k, c in enumerate(counts) if c})
                leaf._indices = mine.tolist()
                leaf._one_input = bool(self.one_input[node])
                objects[node] = leaf
            else:
                false, true = children[2 * node], children[2 * node + 1]
                size = int(self.size[node])
                split = split_type(feature[node], NUMERIC if self.numeric[node] else CATEGORICAL, value[node],
                                   int(self.gain[node]) / (size * scale), objects[true], objects[false])
                mine = members[node] = np.sort(np.concatenate([members.pop(true), members.pop(false)]))
                split._grown = mine
                split._slot = int(self.slot[node])
                objects[node] = split
            objects[node]._node = node
        return objects

    # ---------------------------------------------------------------- changing the tree
    def members(self, top: int) -> np.ndarray:
        """The experiences under node ``top``, ascending."""
        return _members_under(self.children, self.is_leaf, self.leaf_of, self.n_experiences, top)

    def rebuilt(self, outcomes: list[Hashable]) -> CompiledTree:
        """The tree flattened again, without the nodes of replaced subtrees, with columns for ``outcomes``.

        The same arrays ``build`` makes from the nodes (same numbering, pre-order, true branch
        first), made from these arrays: ``outcomes`` (sorted) must include every outcome here, and
        a new outcome's column is zero in every leaf.  Node objects already made get their new numbers.
        """
        order = _preorder(self.children, self.is_leaf, self.root)
        n = len(order)
        n_leaves = int(np.count_nonzero(self.is_leaf[order]))
        new = CompiledTree(outcomes, self.node_types)
        # Room for the subtrees spliced in until the next layout (``mostly_unreachable``: some 17n + 1024 nodes, if
        # the live ones stay about n), and for the splice that crosses that line and the live nodes' growth on the
        # way, so that the splices do not grow the arrays (a regrowth that finds them short is computed twice).
        new._reserve(19 * n + 1536, 0)
        new.leaf_probabilities = np.zeros((19 * n_leaves + 768, len(outcomes)))
        new.leaf_counts = np.zeros((19 * n_leaves + 768, len(outcomes)), dtype=np.int64)
        new.renumbered = np.full(self.n_leaves, -1, dtype=np.int64)  # leaf number here -> there (-1: dead)
        new.reserve_experiences(len(self.leaf_of))  # the same room for experiences to come
        new.n_experiences = self.n_experiences
        columns = np.array([new.column[outcome] for outcome in self.column], dtype=np.int64)  # old column -> new
        _laid_out_kernel(order, self.feature, self.low, self.high, self.children, self.is_leaf, self.leaf_number,
                         self.slot, self.size, self.value, self.numeric, self.gain, self.first, self.one_input,
                         self.leaf_probabilities, self.leaf_counts, self.leaf_of, self.n_experiences, columns,
                         new.feature, new.low, new.high, new.children, new.is_leaf, new.leaf_number, new.slot,
                         new.size, new.value, new.numeric, new.gain, new.first, new.one_input,
                         new.leaf_probabilities, new.leaf_counts, new.leaf_of, new.renumbered)
        if self._objects_current():
            new._objects = [self._objects[i] for i in order.tolist()]
            new._objects_at = self._objects_at
            for i, node in enumerate(new._objects):
                node._node = i
        else:
            new._objects = None
        new.n_nodes, new.n_leaves = n, n_leaves
        return new

    def reserve_experiences(self, n_experiences: int) -> None:
        """Room in ``leaf_of`` for ``n_experiences`` experiences (which is how many there are)."""
        self.room_for_experiences(n_experiences)
        self.n_experiences = n_experiences

    def room_for_experiences(self, n_experiences: int) -> None:
        """Room in ``leaf_of`` for ``n_experiences`` experiences."""
        if n_experiences > len(self.leaf_of):
            grown = np.full(max(n_experiences, 2 * len(self.leaf_of), 16), -1, dtype=np.int64)
            grown[:len(self.leaf_of)] = self.leaf_of
            self.leaf_of = grown

    def _append(self, root: Any) -> int:
        """Append the nodes of the subtree ``root`` (pre-order, true branch first); its root's number.

        Every node gets its number in ``node._node``.
        """
        nodes: list[Any] = []
        stack = [root]
        while stack:
            node = stack.pop()
            node._node = self.n_nodes + len(nodes)
            nodes.append(node)
            if hasattr(node, "true_branch"):
                stack.append(node.false_branch)
                stack.append(node.true_branch)
        first, n_leaves = self.n_nodes, sum(1 for node in nodes if not hasattr(node, "true_branch"))
        self._reserve(first + len(nodes), self.n_leaves + n_leaves)
        inf = math.inf
        feature, low, high, children, is_leaf, leaf_number = [], [], [], [], [], []
        slot, size, value, numeric = [], [], [], []
        column = self.column
        rows, counts = [], []
        for i, node in enumerate(nodes, start=first):
            if hasattr(node, "true_branch"):
                slot.append(node._slot)
                size.append(node.n_experiences)
                feature.append(node.feature)
                value.append(node.value)
                numeric.append(node.kind == NUMERIC)
                if node.kind == NUMERIC:
                    low.append(math.nextafter(node.value, inf))
                    high.append(inf)
                else:
                    low.append(node.value)
                    high.append(node.value)
                children.append(node.false_branch._node)
                children.append(node.true_branch._node)
                is_leaf.append(False)
                leaf_number.append(-1)
            else:
                slot.append(-1)
                size.append(0)
                feature.append(0)
                value.append(0.0)
                numeric.append(False)
                low.append(inf)
                high.append(inf)
                children.append(i)  # a leaf is its own child
                children.append(i)
                is_leaf.append(True)
                leaf_number.append(self.n_leaves + len(rows))
                row = [0.0] * len(column)
                count_row = [0] * len(column)
                total = sum(node.counts.values())
                for outcome, count in node.counts.items():
                    row[column[outcome]] = count / total
                    count_row[column[outcome]] = count
                rows.append(row)
                counts.append(count_row)
        end = first + len(nodes)
        self.feature[first:end] = feature
        self.low[first:end] = low
        self.high[first:end] = high
        self.children[2 * first:2 * end] = children
        self.is_leaf[first:end] = is_leaf
        self.leaf_number[first:end] = leaf_number
        self.slot[first:end] = slot
        self.size[first:end] = size
        self.value[first:end] = value
        self.numeric[first:end] = numeric
        self.objects.extend(nodes)
        if rows:
            self.leaf_probabilities[self.n_leaves:self.n_leaves + len(rows)] = rows
            self.leaf_counts[self.n_leaves:self.n_leaves + len(rows)] = counts
        self.n_nodes = end
        self.n_leaves += len(rows)
        return first

    def _append_grown(self, grown: GrownSubtree, slots: list[int]) -> int:
        """``_append`` for a subtree ``grow`` just grew, from its arrays: no node objects are made.

        Its kept old nodes (``GrownSubtree.reused``) stay where they are; the new ones are appended.
        """
        n_reused = int(np.count_nonzero(grown.reused >= 0)) if grown.n_kept else 0
        first, n = self.n_nodes, len(grown.split_of) - n_reused
        n_leaves = n - len(grown.feature)
        self._reserve(first + n, self.n_leaves + n_leaves)
        _append_grown_kernel(self.feature, self.low, self.high, self.children, self.is_leaf, self.leaf_number,
                             self.slot, self.size, self.value, self.numeric, self.gain, self.first, self.one_input,
                             self.leaf_probabilities, self.leaf_counts, self.leaf_of, first, self.n_leaves,
                             grown.members, grown.split_of, grown.true_child, grown.false_child, grown.start,
                             grown.end, grown.counts, grown.one_input, grown.feature, grown.numeric, grown.value,
                             np.nextafter(grown.value, math.inf), grown.gain, np.asarray(slots, dtype=np.int64),
                             self.table_column, grown.reused, np.empty(len(grown.split_of), dtype=np.int64))
        if self._objects is not None:
            self._objects.extend([None] * n)
        self.n_nodes = first + n
        self.n_leaves += n_leaves
        return first

    def _reserve(self, n_nodes: int, n_leaves: int) -> None:
        if n_nodes > len(self.feature):
            capacity = max(n_nodes, 2 * len(self.feature))
            for name in ("feature", "low", "high", "is_leaf", "leaf_number", "slot", "size", "value", "numeric",
                         "gain", "first", "one_input"):
                setattr(self, name, _grown(getattr(self, name), capacity))
            self.children = _grown(self.children, 2 * capacity)
        if n_leaves > len(self.leaf_probabilities):
            capacity = max(n_leaves, 2 * len(self.leaf_probabilities))
            self.leaf_probabilities = _grown(self.leaf_probabilities, capacity)
            self.leaf_counts = _grown(self.leaf_counts, capacity)

    @property
    def mostly_unreachable(self) -> bool:
        """Whether replaced subtrees take most of the arrays (then flattening the tree again pays)."""
        return mostly_unreachable(self.n_nodes, self.n_unreachable)

    # ---------------------------------------------------------------- routing
    def leaf_distribution(self, number: int) -> dict[Hashable, float]:
        """Leaf ``number``'s prediction ``P(outcome) = count / total``, in sorted outcome order (as ``Leaf.distribution``)."""
        counts = self.leaf_counts[number].tolist()
        total = sum(counts)
        outcome_list = self.outcome_list
        return {outcome_list[k]: c / total for k, c in enumerate(counts) if c}

    def route_one(self, x: Any) -> int:
        """Leaf number of one input (a sequence of floats; a tuple is the quickest to hand over)."""
        return _route_one(self.feature, self.low, self.high, self.children, self.is_leaf, self.leaf_number,
                          tuple(x), self.root)

    def route(self, X: np.ndarray, start: int | None = None) -> np.ndarray:
        """Leaf number of each row of X (float64, C-contiguous), walking down from node ``start`` (the root)."""
        return _route(self.feature, self.low, self.high, self.children, self.is_leaf, self.leaf_number,
                      np.ascontiguousarray(X, dtype=np.float64), self.root if start is None else int(start))


@njit
def mostly_unreachable(n_nodes, n_unreachable):  # pragma: no cover
    """``CompiledTree.mostly_unreachable`` of a tree of ``n_nodes`` nodes, ``n_unreachable`` of them in replaced
    subtrees (also read by the compiled group add, after a regrowth)."""
    return n_unreachable > 1024 + 16 * (n_nodes - n_unreachable)


@njit
def mean_outcomes(probabilities, values):  # pragma: no cover
    """The mean outcome of each row of ``probabilities`` (n, k), ``values`` (k,) float64: sum_j p_j * v_j.

    Summed in column order, from 0.0, row by row, so that a row's mean depends on its distribution
    alone: the same on every machine (a BLAS product's sums depend on its kernel and on a row's place
    in the matrix), and the mean of a few rows is the mean they have in the whole matrix.
    """
    means = np.empty(probabilities.shape[0])
    for row in range(probabilities.shape[0]):
        means[row] = mean_of_row(probabilities, row, values)
    return means


@njit
def mean_of_row(probabilities, row, values):  # pragma: no cover
    """``mean_outcomes`` of one row."""
    total = 0.0
    for j in range(values.shape[0]):
        total += probabilities[row, j] * values[j]
    return total


@leaf_njit  # (without reference counting: its thirty-five arrays were counted at every regrowth)
def _append_grown_kernel(feature, low, high, children, is_leaf, leaf_number, slot, size, node_value, node_numeric,
                         node_gain, leaf_first, leaf_one_input, leaf_probabilities, leaf_counts, leaf_of, first,
                         first_leaf, members, split_of, true_child, false_child, start, end, counts, one_input,
                         split_feature, split_numeric, split_value, split_above, split_gain, split_slots,
                         outcome_columns, reused, number):  # pragma: no cover
    """Write the nodes of a grown subtree (``GrownSubtree``) as nodes ``first, first + 1, ...`` of the flattened
    tree, its leaves' counts and distributions ``count / total`` as leaves ``first_leaf, ...``, and which leaf
    holds each of its experiences (``CompiledTree._append_grown``).  A kept old node (``reused``) is not
    written: its parent points to it where it is.  ``number``: scratch, one int per node of the subtree."""
    n_new = 0
    for i in range(split_of.shape[0]):
        if reused[i] >= 0:
            number[i] = reused[i]
        else:
            number[i] = first + n_new
            n_new += 1
    leaf = first_leaf
    for i in range(split_of.shape[0]):
        if reused[i] >= 0:
            continue
        node = number[i]
        s = split_of[i]
        size[node] = end[i] - start[i]
        if s >= 0:
            feature[node] = split_feature[s]
            if split_numeric[s]:  # x > v: low just above v, high = inf
                low[node] = split_above[s]
                high[node] = math.inf
            else:  # x = v
                low[node] = split_value[s]
                high[node] = split_value[s]
            children[2 * node] = number[false_child[i]]
            children[2 * node + 1] = number[true_child[i]]
            is_leaf[node] = False
            leaf_number[node] = -1
            slot[node] = split_slots[s]
            node_value[node] = split_value[s]
            node_numeric[node] = split_numeric[s]
            node_gain[node] = split_gain[s]
        else:
            feature[node] = 0
            low[node] = math.inf
            high[node] = math.inf
            children[2 * node] = node  # a leaf is its own child
            children[2 * node + 1] = node
            is_leaf[node] = True
            leaf_number[node] = leaf
            slot[node] = -1
            node_value[node] = 0.0
            node_numeric[node] = False
            node_gain[node] = 0
            leaf_first[node] = members[start[i]]
            leaf_one_input[node] = one_input[i]
            for j in range(start[i], end[i]):
                leaf_of[members[j]] = node
            total = 0
            for k in range(counts.shape[1]):
                total += counts[i, k]
            row = leaf_probabilities[leaf]
            row[:] = 0.0
            leaf_counts[leaf, :] = 0
            for k in range(counts.shape[1]):
                row[outcome_columns[k]] = counts[i, k] / total
                leaf_counts[leaf, outcome_columns[k]] = counts[i, k]
            leaf += 1


@njit
def _replaced_parts(is_leaf, leaf_number, node_slot, local_of, old_node, old_parent, reused):  # pragma: no cover
    """The leaf numbers of the old subtree (``_old_subtree``), how many of its nodes are not kept (under no node
    of ``reused``, see ``GrownSubtree``) and the slots of those splits."""
    n_old = old_node.shape[0]
    kept = np.zeros(n_old, dtype=np.bool_)
    for i in range(reused.shape[0]):
        if reused[i] >= 0:
            kept[local_of[reused[i]]] = True
    leaves = np.empty(n_old, dtype=np.int64)
    slots = np.empty(n_old, dtype=np.int64)
    n_leaves, n_dead, n_slots = 0, 0, 0
    for j in range(n_old):  # pre-order: a parent before its children
        node = old_node[j]
        if is_leaf[node]:
            leaves[n_leaves] = leaf_number[node]
            n_leaves += 1
        if old_parent[j] >= 0 and kept[old_parent[j]]:
            kept[j] = True
        if not kept[j]:
            n_dead += 1
            if not is_leaf[node]:
                slots[n_slots] = node_slot[node]
                n_slots += 1
    return leaves[:n_leaves].copy(), n_dead, slots[:n_slots].copy()


@njit
def _laid_out_kernel(order, feature, low, high, children, is_leaf, leaf_number, slot, size, value, numeric, gain,
                     first, one_input, leaf_probabilities, leaf_counts, leaf_of, n_experiences, columns, new_feature,
                     new_low, new_high, new_children, new_is_leaf, new_leaf_number, new_slot, new_size, new_value,
                     new_numeric, new_gain, new_first, new_one_input, new_leaf_probabilities, new_leaf_counts,
                     new_leaf_of, renumbered):  # pragma: no cover
    """``CompiledTree.rebuilt``'s copy: node ``order[i]`` becomes node i (its children renumbered), the leaves are
    numbered in that order (old number -> new in ``renumbered``) with their counts and distributions in the new
    ``columns``, and ``leaf_of`` follows.  A leaf's size is 0, as ``build`` leaves it.  (One pass, instead of
    some twenty numpy operations that each make a temporary array.)"""
    number = np.full(is_leaf.shape[0], -1, dtype=np.int64)  # old node -> new (-1: a replaced subtree's)
    for i in range(order.shape[0]):
        number[order[i]] = i
    n_leaves = 0
    for i in range(order.shape[0]):
        node = order[i]
        new_feature[i] = feature[node]
        new_low[i] = low[node]
        new_high[i] = high[node]
        new_slot[i] = slot[node]
        new_value[i] = value[node]
        new_numeric[i] = numeric[node]
        new_gain[i] = gain[node]
        new_first[i] = first[node]
        new_one_input[i] = one_input[node]
        new_children[2 * i] = number[children[2 * node]]
        new_children[2 * i + 1] = number[children[2 * node + 1]]
        new_is_leaf[i] = is_leaf[node]
        if is_leaf[node]:
            old = leaf_number[node]
            new_leaf_number[i] = n_leaves
            new_size[i] = 0
            renumbered[old] = n_leaves
            for k in range(columns.shape[0]):
                new_leaf_probabilities[n_leaves, columns[k]] = leaf_probabilities[old, k]
                new_leaf_counts[n_leaves, columns[k]] = leaf_counts[old, k]
            n_leaves += 1
        else:
            new_leaf_number[i] = -1
            new_size[i] = size[node]
    for e in range(n_experiences):
        new_leaf_of[e] = number[leaf_of[e]] if leaf_of[e] >= 0 else -1


@njit
def _preorder(children, is_leaf, root):  # pragma: no cover
    """The nodes reachable from ``root`` in pre-order, the true branch first (``CompiledTree._append``'s order)."""
    stack = np.empty(is_leaf.shape[0] + 1, dtype=np.int64)
    order = np.empty(is_leaf.shape[0], dtype=np.int64)
    stack[0] = root
    depth, n = 1, 0
    while depth > 0:
        depth -= 1
        node = stack[depth]
        order[n] = node
        n += 1
        if not is_leaf[node]:
            stack[depth] = children[2 * node]  # false branch, popped after the true branch's subtree
            stack[depth + 1] = children[2 * node + 1]
            depth += 2
    return order[:n].copy()


@njit
def _route_one(feature, low, high, children, is_leaf, leaf_number, x, start):  # pragma: no cover
    node = start
    while not is_leaf[node]:
        value = x[feature[node]]
        node = children[2 * node + (1 if (value >= low[node]) != (value > high[node]) else 0)]
    return leaf_number[node]


@njit
def _route(feature, low, high, children, is_leaf, leaf_number, X, start):  # pragma: no cover
    leaves = np.empty(X.shape[0], dtype=np.int64)
    for row in range(X.shape[0]):
        node = start
        while not is_leaf[node]:
            x = X[row, feature[node]]
            passes = (x >= low[node]) != (x > high[node])
            node = children[2 * node + (1 if passes else 0)]
        leaves[row] = leaf_number[node]
    return leaves


# --------------------------------------------------------------------------------------------
# The statistics a tree keeps: its experiences and the count tables of its split nodes
# --------------------------------------------------------------------------------------------
class Choice(NamedTuple):
    """The best test ``TreeStatistics.best_splits`` found for one node."""

    feature: int
    kind: str
    value: float
    gain: float  # bits
    margin: int  # lead over any test that divides the node differently, in fixed-point n * gain
    true_counts: np.ndarray  # outcome counts of the true branch (table columns)
    false_counts: np.ndarray


# The arrays (and what they are made from: the layout, the outcomes, min_gain) that ``add_experience``
# reads and writes (``tree_group`` keeps a compiled view of them).
@_viewed("inputs", "rows", "outcome_column", "tables", "branch_counts", "margins", "xlogx", "_layout", "outcomes",
         "min_gain", "count", "_free")
class TreeStatistics:
    """The experiences of one C4.5 tree and the count tables of its split nodes.

    Experiences are kept in arrival order in growing buffers.  Every distinct (input, value)
    pair is a *row* and every distinct outcome a *column* (both numbered in arrival order), and
    each split node owns a *slot*: ``tables[slot, row, column]`` counts the node's experiences
    with that input value and outcome, ``branch_counts[slot, b, column]`` the outcomes of its
    true (b = 0) and false (b = 1) branch, ``margins[slot]`` the lead of its test.

    Parameters
    ----------
    min_gain : float
        A node is split only when its best test gains more than this (bits).

    Notes
    -----
    The tables are one array of shape (nodes, distinct input values, outcomes).  That is small
    for RL-DT's discrete inputs; inputs with thousands of distinct values (continuous data) make
    it large and the tree slow.
    """

    def __init__(self, min_gain: float) -> None:
        self._view: Any = None  # a compiled view of the arrays (tree_group), dropped when one is replaced
        self.min_gain = min_gain
        # [0] how many experiences the buffers hold, [1] how many slots are free, [2] the first slot never used
        # (``n_experiences``, ``n_free``, ``next_slot``): in an array, which the compiled group add (tree_group)
        # counts in as it stores and regrows, through the statistics' view.
        self.count = np.zeros(3, dtype=np.int64)
        self.n_features: int | None = None
        self.outcomes: list[Hashable] = []  # sorted
        self.inputs = np.zeros((0, 0))  # (capacity, d) the x vectors
        self.rows = np.zeros((0, 0), dtype=np.int64)  # (capacity, d) row of each x[f]
        self.outcome_column = np.zeros(0, dtype=np.int64)  # (capacity,) column of each y
        self.value_row: list[dict[float, int]] = []
        self.row_feature: list[int] = []
        self.row_value: list[float] = []
        self.outcome_index: dict[Hashable, int] = {}
        self.outcome_list: list[Hashable] = []  # in arrival order (the tables' columns)
        self.tables = np.zeros((0, 0, 0), dtype=np.int32)
        self.branch_counts = np.zeros((0, 2, 0), dtype=np.int64)
        self.margins = np.zeros(0, dtype=np.int64)
        # The slots of discarded split nodes, a stack (free[:n_free], the last taken first), with room for every slot.
        self._free = np.zeros(0, dtype=np.int64)
        self.xlogx = shared_xlogx_table(2)
        self._layout: CandidateLayout | None = None
        self._sorted_columns: list[tuple[int, Hashable]] | None = None

    n_experiences = _counted("count", 0, "How many experiences the buffers hold.")
    n_free = _counted("count", 1, "How many slots of discarded splits are free (``_free[:n_free]``).")
    next_slot = _counted("count", 2, "The first slot never given out.")

    # ---------------------------------------------------------------- storing experiences
    def store(self, x: Any, y: Hashable) -> int:
        """Check and append one experience; return its index."""
        values = plain_input(x, self.n_features)
        if values is None:  # not a plain tuple of numbers: the careful check, with its error messages
            values = as_input_vector(x, self.n_features).tolist()
        y = check_outcome(y)
        if self.n_features is None:
            return self.append(np.array([values], dtype=float), [y])
        return self._append_one(values, y)

    def store_many(self, X: Any, Y: Any) -> None:
        X_checked, Y_list = self.check_many(X, Y)
        if len(Y_list):
            self.append(X_checked, Y_list)

    def check_many(self, X: Any, Y: Any) -> tuple[np.ndarray, list[Hashable]]:
        X_checked = as_input_matrix(X, self.n_features)
        Y_list = list(Y) if not isinstance(Y, np.ndarray) else Y.tolist()
        if len(Y_list) != len(X_checked):
            raise ValueError(
                f"X has {len(X_checked)} rows but Y has {len(Y_list)} outcomes: "
                "give one outcome per input"
            )
        return X_checked, [check_outcome(y) for y in Y_list]

    def _append_one(self, values: list[float], y: Hashable) -> int:
        """``append`` for one checked experience, without numpy's per-call overhead (the hot path)."""
        count = self.count  # (n_experiences, read and written here without its property: every add comes here)
        index = int(count[0])
        self._room_for(index)
        self.inputs[index] = values
        rows, grew = self._rows_of(values)  # a new input value or outcome: the count tables may need room
        self.rows[index] = rows
        column = self.outcome_index.get(y)
        if column is None:
            column = self.outcome_index[y] = len(self.outcome_list)
            self.outcome_list.append(y)
            self.outcomes = sorted(self.outcome_list, key=outcome_sort_key)
            self._sorted_columns = None
            grew = True
        self.outcome_column[index] = column
        count[0] = index + 1
        if grew:
            self.reserve_tables(self.next_slot)
        return index

    def _room_for(self, index: int) -> None:
        """Room in the buffers for experience ``index`` (doubling them), and x log x up to its count."""
        if index == len(self.inputs):
            capacity = 2 * len(self.inputs)
            self.inputs = _grown(self.inputs, capacity)
            self.rows = _grown(self.rows, capacity)
            self.outcome_column = _grown(self.outcome_column, capacity)
        if index + 1 >= len(self.xlogx):
            self.xlogx = shared_xlogx_table(index + 2)

    def _rows_of(self, values: list[float]) -> tuple[list[int], bool]:
        """The table row of each input value, a new row for a value not seen before (the layout to be made again);
        whether there was one."""
        rows = []
        grew = False
        for f, value in enumerate(values):
            value_row = self.value_row[f]
            row = value_row.get(value)
            if row is None:
                row = value_row[value] = len(self.row_feature)
                self.row_feature.append(f)
                self.row_value.append(value)
                self._layout = None
                grew = True
            rows.append(row)
        return rows, grew

    def make_room(self, compiled: CompiledTree, values: list[float]) -> None:
        """What ``store`` and ``add_experience`` do for the next experience, input ``values`` (checked), before it
        is written: a row for each new input value, room in the buffers, the x log x table and ``compiled.leaf_of``.
        ``tree_group``'s compiled add, which leaves a tree untouched for want of them, can then add it as
        ``C45Tree.add`` would (the experience is ordinary, unless its outcome is new to the tree)."""
        index = self.n_experiences
        self._room_for(index)
        if self._rows_of(values)[1]:
            self.reserve_tables(self.next_slot)
        compiled.room_for_experiences(index + 1)

    def append(self, X: np.ndarray, Y: list[Hashable]) -> int:
        """Append checked experiences to the buffers; return the index of the first."""
        n_new, d = X.shape
        if self.n_features is None:
            self.n_features = d
            self.value_row = [{} for _ in range(d)]
            self.inputs = np.zeros((16, d))
            self.rows = np.zeros((16, d), dtype=np.int64)
            self.outcome_column = np.zeros(16, dtype=np.int64)
        start = self.n_experiences
        end = start + n_new
        if end > len(self.inputs):
            capacity = max(end, 2 * len(self.inputs))
            self.inputs = _grown(self.inputs, capacity)
            self.rows = _grown(self.rows, capacity)
            self.outcome_column = _grown(self.outcome_column, capacity)
        self.inputs[start:end] = X
        for f in range(d):
            value_row = self.value_row[f]
            column = X[:, f]
            for value in np.unique(column).tolist():
                if value not in value_row:
                    value_row[value] = len(self.row_feature)
                    self.row_feature.append(f)
                    self.row_value.append(value)
                    self._layout = None
            self.rows[start:end, f] = [value_row[v] for v in column.tolist()]
        new_outcomes = False
        for i, y in enumerate(Y):
            column_index = self.outcome_index.get(y)
            if column_index is None:
                column_index = len(self.outcome_list)
                self.outcome_index[y] = column_index
                self.outcome_list.append(y)
                new_outcomes = True
            self.outcome_column[start + i] = column_index
        self.n_experiences = end
        if new_outcomes:
            self.outcomes = sorted(self.outcome_list, key=outcome_sort_key)
            self._sorted_columns = None
        if end >= len(self.xlogx):
            self.xlogx = shared_xlogx_table(end + 1)
        self.reserve_tables(self.next_slot)
        return start

    # ---------------------------------------------------------------- searching and counting
    def best_splits(self, tables: np.ndarray, slots: np.ndarray, sizes: np.ndarray) -> tuple[list[Choice | None], np.ndarray]:
        """The best test of each node ``tables[slots]`` (None where none gains enough) and the nodes' outcome counts."""
        layout = self.layout()
        search = best_splits(tables, slots, len(self.outcome_list), sizes, layout, self.xlogx, self.min_gain)
        choices: list[Choice | None] = []
        for p in range(len(sizes)):
            if not search.found[p]:
                choices.append(None)
                continue
            yes = search.true_counts[p]
            choices.append(Choice(
                int(search.feature[p]), NUMERIC if search.numeric[p] else CATEGORICAL, float(search.value[p]),
                self.bits(int(search.gain[p]), int(sizes[p])), int(search.margin[p]), yes, search.totals[p] - yes,
            ))
        return choices, search.totals

    def search_nodes(self, slots: list[int], sizes: list[int]) -> list[tuple[int, str, float, float, int] | None]:
        """``best_splits`` of kept nodes for ``add``: per node (feature, kind, value, gain in bits, margin), or None."""
        layout = self.layout()
        packed = _search_nodes(self.tables, np.array(slots, dtype=np.int64), len(self.outcome_list),
                               np.array(sizes, dtype=np.int64), layout.order, layout.block, self.xlogx,
                               float(self.min_gain))
        return self.choices(packed, sizes)

    def choices(self, packed: np.ndarray, sizes: list[int]) -> list[tuple[int, str, float, float, int] | None]:
        """The packed search of nodes of ``sizes`` experiences: (feature, kind, value, gain in bits, margin) or None."""
        row_feature, row_value = self.row_feature, self.row_value
        scale = FIXED_POINT_SCALE
        return [(row_feature[row], NUMERIC if numeric else CATEGORICAL, row_value[row], gain / (size * scale), margin)
                if found else None
                for (found, row, numeric, gain, margin), size in zip(packed.tolist(), sizes)]

    @staticmethod
    def bits(gain: int, n: int) -> float:
        """A fixed-point n * gain as a gain in bits."""
        return gain / (n * FIXED_POINT_SCALE)

    def layout(self, others: Sequence[TreeStatistics] = ()) -> CandidateLayout:
        """The distinct input values in the split search's order (rebuilt after a new value arrived), or the layout of
        the first of ``others`` that holds the same rows (the trees of a group see the same inputs; a layout is
        only read, never written)."""
        if self._layout is None:
            for other in others:
                if other._layout is not None and other.row_feature == self.row_feature \
                        and other.row_value == self.row_value:
                    self._layout = other._layout
                    break
            else:
                self._layout = CandidateLayout.build(self.row_feature, self.row_value)
        return self._layout

    def grow(self, indices: np.ndarray) -> GrownSubtree:
        """Grow the C4.5 subtree of experiences ``indices`` (compiled ``C45Tree._grow_in_python``)."""
        layout = self.layout()
        none = _NO_OLD_NODES
        return GrownSubtree(*_grow_kernel(
            np.ascontiguousarray(indices, dtype=np.int64), self.rows, self.outcome_column, len(self.row_feature),
            len(self.outcome_list), layout.order, layout.block, layout.row_feature, layout.row_value,
            layout.value_of_row, self.xlogx, float(self.min_gain), none, none, none, none, none, none, _NO_OLD_FLAGS,
            _NO_OLD_TABLES, none, none, 0, 0))

    def regrow(self, compiled: CompiledTree, top: int, parent: int, went_true: bool,
               added: int) -> tuple[np.ndarray, int] | None:
        """Grow the subtree of node ``top`` of ``compiled`` again from its experiences, as ``grow`` does, and put it
        in the old one's place (``parent``'s true or false branch; the root if -1), in one compiled call.

        A node of the new subtree whose experiences are exactly those of a node of the old one is
        that node, which stays where it is with its slot: the same experiences grow the same subtree.
        Except on the path of experience ``added`` (the one just added: the add counted it there but
        stopped at ``top``), as far as its nodes are not confirmed (``_confirm_path``).

        Returns None when a leaf grew into a leaf (nothing changed), else the splice: the leaf
        numbers of the old subtree and the new subtree's root, where the inputs that reached those
        leaves are to be routed again from (the kept leaves too: the tests above them changed).
        """
        layout = self._layout if self._layout is not None else self.layout()
        while True:
            view, compiled_view = self._view, compiled._view
            counted = view is not None and compiled_view is not None and compiled.table_column is not None
            if counted:
                # The views are current (replacing an array drops them): the arrays in two arguments, the counts
                # moved in their count arrays.
                (status, new_top, n_dead, n_new, n_new_leaves, n_free, next_or_fresh, leaves) = _regrow_through_views((
                    view, compiled_view, top, parent, bool(went_true), added))
            else:
                (status, new_top, n_dead, n_new, n_new_leaves, n_free, next_or_fresh, leaves) = _regrow_in_place(
                    compiled.feature, compiled.low, compiled.high, compiled.children, compiled.is_leaf,
                    compiled.leaf_number, compiled.slot, compiled.size, compiled.value, compiled.numeric,
                    compiled.gain, compiled.first, compiled.one_input, compiled.leaf_probabilities,
                    compiled.leaf_counts, compiled.leaf_of, compiled.table_column, compiled.n_nodes,
                    compiled.n_leaves, compiled.n_experiences, top, parent, went_true, added, self.tables,
                    self.branch_counts, self.margins, self._free, self.n_free, self.next_slot, self.rows,
                    self.outcome_column, len(self.row_feature), len(self.outcome_list), layout.order,
                    layout.block, layout.row_feature, layout.row_value, layout.value_of_row, self.xlogx,
                    float(self.min_gain))
            if status != NEEDS_ROOM:
                break
            n_fresh = next_or_fresh  # slots needed past next_slot
            # Rarely: make room (node and leaf arrays both, with as much again to spare, so that the one
            # not short now does not stop the next regrowth) and grow again.
            compiled._reserve(2 * (compiled.n_nodes + n_new), 2 * (compiled.n_leaves + n_new_leaves))
            self.reserve_tables(2 * (self.next_slot + n_fresh))
        if status == STAYS_A_LEAF:
            return None
        if not counted:
            self.n_free, self.next_slot = n_free, next_or_fresh
            compiled.n_unreachable += n_dead
            compiled.n_nodes += n_new
            compiled.n_leaves += n_new_leaves
            if parent < 0:
                compiled.root = new_top
        # (Node objects made before are made again when read: the add that led here moved the count.)
        return leaves, new_top

    def keep_grown_tables(self, grown: GrownSubtree) -> list[int]:
        """Give each split of a grown subtree a slot with its count table, branch counts and margin; their slots."""
        slots = self._allocate_slots(len(grown.feature))
        if slots:
            _store_grown_tables(self.tables, self.branch_counts, self.margins, np.asarray(slots, dtype=np.int64),
                                grown.tables, grown.true_counts, grown.counts, grown.split_of, grown.margin)
        return slots

    def sorted_columns(self) -> list[tuple[int, Hashable]]:
        """``(table column, outcome)`` pairs in sorted outcome order."""
        if self._sorted_columns is None:
            self._sorted_columns = sorted(enumerate(self.outcome_list), key=lambda item: outcome_sort_key(item[1]))
        return self._sorted_columns

    def counts_of_columns(self, per_column: list[int]) -> dict[Hashable, int]:
        """``outcome -> count`` from counts per table column, in sorted outcome order, zeros left out."""
        return {outcome: per_column[k] for k, outcome in self.sorted_columns() if per_column[k]}

    def _path_arguments(self, compiled: CompiledTree, index: int) -> tuple:
        """The arguments of the compiled ``walk_and_count`` and ``add_experience`` (the same for both) for experience
        ``index`` on the flattened tree ``compiled``."""
        layout = self._layout if self._layout is not None else self.layout()
        return (compiled.feature, compiled.low, compiled.high, compiled.children, compiled.is_leaf,
                compiled.leaf_number, compiled.slot, compiled.size, compiled.value, compiled.numeric,
                compiled.gain, compiled.first, compiled.one_input, compiled.leaf_counts,
                compiled.leaf_probabilities, compiled.leaf_of, compiled.table_column, int(compiled.counters[1]),
                self.inputs, index, self.tables, self.branch_counts, self.margins, self.rows,
                self.outcome_column, len(self.outcome_list), self.xlogx, float(self.min_gain),
                layout.order, layout.block, layout.feature_of_row, layout.value_of_row)

    def walk_and_count(self, compiled: CompiledTree, index: int) -> tuple[np.ndarray, int, np.ndarray]:
        """Walk experience ``index`` down the flattened tree ``compiled``, counting it at every split on
        the way and searching the unproved ones again: (rows node, went_true, size, slot, n * gain,
        certain per split of the path; the leaf node; the packed search of the unproved splits, see
        ``choices``), see ``walk_and_count``."""
        return walk_and_count(*self._path_arguments(compiled, index))

    def add_experience(self, compiled: CompiledTree, index: int) -> tuple[int, int, int, bool, int]:
        """``add_experience`` of stored experience ``index`` on ``compiled``, the tree's flattened arrays (which
        must have a column for every outcome): (what was found, node to grow again, its parent, whether it is
        the parent's true branch, the leaf's number)."""
        if index >= len(compiled.leaf_of):
            compiled.reserve_experiences(index + 1)
        compiled.counters[0] = index + 1  # (n_experiences, without its property: every add comes here)
        return add_experience(*self._path_arguments(compiled, index))

    def count_tables(self, groups: list[np.ndarray]) -> np.ndarray:
        """Count tables (len(groups), rows, outcomes) of groups of experiences, by bincount."""
        n_rows, n_outcomes = len(self.row_feature), len(self.outcome_list)
        sizes = np.array([len(g) for g in groups], dtype=np.int64)
        members = np.concatenate(groups)
        group_of = np.repeat(np.arange(len(groups), dtype=np.int64), sizes)
        codes = (group_of[:, None] * n_rows + self.rows[members]) * n_outcomes
        codes += self.outcome_column[members][:, None]
        flat = np.bincount(codes.ravel(), minlength=len(groups) * n_rows * n_outcomes)
        return flat.reshape(len(groups), n_rows, n_outcomes).astype(np.int32)

    def keep_tables(self, table: np.ndarray, choice: Choice) -> int:
        """Give a new split node a slot holding its count table, branch counts and margin; return the slot."""
        n_rows, n_outcomes = len(self.row_feature), len(self.outcome_list)
        slot = self._allocate_slot()
        self.tables[slot, :n_rows, :n_outcomes] = table
        self.branch_counts[slot, 0, :n_outcomes] = choice.true_counts
        self.branch_counts[slot, 1, :n_outcomes] = choice.false_counts
        self.margins[slot] = choice.margin
        return slot

    def outcome_counts(self, indices: Any, counts: np.ndarray | None = None) -> dict[Hashable, int]:
        """``outcome -> count`` of these experiences, in sorted outcome order (``counts``: per table column)."""
        if counts is None:
            counts = np.bincount(self.outcome_column[indices], minlength=len(self.outcome_list))
        return self.counts_of_columns(counts.tolist())

    def one_input(self, indices: np.ndarray) -> bool:
        """Whether these experiences all have the same input (then no test can split them)."""
        inputs = self.inputs[indices]
        return bool((inputs == inputs[0]).all())

    # ---------------------------------------------------------------- slots
    @property
    def free_slots(self) -> list[int]:
        """The slots free for new split nodes (the last is taken first)."""
        return self._free[:self.n_free].tolist()

    @free_slots.setter
    def free_slots(self, slots: list[int]) -> None:
        self.n_free = 0
        self.release(slots)

    def _allocate_slot(self) -> int:
        if self.n_free:
            self.n_free -= 1
            slot = int(self._free[self.n_free])
            self.tables[slot] = 0
            return slot
        slot = self.next_slot
        self.next_slot += 1
        self.reserve_tables(self.next_slot)
        return slot

    def _allocate_slots(self, n: int) -> list[int]:
        """``n`` slots, as ``n`` calls of ``_allocate_slot`` give them, without zeroing the reused ones' tables."""
        n_reused = min(n, self.n_free)
        slots = self._free[self.n_free - n_reused:self.n_free][::-1].tolist()  # pop() order
        self.n_free -= n_reused
        if n > n_reused:
            slots.extend(range(self.next_slot, self.next_slot + n - n_reused))
            self.next_slot += n - n_reused
            self.reserve_tables(self.next_slot)
        return slots

    def release(self, slots: list[int]) -> None:
        """Free the slots of discarded split nodes."""
        end = self.n_free + len(slots)
        if end > len(self._free):
            self._free = _grown(self._free, max(end, len(self.tables)))
        self._free[self.n_free:end] = slots
        self.n_free = end

    def reserve_tables(self, n_slots: int) -> None:
        """Grow the (slots, rows, outcomes) array, doubling any dimension that is too small."""
        need = (n_slots, len(self.row_feature), len(self.outcome_list))
        have = self.tables.shape
        if all(n <= h for n, h in zip(need, have)):
            return
        shape = tuple(h if n <= h else max(n, 2 * h, 4) for n, h in zip(need, have))
        grown = np.zeros(shape, dtype=np.int32)
        grown[: have[0], : have[1], : have[2]] = self.tables
        self.tables = grown
        branch_counts = np.zeros((shape[0], 2, shape[2]), dtype=np.int64)
        branch_counts[: have[0], :, : have[2]] = self.branch_counts
        self.branch_counts = branch_counts
        self.margins = _grown(self.margins, shape[0])
        self._free = _grown(self._free, shape[0])  # room for every slot (``_regrow_in_place`` frees slots in place)


# --------------------------------------------------------------------------------------------
# Checking inputs and outcomes at the public boundary
# --------------------------------------------------------------------------------------------
def _grown(array: np.ndarray, capacity: int) -> np.ndarray:
    grown = np.zeros((capacity,) + array.shape[1:], dtype=array.dtype)
    grown[: len(array)] = array
    return grown


def outcome_sort_key(outcome: Hashable) -> tuple:
    """Numbers by value first, then anything else by type name and repr."""
    if isinstance(outcome, Real):
        return (0, float(outcome), "")
    return (1, type(outcome).__name__, repr(outcome))


def check_outcome(y: Any) -> Hashable:
    kind = type(y)
    if kind is int or kind is bool or kind is float and y == y:  # the common outcomes, fine as they are (y == y: not NaN)
        return y
    if isinstance(y, np.generic):
        y = y.item()
    try:
        hash(y)
    except TypeError:
        raise TypeError(
            f"outcome {y!r} is not hashable: give an int, float, bool or str outcome"
        ) from None
    if isinstance(y, float) and math.isnan(y):
        raise ValueError("outcome is NaN: give a finite outcome (a change, a reward or a flag)")
    return y


def plain_input(x: Any, n_features: int | None) -> list[float] | None:
    """A tuple or list of finite Python numbers as floats, or None for anything else (checked the careful way)."""
    if type(x) is not tuple and type(x) is not list or n_features is None or len(x) != n_features:
        return None
    values = []
    for v in x:
        kind = type(v)
        if kind is int or kind is bool:
            if not -2**53 <= v <= 2**53:
                return None
        elif kind is not float or not math.isfinite(v):
            return None
        values.append(float(v))
    return values


def as_input_vector(x: Any, n_features: int | None) -> np.ndarray:
    array = np.asarray(x)
    if array.ndim != 1:
        raise ValueError(
            f"an input must be a flat sequence <a, s1, ..., sn>, got an array of shape "
            f"{array.shape}: pass one input at a time (or use the *_many methods)"
        )
    return _check_matrix(array[None, :], n_features, "input")[0]


def as_input_matrix(X: Any, n_features: int | None) -> np.ndarray:
    array = np.asarray(X)
    if array.ndim == 1 and array.size == 0:
        array = array.reshape(0, n_features or 0)
    if array.ndim != 2:
        raise ValueError(
            f"X must be a 2-D array of inputs (n, d), got shape {array.shape}: "
            "stack the inputs <a, s1, ..., sn> as rows"
        )
    return _check_matrix(array, n_features, "X")


def _check_matrix(array: np.ndarray, n_features: int | None, what: str) -> np.ndarray:
    if array.dtype.kind not in "biuf":
        raise ValueError(
            f"{what} must hold numbers, got {array.dtype} values: encode actions and state "
            "features as ints or floats"
        )
    width = array.shape[1]
    if width == 0:
        raise ValueError(f"{what} has no values: an input needs at least one feature")
    if n_features is not None and width != n_features:
        raise ValueError(
            f"{what} has {width} values but earlier inputs had {n_features}: give every input "
            f"the same features <a, s1, ..., sn>"
        )
    array = array.astype(float)
    if not np.isfinite(array).all():
        raise ValueError(f"{what} contains NaN or infinity: give finite numbers")
    return array


# --------------------------------------------------------------------------------------------
# Regrowth without numba's dispatcher (``jit.entry_point``)
# --------------------------------------------------------------------------------------------
# ``_regrow_viewed`` as ``TreeStatistics.regrow`` found it, and its compiled code for regrow's arguments (whose
# types never change: the two kinds of views, three arrays the engine makes, ints and a bool).
_viewed_regrowth: tuple[Any, Any] = (None, None)


def _regrow_through_views(arguments: tuple) -> tuple:
    """``_regrow_viewed(*arguments)``, called directly after its first call (``entry_point``)."""
    global _viewed_regrowth
    function, code = _viewed_regrowth
    if function is _regrow_viewed:
        return code(*arguments)
    result = _regrow_viewed(*arguments)
    _viewed_regrowth = (_regrow_viewed, entry_point(_regrow_viewed, arguments))
    return result
