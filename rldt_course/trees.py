"""C4.5 decision trees as RL-DT uses them to learn its model (paper, section IV).

RL-DT learns one tree per state feature, predicting that feature's *relative change*, and one
tree predicting the reward.  The input of every tree is the paper's vector ``<a, s_1, ..., s_n>``
and each leaf holds the counts of the outcomes of the experiences that reached it, so a tree
predicts a probability distribution: ``P(x_i^r | s, a)`` is a count in the matching leaf
divided by the leaf's total (section IV, above eq. 3).

The tree is Quinlan's C4.5 [10] as the paper describes it:

* every split is binary and is chosen for the highest **information gain**: the entropy of
  the node's outcomes minus the experience-weighted entropy of the two branches (in bits);
* every input is treated **both as numeric and as categorical**, so a node may test
  ``x > v`` (``v`` ranging over the values seen at the node except the largest) or ``x = v``
  (``v`` over the values seen at the node);
* a node is split while it is impure and its best split gains more than ``min_gain``; there is
  no pruning, so a branch may hold a single experience (a prediction specific to one state,
  as in Fig. 2).

Ties between splits of equal gain are broken deterministically: the lowest input index first,
then a categorical test before a numeric one, then the smallest value.  (So in RL-DT, where the
action is input 0, a tie between the action and a state feature goes to the action.)
``information_gain`` below is the gain as a formula; the tree computes the same number in exact
fixed-point arithmetic (``tree_engine``), which makes the tree a pure function of the *multiset*
of experiences: the order they arrived in does not matter.

The tree is **incremental** (RL-DT adds one experience per step): every node remembers the
experiences that reached it and, per input, a table ``value -> outcome counts``.  ``add``
walks the new experience down the tree and updates those tables; at each node on the way it
either proves from a bound that the node's test is still the best one (most nodes, see
``tree_engine.add_along_path``) or searches all tests again from the tables.  Only
where the best test changed is the subtree regrown from the node's experiences (``_grow``),
keeping the parts of the old one whose experiences did not change: they would grow the same.
The result is exactly the tree ``C45Tree.from_data`` builds from scratch.

While it learns, the tree is kept flattened into arrays (``tree_engine.CompiledTree``); the
``Split`` and ``Leaf`` nodes below are made from them when someone reads the tree (``root_``,
drawing it), so adding an experience builds no Python objects.

This module is the algorithm (``_grow_in_python`` grows a subtree as stated above).  The
bookkeeping behind it (the experience buffers, the count tables, the bound) and the compiled
parts (the split search, the same growth compiled, walking and routing on the flattened tree)
are in ``rldt_course.tree_engine``; showing a tree as text or a drawing is in
``rldt_course.tree_drawing``.

Example
-------
>>> tree = C45Tree()
>>> for x, y in [((0, 1), -1), ((0, 2), -1), ((1, 1), 0), ((1, 2), 0)]:
...     _ = tree.add(x, y)
>>> print(tree.to_text(feature_names=["action", "x"]))
action = 0  (gain 1.000 bits, n=4)
    yes: -1  (n=2)
    no: 0  (n=2)
>>> tree.predict((0, 5))
{-1: 1.0}
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from numbers import Real
from typing import Any, Literal

import numpy as np

from rldt_course.kept_routing import KeptRouting
from rldt_course.tree_engine import (
    CATEGORICAL as _CATEGORICAL,
    LEAF_CHANGED,
    LEAF_SAME,
    NUMERIC as _NUMERIC,
    REGROW,
    STAYS_A_LEAF,
    CompiledTree,
    TreeStatistics,
    as_input_matrix,
    as_input_vector,
    mean_outcomes,
    plain_input,
)

__all__ = ["C45Tree", "Split", "Leaf", "information_gain"]

def entropy(counts: Sequence[int]) -> float:
    """Entropy in bits of outcome counts: -sum_k p_k log2 p_k with p_k = c_k / N."""
    total = sum(counts)
    return -sum(c / total * math.log2(c / total) for c in counts if c > 0)


def information_gain(true_counts: Sequence[int], false_counts: Sequence[int]) -> float:
    """C4.5's information gain of a binary test, in bits.

    The entropy of the node's outcomes minus the entropy of its two branches, each weighted by
    its share of the node's experiences.  ``true_counts[k]`` / ``false_counts[k]``: how many
    experiences with outcome k pass / fail the test.
    """
    node = [t + f for t, f in zip(true_counts, false_counts)]
    n, n_true, n_false = sum(node), sum(true_counts), sum(false_counts)
    return entropy(node) - n_true / n * entropy(true_counts) - n_false / n * entropy(false_counts)


# --------------------------------------------------------------------------------------------
# The nodes of the tree
# --------------------------------------------------------------------------------------------
@dataclass
class Leaf:
    """A leaf of the tree: the counts of the outcomes of the experiences that reached it.

    Parameters
    ----------
    counts : dict
        ``outcome -> number of experiences`` with that outcome, in sorted outcome order.
    """

    counts: dict[Hashable, int]
    # What the tree knows of the leaf besides its counts: indices of the experiences in this leaf,
    # and whether they all have the same input (then no test can split them).
    _indices: list[int] = field(default_factory=list, init=False, repr=False, compare=False)
    _one_input: bool = field(default=False, init=False, repr=False, compare=False)
    _node: int = field(default=-1, init=False, repr=False, compare=False)  # its number in the flattened tree

    @property
    def n_experiences(self) -> int:
        """Number of experiences that reached this leaf."""
        return sum(self.counts.values())

    def distribution(self) -> dict[Hashable, float]:
        """The leaf's prediction ``P(outcome) = count / total`` (section IV)."""
        total = self.n_experiences
        return {outcome: count / total for outcome, count in self.counts.items()}


