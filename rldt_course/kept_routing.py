"""The leaf each of a fixed set of inputs reaches in a C4.5 tree, kept up to date while the tree learns.

RL-DT's model asks its trees about the same inputs after every change: the inputs
``<a, x_1..x_n>`` of every state-action (``models.TreeModel.to_arrays``).  A change of a tree
touches few of them.  An add changes the counts of one leaf, and a regrowth replaces one
subtree (``tree_engine.TreeStatistics.regrow``).  ``KeptRouting`` keeps, for every input,
the leaf it reaches and that leaf's distribution.  It also keeps the reverse, an index from each
leaf to the inputs in it (a list of rows per leaf).  So an update looks only at the rows of the
leaves that changed and routes again only the rows of replaced leaves, each from the root of
the subtree that replaced them.  It costs a few microseconds where routing every input again
would cost hundreds.

The index is one singly linked list of rows per leaf: ``head[leaf]`` is its first row (-1: none)
and ``link[row]`` the next.  A row routed again moves to the front of its new leaf's list.  The
leaves of a replaced subtree (those the regrowth kept too) have their lists emptied as their rows move.
A list's order does not matter.  The rows an update hands back are sorted.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rldt_course.jit import entry_point, leaf_njit, njit

_NO_NUMBERS = np.zeros(0, dtype=np.int64)  # no leaves (never written to)
# Up to this many rows are sorted by insertion; more by flagging them and reading all flags in order.
_SORTED_AT_MOST = 48
_STACK = 64  # subtrees still to split when rerouting (deeper ones are walked down row by row)


class KeptRouting:
    """The routing of the rows of ``X`` through a flattened tree (``tree_engine.CompiledTree``), kept between changes.

    Parameters
    ----------
    X : numpy.ndarray of shape (n, d)
        The inputs, float64 and C-contiguous.  They are kept, not copied, and must not be modified.
    compiled : CompiledTree
        The tree to route them through now.

    Attributes
    ----------
    leaves : numpy.ndarray of int, shape (n,)
        The leaf number each row reaches.
    probabilities : numpy.ndarray of shape (n, k)
        Each row's leaf distribution as of the last ``update`` (the array callers read; updated in place).
    """

    def __init__(self, X: np.ndarray, compiled: Any) -> None:
        self.X = X
        self.compiled = compiled
        self.leaves = compiled.route(X)
        self.probabilities = compiled.leaf_probabilities[self.leaves]
        n_rows = len(X)
        self.head = np.full(max(len(compiled.leaf_probabilities), compiled.n_leaves, 1), -1, dtype=np.int64)
        self.link = np.empty(n_rows, dtype=np.int64)
        _index_rows(self.leaves, self.head, self.link)
        # Rows routed again (``reroute``) whose distribution the next ``update`` compares and takes:
        # touched[:counts[0]], each once (``marked``).
        self.touched = np.empty(n_rows, dtype=np.int64)
        self.marked = np.zeros(n_rows, dtype=np.bool_)
        self.counts = np.zeros(1, dtype=np.int64)
        self.moving = np.empty((2, n_rows), dtype=np.int64)  # scratch: the rows of one splice
        # Scratch of sorting rows (all False between uses), one flag per row and padded to whole 8-byte words, which
        # _sort_rows reads at a time.
        self.sort_flags = np.zeros(-(-n_rows // 8) * 8, dtype=np.bool_)
        # Scratch for the usual single changed leaf and single splice, handed to the compiled code instead of
        # arrays made for them at every update (numpy's small arrays cost more than filling these).
        self.one_leaf = np.zeros(1, dtype=np.int64)
        self.one_end = np.zeros(1, dtype=np.int64)
        self.one_top = np.zeros(1, dtype=np.int64)
        self.stack = np.empty((_STACK, 4), dtype=np.int64)  # scratch of _move_rows: subtrees still to split
        # The compiled code of _refresh and _update for these arrays' types, called directly (jit.entry_point: the
        # dispatcher's typing of their ten and twenty-one arrays cost about 1 and 2 us a call), and the tree's arrays
        # it was last found fit for (the rest are this object's, of fixed types, or made by it).
        self._refresh_call: Any = None
        self._refresh_for: np.ndarray | None = None
        self._update_call: Any = None
        self._update_for: tuple = ()

    # The compiled code is this process's: a copy (or a pickle from before it was kept) finds its own.
    def __getstate__(self) -> dict:
        return {**self.__dict__, **_NOT_FOUND}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update({"stack": np.empty((_STACK, 4), dtype=np.int64), **state, **_NOT_FOUND})

    def _room_for_leaves(self, n_leaves: int) -> None:
        """Room in ``head`` for ``n_leaves`` leaves (new leaves hold no rows yet)."""
        head = np.full(max(n_leaves, 2 * len(self.head)), -1, dtype=np.int64)
        head[:len(self.head)] = self.head
        self.head = head

    def update(self, splices: list[tuple[np.ndarray, int]], changed_leaves: set[int]) -> np.ndarray:
        """Bring the routing up to date after ``splices`` and new counts in ``changed_leaves``; the rows whose
        distribution changed since the last update, ascending.

        ``splices`` (dead leaf numbers, node number of the new subtree's root), in the order they
        were made (a later one may replace an earlier one's leaves): the rows in dead leaves are
        routed again from the new subtree's root.  Those rows, the rows of ``changed_leaves`` and
        the rows routed again by ``reroute`` take their leaf's distribution now.
        """
        compiled = self.compiled
        if len(changed_leaves) == 1:  # (most updates)
            changed = self.one_leaf
            changed[0] = next(iter(changed_leaves))
        else:
            changed = np.array(tuple(changed_leaves), dtype=np.int64) if changed_leaves else _NO_NUMBERS
        if not splices:  # (most updates: fewer arrays to hand to the compiled code)
            arguments = (compiled.leaf_probabilities, self.leaves, self.probabilities, self.head, self.link,
                         self.touched, self.marked, self.counts, self.sort_flags, changed)
            if arguments[0] is self._refresh_for:  # (the rest are this object's, of fixed types; changed too)
                return self.touched[:self._refresh_call(*arguments)].copy()
            n_changed = _refresh(*arguments)
            if _plain_probabilities(arguments[0]):
                self._refresh_call, self._refresh_for = entry_point(_refresh, arguments), arguments[0]
            return self.touched[:n_changed].copy()
        if compiled.n_leaves > len(self.head):
            self._room_for_leaves(compiled.n_leaves)
        tree = (compiled.feature, compiled.low, compiled.high, compiled.children, compiled.is_leaf,
                compiled.leaf_number, compiled.leaf_probabilities)
        arguments = (*tree, self.X, self.leaves, self.probabilities, self.head, self.link, self.touched, self.marked,
                     self.counts, self.moving, self.stack, self.sort_flags, *self._spliced(splices), changed)
        found = self._update_for
        if (found and tree[0] is found[0] and tree[1] is found[1] and tree[2] is found[2] and tree[3] is found[3]
                and tree[4] is found[4] and tree[5] is found[5] and tree[6] is found[6]):
            return self.touched[:self._update_call(*arguments)].copy()
        n_changed = _update(*arguments)
        if _plain_tree(tree) and _plain_probabilities(tree[6]):
            self._update_call, self._update_for = entry_point(_update, arguments), tree
        return self.touched[:n_changed].copy()

    def reroute(self, splices: list[tuple[np.ndarray, int]]) -> None:
        """``update``'s routing of the rows in the splices' dead leaves alone, on the tree as it is; their
        distributions are taken (and compared) at the next ``update``."""
        if not splices:
            return
        compiled = self.compiled
        if compiled.n_leaves > len(self.head):
            self._room_for_leaves(compiled.n_leaves)
        _move_rows(compiled.feature, compiled.low, compiled.high, compiled.children, compiled.is_leaf,
                   compiled.leaf_number, self.X, self.leaves, self.head, self.link, self.touched, self.marked,
                   self.counts, self.moving, self.stack, self.sort_flags, *self._spliced(splices))

    def renumber(self, compiled: Any) -> None:
        """Go on in ``compiled``, the tree laid out again (``CompiledTree.rebuilt``): the same leaves under new
        numbers (``compiled.renumbered``: old number -> new, -1 for leaves of replaced subtrees, which are empty)."""
        renumbered = compiled.renumbered
        if len(renumbered) > len(self.head):
            self._room_for_leaves(len(renumbered))
        self.leaves[:] = renumbered[self.leaves]
        live = np.flatnonzero(renumbered >= 0)
        head = np.full(max(len(compiled.leaf_probabilities), compiled.n_leaves, 1), -1, dtype=np.int64)
        head[renumbered[live]] = self.head[live]
        self.head = head
        self.compiled = compiled

    def _spliced(self, splices: list[tuple[np.ndarray, int]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The splices' dead leaves one after the other, where each splice's end, and the new subtrees' roots."""
        if len(splices) == 1:  # the usual case, in the scratch arrays (read by the compiled call right after)
            dead, top = splices[0]
            self.one_end[0], self.one_top[0] = len(dead), top
            return dead, self.one_end, self.one_top
        return _spliced(splices)


# What a copy or a pickle of a KeptRouting finds afresh: the compiled code it calls.
_NOT_FOUND = {"_refresh_call": None, "_refresh_for": None, "_update_call": None, "_update_for": ()}
# The dtypes of a flattened tree's arrays that _update reads (tree_engine.CompiledTree makes them so).
_TREE_DTYPES = (np.int64, np.float64, np.float64, np.int64, np.bool_, np.int64)


def _plain(array: Any, dtype: type, ndim: int) -> bool:
    """Whether ``array`` is of the one numba type the code found for it once is kept for: a numpy array of
    ``dtype`` and ``ndim`` dimensions, C order, writeable and aligned (as ``tree_engine`` makes them)."""
    return (type(array) is np.ndarray and array.dtype == dtype and array.ndim == ndim and array.flags.c_contiguous
            and array.flags.writeable and array.flags.aligned)


def _plain_tree(arrays: tuple) -> bool:
    """Whether a flattened tree's arrays (feature, low, high, children, is_leaf, leaf_number) are ``_plain``, of
    the dtypes ``tree_engine.CompiledTree`` gives them."""
    return all(_plain(array, dtype, 1) for array, dtype in zip(arrays, _TREE_DTYPES))


def _plain_probabilities(array: Any) -> bool:
    """Whether leaf distributions are ``_plain``: float64 (n, k)."""
    return _plain(array, np.float64, 2)


def _spliced(splices: list[tuple[np.ndarray, int]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``KeptRouting._spliced`` for any number of splices, in new arrays."""
    if not splices:
        return _NO_NUMBERS, _NO_NUMBERS, _NO_NUMBERS
    dead = np.concatenate([dead_leaves for dead_leaves, _ in splices])
    ends = np.cumsum([len(dead_leaves) for dead_leaves, _ in splices], dtype=np.int64)
    tops = np.array([top for _, top in splices], dtype=np.int64)
    return dead, ends, tops


@njit
def _index_rows(leaves, head, link):  # pragma: no cover
    """Put every row in its leaf's list (``head`` all -1 before)."""
    for row in range(leaves.shape[0] - 1, -1, -1):  # from the last: each list ascending
        leaf = leaves[row]
        link[row] = head[leaf]
        head[leaf] = row


@njit
def _touch(row, touched, marked, counts):  # pragma: no cover
    if not marked[row]:
        marked[row] = True
        touched[counts[0]] = row
        counts[0] += 1


@njit
def _move_rows(feature, low, high, children, is_leaf, leaf_number, X, leaves, head, link, touched, marked, counts,
               moving, stack, scratch, dead, ends, tops):  # pragma: no cover
    """Route the rows in the splices' dead leaves (``dead[ends[j-1]:ends[j]]``) again from the new subtrees'
    roots ``tops``, in order, moving them to their new leaves' lists, and mark them touched.

    A splice's rows are split by each test of the new subtree in turn, all rows of a node at a time
    (``moving``: two rows of scratch, one row number per input each), rather than walked down
    one by one: the tests of one node do not wait on each other.  (``stack``: room for (node, begin, end, which
    row of moving) of ``_STACK`` subtrees still to split.)
    """
    begin = 0
    for j in range(tops.shape[0]):
        n_moving = 0
        for i in range(begin, ends[j]):
            leaf = dead[i]
            row = head[leaf]
            head[leaf] = -1
            while row >= 0:
                moving[0, n_moving] = row
                n_moving += 1
                row = link[row]
        begin = ends[j]
        _sort_rows(moving[0], n_moving, scratch)  # inputs read in order, front to back (or back to front)
        stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3] = tops[j], 0, n_moving, 0
        depth = 1
        while depth > 0:
            depth -= 1
            node, b, e, side = stack[depth, 0], stack[depth, 1], stack[depth, 2], stack[depth, 3]
            while b < e and not is_leaf[node] and depth < _STACK:
                f, above, below = feature[node], low[node], high[node]
                source, target = moving[side], moving[1 - side]
                true_end, false_begin = b, e  # rows passing the test go to the front, the others to the back
                for t in range(b, e):
                    row = source[t]
                    x = X[row, f]
                    passes = (x >= above) != (x > below)
                    target[true_end] = row  # both places written, one kept: no branch to mispredict
                    target[false_begin - 1] = row
                    true_end += passes
                    false_begin -= 1 - passes
                side = 1 - side
                stack[depth, 0], stack[depth, 1], stack[depth, 2], stack[depth, 3] = (
                    children[2 * node], true_end, e, side)
                depth += 1
                node, e = children[2 * node + 1], true_end
            for t in range(b, e):  # at a leaf (or, past the stack's depth, walked down one by one)
                row = moving[side, t]
                below_node = node
                while not is_leaf[below_node]:
                    x = X[row, feature[below_node]]
                    below_node = children[2 * below_node + ((x >= low[below_node]) != (x > high[below_node]))]
                new_leaf = leaf_number[below_node]
                leaves[row] = new_leaf
                link[row] = head[new_leaf]
                head[new_leaf] = row
                _touch(row, touched, marked, counts)


@njit
def _sort_rows(rows, n, scratch):  # pragma: no cover
    """Sort the distinct rows ``rows[:n]`` in place (``scratch``: all False, of one flag per row, left so)."""
    if n <= _SORTED_AT_MOST:  # few: insertion sort
        for a in range(1, n):
            row = rows[a]
            b = a - 1
            while b >= 0 and rows[b] > row:
                rows[b + 1] = rows[b]
                b -= 1
            rows[b + 1] = row
        return
    for t in range(n):  # many: flag them, read the flags off in order
        scratch[rows[t]] = True
    t = 0
    if scratch.shape[0] % 8 == 0:  # (as KeptRouting pads it) eight flags at a time: most words are all False
        words = scratch.view(np.uint64)
        for w in range(words.shape[0]):
            if words[w] != 0:
                for row in range(8 * w, 8 * w + 8):
                    if scratch[row]:
                        rows[t] = row
                        t += 1
                words[w] = 0
                if t == n:  # (the rest is all False)
                    return
        return
    for row in range(scratch.shape[0]):
        if scratch[row]:
            scratch[row] = False
            rows[t] = row
            t += 1


# _update and _refresh allocate nothing, and are compiled without reference counting (leaf_njit): they take some
# twenty and ten arrays, and the count numba takes on each cost about 40 ns an array at every call.
@leaf_njit
def _update(feature, low, high, children, is_leaf, leaf_number, leaf_probabilities, X, leaves, probabilities, head,
            link, touched, marked, counts, moving, stack, scratch, dead, ends, tops,
            changed_leaves):  # pragma: no cover
    """``KeptRouting.update`` compiled: move the rows of dead leaves, then ``_refresh``."""
    _move_rows(feature, low, high, children, is_leaf, leaf_number, X, leaves, head, link, touched, marked, counts,
               moving, stack, scratch, dead, ends, tops)
    return _refresh(leaf_probabilities, leaves, probabilities, head, link, touched, marked, counts, scratch,
                    changed_leaves)


@leaf_njit
def _refresh(leaf_probabilities, leaves, probabilities, head, link, touched, marked, counts, scratch,
             changed_leaves):  # pragma: no cover
    """Mark the rows of ``changed_leaves``; every marked row takes its leaf's distribution (marks cleared).
    Returns the number of rows whose distribution differs from the one they had; those rows, ascending, are then
    ``touched[:number]`` (each written at or before the place it was read from)."""
    for i in range(changed_leaves.shape[0]):
        row = head[changed_leaves[i]]
        while row >= 0:
            _touch(row, touched, marked, counts)
            row = link[row]
    n_touched = counts[0]
    counts[0] = 0
    _sort_rows(touched, n_touched, scratch)
    n_changed = 0
    for t in range(n_touched):
        row = touched[t]
        marked[row] = False
        leaf = leaves[row]
        differs = False
        for k in range(probabilities.shape[1]):
            value = leaf_probabilities[leaf, k]
            if probabilities[row, k] != value:
                differs = True
            probabilities[row, k] = value
        touched[n_changed] = row
        n_changed += differs
    return n_changed