_NO_EXPERIENCES = np.zeros(0, dtype=np.int64)  # shared: a node's `_grown` is replaced, never changed in place


@dataclass
class Split:
    """An internal node of the tree: a binary test on one input.

    An input ``x`` goes to ``true_branch`` when ``x[feature] > value`` (``kind="numeric"``) or
    ``x[feature] == value`` (``kind="categorical"``), and to ``false_branch`` otherwise.

    Parameters
    ----------
    feature : int
        Index of the tested input in ``<a, s_1, ..., s_n>``.
    kind : {"numeric", "categorical"}
        ``x > value`` or ``x = value``.
    value : float
        The threshold or the tested value.
    gain : float
        Information gain of this split on the node's experiences, in bits.
    true_branch, false_branch : Split or Leaf
        Where inputs that pass / fail the test go.
    """

    feature: int
    kind: Literal["numeric", "categorical"]
    value: float
    gain: float
    true_branch: Split | Leaf
    false_branch: Split | Leaf
    # What the tree knows of the node besides its test: the node's experiences, those it was grown
    # with (in any order) and those added since (all later), and its row in the tree's table of
    # count tables (see tree_engine.TreeStatistics).
    _grown: np.ndarray = field(default_factory=lambda: _NO_EXPERIENCES, init=False, repr=False, compare=False)
    _added: list[int] = field(default_factory=list, init=False, repr=False, compare=False)
    _slot: int = field(default=-1, init=False, repr=False, compare=False)
    _node: int = field(default=-1, init=False, repr=False, compare=False)  # its number in the flattened tree

    @property
    def n_experiences(self) -> int:
        """Number of experiences that reached this node."""
        return len(self._grown) + len(self._added)

    @property
    def _indices(self) -> list[int]:
        """The node's experiences in arrival order (ascending indices)."""
        return self._index_array().tolist()

    @_indices.setter
    def _indices(self, indices: Sequence[int]) -> None:
        self._grown = np.asarray(indices, dtype=np.int64)
        self._added = []

    def _index_array(self) -> np.ndarray:
        """``_indices`` as an array (sorting the grown ones only when asked: most nodes never are)."""
        return np.concatenate([np.sort(self._grown), np.asarray(self._added, dtype=np.int64)])

    def passes(self, x: Sequence[float]) -> bool:
        """True when input ``x`` goes to ``true_branch``."""
        if self.kind == _NUMERIC:
            return x[self.feature] > self.value
        return x[self.feature] == self.value

    def describe(
        self,
        feature_names: Sequence[str] | None = None,
        value_names: Mapping[int, Any] | None = None,
    ) -> str:
        """The test as text, e.g. ``"action = LEFT"`` or ``"x > 3"``.

        Parameters
        ----------
        feature_names : sequence of str, optional
            Names of the inputs; ``x0, x1, ...`` by default.
        value_names : mapping, optional
            ``feature index -> labels of its values`` (a sequence indexed by value, or a
            mapping value -> label), used for categorical tests, e.g. ``{0: ["LEFT", ...]}``.
        """
        from rldt_course.tree_drawing import feature_name, format_number, value_label

        name = feature_name(self.feature, feature_names)
        if self.kind == _NUMERIC:
            return f"{name} > {format_number(self.value)}"
        return f"{name} = {value_label(self.feature, self.value, value_names)}"


Node = Split | Leaf


class C45Tree:
    """Quinlan's C4.5 decision tree, grown incrementally: one of RL-DT's model trees (section IV).

    Parameters
    ----------
    min_gain : float, default 1e-12
        A node is split only when its best split gains more than this (in bits).  Gains too
        small to tell apart from the rounding of the fixed-point arithmetic (about 6e-8 / n bits
        at a node of n experiences) never count as positive.

    Attributes
    ----------
    root_ : Split or Leaf or None
        The tree; None before the first experience.  Its nodes show the tree as it was when
        read: read ``root_`` again after adding experiences.
    n_experiences_ : int
        Number of experiences added.
    n_features_in_ : int or None
        Length of the input vectors, fixed by the first experience.
    outcomes_ : list
        Every outcome seen so far, sorted.
    n_leaves_, depth_ : int
        Size of the tree (``depth_`` counts the splits on the longest path; 0 for a single leaf).

    Notes
    -----
    The experiences and the count tables of the split nodes live in a
    ``tree_engine.TreeStatistics``, the tree itself in a flattened ``tree_engine.CompiledTree``
    (the nodes of ``root_`` are made from it when read); the split search, the updates along a
    path and the routing of many inputs are compiled there.
    """

    def __init__(self, min_gain: float = 1e-12) -> None:
        self.min_gain = min_gain
        self._statistics = TreeStatistics(min_gain)
        # The tree itself, flattened (None before any experience): nodes are made from it when read (root_).
        self._compiled: CompiledTree | None = None
        self._routed: KeptRouting | None = None  # what _predict_all keeps between calls
        self._changed_leaves: set[int] = set()  # leaves of the compiled tree updated since
        self._splices: list[tuple[np.ndarray, int]] = []  # subtrees of the compiled tree replaced since

    @property
    def root_(self) -> Node | None:
        """The tree's root node (None before any experience), made from the flattened tree when read.

        Read it again after adding experiences: the nodes are the tree as it was when they were read.
        """
        if self._compiled is None:
            return None
        return self._compiled.objects[self._compiled.root]

    @property
    def n_experiences_(self) -> int:
        return self._statistics.n_experiences

    @property
    def n_features_in_(self) -> int | None:
        return self._statistics.n_features

    @property
    def outcomes_(self) -> list[Hashable]:
        return self._statistics.outcomes

    def __repr__(self) -> str:
        return f"C45Tree(min_gain={self.min_gain!r})"

    def __str__(self) -> str:
        return self.to_text()

    # ---------------------------------------------------------------- building the tree
    @classmethod
    def from_data(cls, X: Any, Y: Sequence[Hashable], **kwargs: Any) -> C45Tree:
        """Build a tree from scratch on all experiences at once.

        Parameters
        ----------
        X : array-like of shape (n, d)
            Inputs ``<a, s_1, ..., s_n>``.
        Y : sequence of length n
            Outcomes (hashable: an int change, a float reward, a bool).
        **kwargs
            Constructor arguments (``min_gain``).

        Returns
        -------
        C45Tree
            The same tree as adding the experiences one by one, in any order.
        """
        tree = cls(**kwargs)
        tree._statistics.store_many(X, Y)
        if tree.n_experiences_:
            tree._compiled = tree._flattened_growth(np.arange(tree.n_experiences_))
        return tree

    def add(self, x: Sequence[float], y: Hashable) -> bool:
        """Add one experience and update the tree (RL-DT's UPDATE-MODEL for one tree).

        Parameters
        ----------
        x : sequence of numbers
            The input ``<a, s_1, ..., s_n>``.
        y : hashable
            Its outcome (a relative change, a reward, a termination flag).

        Returns
        -------
        bool
            True when the prediction for some input may have changed: the tree's structure
            changed, or the distribution of the leaf that got the experience changed.  False
            when a leaf that always saw outcome ``y`` sees ``y`` again (nothing to re-plan).
        """
        statistics = self._statistics
        index = statistics.store(x, y)
        compiled = self._compiled
        if compiled is None:  # the first experience: a leaf
            self._compiled = self._flattened_growth(np.array([index]))
            return True
        if len(compiled.outcomes) != len(statistics.outcome_list):  # a new outcome: a column for it
            compiled = self._with_every_outcome(compiled)
        compiled.forget_objects()  # nodes read before this add show the tree as it was

        # Walk the experience down to its leaf and count it at every split on the way.  Where a
        # bound proves that a split's test still gains the most (tree_engine.add_along_path), keep
        # it; elsewhere search all tests again.  All compiled, on the flattened tree
        # (tree_engine.add_experience), which says what the walk found:
        return self._updated(*statistics.add_experience(compiled, index))

    def _updated(self, found: int, node: int, parent: int, went_true: bool, leaf: int) -> bool:
        """The rest of ``add`` once the walk found ``found`` (``tree_engine.add_experience``): grow where the tree
        changed; whether a prediction may have changed.  (``tree_group`` does the walk for several trees at once.)"""
        if found == REGROW:  # the best test at a split changed: regrow its subtree from its experiences
            self._regrow(node, parent, went_true)
            return True
        if found == LEAF_SAME:
            return False  # a pure leaf saw its outcome again: same prediction, no split possible
        self._changed_leaves.add(leaf)
        if found == LEAF_CHANGED:  # a new distribution, of several inputs: maybe it splits now
            self._regrow(node, parent, went_true)
        return True  # (LEAF_ONE_INPUT: one state-action, several outcomes: a new distribution, no split)

    def add_many(self, X: Any, Y: Sequence[Hashable]) -> bool:
        """Add experiences one by one (from scratch in one go when the tree is empty).

        Returns
        -------
        bool
            True when any of the additions may have changed a prediction (see ``add``).
        """
        if self._compiled is None:
            self._statistics.store_many(X, Y)
            if self.n_experiences_:
                self._compiled = self._flattened_growth(np.arange(self.n_experiences_))
                return True
            return False
        X_checked, Y_list = self._statistics.check_many(X, Y)
        changed = False
        for x, y in zip(X_checked, Y_list):
            changed |= self.add(x, y)
        return changed

    def _grow(self, indices: np.ndarray) -> Node:
        """Grow the C4.5 subtree of a set of experiences from scratch (compiled), as nodes.

        ``tree_engine.TreeStatistics.grow`` runs ``_grow_in_python`` below compiled, node for
        node the same tests, gains and experiences; its arrays are flattened and made nodes.
        ``indices`` are ascending (arrival order), as every node's ``_indices`` are.
        """
        flattened = self._flattened_growth(indices)
        return flattened.objects[flattened.root]

    def _flattened_growth(self, indices: np.ndarray) -> CompiledTree:
        """The subtree ``_grow`` grows, flattened (its splits' count tables kept in their slots)."""
        statistics = self._statistics
        grown = statistics.grow(indices)
        return CompiledTree.grown(grown, statistics.keep_grown_tables(grown), statistics.outcomes,
                                  statistics.outcome_list, statistics.n_experiences, (Split, Leaf))

    def _grow_in_python(self, indices: np.ndarray) -> Node:
        """Grow the C4.5 subtree of a set of experiences from scratch, level by level: the algorithm.

        A pure node (one outcome) is a leaf; any other node is split by its best test, unless
        no test gains more than ``min_gain``.  The nodes of a level are searched together (one
        batch for the compiled search).  ``_grow`` is this, compiled.
        """
        statistics = self._statistics
        n_rows, n_outcomes = len(statistics.row_feature), len(statistics.outcome_list)
        batch = max(1, min(256, 4_000_000 // max(1, n_rows * n_outcomes)))
        holder: list[Node] = []

        def attach(node: Node, parent: Split | None, branch: str) -> None:
            if parent is None:
                holder.append(node)
            else:
                setattr(parent, branch, node)

        # Each pending node: (its experiences, parent split or None, branch attribute name).
        pending: list[tuple[np.ndarray, Split | None, str]] = [(indices, None, "")]
        while pending:
            work: list[tuple[np.ndarray, Split | None, str]] = []
            while pending and len(work) < batch:
                group, parent, branch = pending.pop()
                outcomes = statistics.outcome_column[group]
                if (outcomes == outcomes[0]).all():  # pure: a leaf
                    leaf = Leaf({statistics.outcome_list[int(outcomes[0])]: len(group)})
                    leaf._indices = group.tolist()
                    leaf._one_input = statistics.one_input(group)
                    attach(leaf, parent, branch)
                else:
                    work.append((group, parent, branch))
            if not work:
                continue
            groups = [group for group, _, _ in work]
            tables = statistics.count_tables(groups)
            sizes = np.array([len(g) for g in groups], dtype=np.int64)
            choices, totals = statistics.best_splits(tables, np.arange(len(groups)), sizes)
            for (group, parent, branch), table, choice, counts in zip(work, tables, choices, totals):
                if choice is None:  # no test gains enough: a leaf
                    attach(self._make_leaf(group.tolist(), counts), parent, branch)
                    continue
                node = Split(choice.feature, choice.kind, choice.value, choice.gain, None, None)  # type: ignore[arg-type]
                node._indices = group.tolist()
                node._slot = statistics.keep_tables(table, choice)
                column = statistics.inputs[group, choice.feature]
                passes = column > choice.value if choice.kind == _NUMERIC else column == choice.value
                pending.append((group[passes], node, "true_branch"))
                pending.append((group[~passes], node, "false_branch"))
                attach(node, parent, branch)
        return holder[0]

    def _make_leaf(self, indices: list[int], counts: np.ndarray | None = None) -> Leaf:
        """A leaf of these experiences (``counts``: their outcome counts per table column)."""
        leaf = Leaf(self._statistics.outcome_counts(indices, counts))
        leaf._indices = indices
        leaf._one_input = self._statistics.one_input(np.asarray(indices))
        return leaf

    def _regrow(self, node: int, parent: int, went_true: bool) -> None:
        """Grow the subtree of node ``node`` of the flattened tree again from its experiences and put it in
        its place (under ``parent``, -1: the root); a leaf that grows into a leaf stays as it is."""
        compiled, statistics = self._compiled, self._statistics
        # The parts of the old subtree whose experiences did not change are kept as they are (the same
        # experiences grow the same subtree); on the path of the experience just added, only what the add proved.
        splice = statistics.regrow(compiled, node, parent, went_true, added=statistics.n_experiences - 1)
        if splice is not None:
            self._after_regrowth(compiled, splice)

    def _regrown(self, found: int, leaf: int, status: int, new_top: int, dead_leaves: np.ndarray,
                 mostly_unreachable: bool | None = None) -> bool:
        """``_updated`` for a tree whose regrowth ``tree_group``'s compiled call made itself (``status``, ``new_top``
        and the old subtree's leaf numbers as ``TreeStatistics.regrow`` has them, its counts moved; and
        ``mostly_unreachable``, as ``CompiledTree.mostly_unreachable`` then reads, if it read it)."""
        if found == LEAF_CHANGED:
            self._changed_leaves.add(leaf)
        if status != STAYS_A_LEAF:
            self._after_regrowth(self._compiled, (dead_leaves, new_top), mostly_unreachable)
        return True

    def _after_regrowth(self, compiled: CompiledTree, splice: tuple[np.ndarray, int],
                        mostly_unreachable: bool | None = None) -> None:
        """A subtree of ``compiled`` was regrown (``splice``: the old one's leaf numbers, the new one's root;
        ``mostly_unreachable``: ``compiled.mostly_unreachable`` if the caller read it)."""
        if self._routed is not None and self._routed.compiled is compiled:  # rows to route again
            self._splices.append(splice)
        if mostly_unreachable is None:
            mostly_unreachable = compiled.mostly_unreachable
        if mostly_unreachable:  # flatten again, leaving the replaced subtrees out
            self._with_every_outcome(compiled, rebuild=True)

    # ---------------------------------------------------------------- predictions
    def predict(self, x: Sequence[float]) -> dict[Hashable, float]:
        """The outcome distribution in the leaf matching ``x``: count / total (section IV).

        Raises
        ------
        ValueError
            Before any experience was added, or when ``x`` is malformed.
        """
        x = self._check_input(x)
        compiled = self._compile()
        return compiled.leaf_distribution(compiled.route_one(x))

    def predict_mean(self, x: Sequence[float]) -> float:
        """The average outcome in the leaf matching ``x`` (the reward tree's R(s, a)).

        Raises
        ------
        TypeError
            When the outcomes are not numbers.
        """
        self._require_numeric_outcomes()
        distribution = self.predict(x)
        return float(sum(p * float(outcome) for outcome, p in distribution.items()))

    def predict_many(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        """Leaf distributions for many inputs at once (vectorized).

        Parameters
        ----------
        X : array-like of shape (n, d)

        Returns
        -------
        outcomes : ndarray of shape (k,)
            Every outcome seen, sorted (``outcomes_``).
        probabilities : ndarray of shape (n, k)
            ``probabilities[i, j]`` is P(outcomes[j]) in the leaf matching ``X[i]``.
        """
        X = self._check_inputs(X)
        compiled = self._compile()
        leaf_of_row = compiled.route(X)
        return compiled.outcomes.copy(), compiled.leaf_probabilities[leaf_of_row]

    def _predict_all(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``predict_many`` for a model that asks about the same inputs again and again (RL-DT's every state-action).

        ``X`` is trusted: a C-contiguous float64 array that is never modified (it is not checked).
        The routing of the rows is kept between calls (``kept_routing.KeptRouting``): only the
        rows that reached a regrown subtree are routed again, and only the rows in leaves whose
        counts changed are updated.  Returns ``(outcomes, probabilities, changed)``: ``outcomes``
        and ``probabilities`` are the tree's own arrays (to be read; ``probabilities`` is updated
        in place by the next call); ``changed`` are the rows whose distribution differs from the
        previous call's, ascending (None: the first call for ``X``, or the tree was flattened
        again with a new outcome).  While ``changed`` is not None the outcomes are those of the
        previous call.
        """
        compiled = self._compiled
        if len(compiled.outcomes) != len(self._statistics.outcome_list):  # a new outcome: a column for it
            compiled = self._compile()
        routed = self._routed
        if routed is None or routed.X is not X or routed.compiled is not compiled:
            self._routed = KeptRouting(X, compiled)
            self._changed_leaves, self._splices = set(), []
            return compiled.outcomes, self._routed.probabilities, None
        changed = routed.update(self._splices, self._changed_leaves)
        self._changed_leaves, self._splices = set(), []
        return compiled.outcomes, routed.probabilities, changed

    def predict_mean_many(self, X: Any) -> np.ndarray:
        """Average outcome of the matching leaf for each row of ``X``, shape (n,)."""
        self._require_numeric_outcomes()
        outcomes, probabilities = self.predict_many(X)
        return mean_outcomes(np.ascontiguousarray(probabilities, dtype=np.float64), outcomes.astype(np.float64))

    # ---------------------------------------------------------------- size of the tree
    @property
    def n_leaves_(self) -> int:
        """Number of leaves (0 before any experience)."""
        return sum(1 for node, _ in self._walk() if isinstance(node, Leaf))

    @property
    def depth_(self) -> int:
        """Number of splits on the longest root-to-leaf path (0 for a single leaf)."""
        return max((depth for _, depth in self._walk()), default=0)

    def _walk(self):
        """Every node with its depth, in pre-order (true branch first), without recursion."""
        return iter(()) if self.root_ is None else _walk_from(self.root_)

    # ---------------------------------------------------------------- showing the tree
    def to_text(
        self,
        feature_names: Sequence[str] | None = None,
        outcome_format: str | Callable[[Hashable], str] | None = None,
        value_names: Mapping[int, Any] | None = None,
    ) -> str:
        """The tree as indented text, one node per line, the true branch first (``tree_drawing.tree_text``).

        Parameters
        ----------
        feature_names : sequence of str, optional
            Names of the inputs (``x0, x1, ...`` by default).
        outcome_format : str or callable, optional
            How to print an outcome: a format string such as ``"{:+d}"`` or a function.
        value_names : mapping, optional
            Labels of categorical values per input, e.g. ``{0: ["LEFT", "UP", "RIGHT", "DOWN"]}``.

        Returns
        -------
        str
            E.g. ``"action = 0  (gain 1.000 bits, n=4)\\n    yes: -1  (n=2)\\n    no: 0  (n=2)"``.
        """
        from rldt_course.tree_drawing import tree_text

        self._check_names(feature_names)
        return tree_text(self.root_, feature_names, outcome_format, value_names)

    def plot(
        self,
        ax: Any = None,
        feature_names: Sequence[str] | None = None,
        outcome_format: str | Callable[[Hashable], str] | None = None,
        value_names: Mapping[int, Any] | None = None,
    ):
        """Draw the tree as a tree: one box per node, edges labelled yes / no (``tree_drawing.plot_tree``).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw; a new figure sized to the tree by default.
        feature_names, outcome_format, value_names
            As in ``to_text``.

        Returns
        -------
        matplotlib.axes.Axes
        """
        from rldt_course.tree_drawing import plot_tree

        self._check_names(feature_names)
        if self.root_ is None:
            raise ValueError("the tree is empty: add experiences first, then plot it")
        return plot_tree(self.root_, ax, feature_names, outcome_format, value_names)

    # ---------------------------------------------------------------- input checks
    def _check_input(self, x: Any) -> np.ndarray:
        if self._compiled is None:
            raise ValueError("the tree has no experiences yet: add experiences first")
        values = plain_input(x, self.n_features_in_)
        return values if values is not None else as_input_vector(x, self.n_features_in_)

    def _check_inputs(self, X: Any) -> np.ndarray:
        if self._compiled is None:
            raise ValueError("the tree has no experiences yet: add experiences first")
        return as_input_matrix(X, self.n_features_in_)

    def _check_names(self, feature_names: Sequence[str] | None) -> None:
        if feature_names is not None and self.n_features_in_ is not None:
            if len(feature_names) != self.n_features_in_:
                raise ValueError(
                    f"got {len(feature_names)} feature names for {self.n_features_in_} inputs: "
                    "give one name per input"
                )

    def _require_numeric_outcomes(self) -> None:
        for outcome in self.outcomes_:
            if not isinstance(outcome, Real):
                raise TypeError(
                    f"the mean of the outcomes needs numeric outcomes, but {outcome!r} is not a "
                    "number: use predict() for a distribution instead"
                )

    # ---------------------------------------------------------------- the flattened tree
    def _with_every_outcome(self, compiled: CompiledTree, rebuild: bool = False) -> CompiledTree:
        """``compiled``, or when an outcome arrived since it was made (or ``rebuild``), the tree flattened again
        with a column for every outcome."""
        if rebuild or len(compiled.outcomes) != len(self.outcomes_):
            old, compiled = compiled, compiled.rebuilt(self.outcomes_)
            compiled.table_column = np.array([compiled.column[outcome] for outcome in self._statistics.outcome_list],
                                             dtype=np.int64)
            routed = self._routed
            if routed is not None and routed.compiled is old and len(compiled.outcomes) == len(old.outcomes):
                # The same outcomes: the kept routing goes on, in the new leaf numbers (_predict_all).
                routed.reroute(self._splices)
                routed.renumber(compiled)
                renumbered = compiled.renumbered.tolist()
                self._changed_leaves = {renumbered[leaf] for leaf in self._changed_leaves if renumbered[leaf] >= 0}
            self._compiled = compiled
            self._splices = []
        return compiled

    def _compile(self) -> CompiledTree:
        return self._with_every_outcome(self._compiled)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------


def _walk_from(root: Node):
    """Every node under ``root`` with its depth, in pre-order (true branch first), without recursion."""
    stack = [(root, 0)]
    while stack:
        node, depth = stack.pop()
        yield node, depth
        if isinstance(node, Split):
            stack.append((node.false_branch, depth + 1))
            stack.append((node.true_branch, depth + 1))
