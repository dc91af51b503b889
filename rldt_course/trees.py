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
action is input 0, a tie between the action and a state feature goes to the action.)  Gains
are computed in exact fixed-point arithmetic (see ``_xlogx_table``), which makes the tree a
pure function of the *multiset* of experiences: the order they arrived in does not matter.

The tree is **incremental** (RL-DT adds one experience per step): every node remembers the
experiences that reached it and, per input, a table ``value -> outcome counts``.  ``add``
walks the new experience down the tree and updates those tables; at each node on the way it
either proves from a bound that the node's test is still the best one (most nodes, see
``C45Tree._current_gains_and_margins``) or searches all tests again from the tables.  Only
where the best test changed is the subtree regrown from the node's experiences.  The result
is exactly the tree ``C45Tree.from_data`` builds from scratch.

Cost: an ``add`` that changes no test is cheap (about 0.1-0.5 ms on trees of thousands of
experiences); one that changes a test regrows that subtree, which on noisy data whose
splits are near ties (an unpruned tree fitting noise) happens often and costs milliseconds.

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
from typing import Any, Literal, NamedTuple

import numpy as np

from rldt_course.tree_engine import CandidateLayout, CompiledTree, add_along_path, best_splits

__all__ = ["C45Tree", "Split", "Leaf"]

# Entropies are sums of c * log2(c) over counts c.  We keep those terms as integers in units of
# 2**-32 (rounded once, per count, in `_xlogx_table`), so every sum below is exact and does not
# depend on the order of its terms: the same counts always give bit-identical gains, whether a
# node was grown from scratch or updated one experience at a time.
_FIXED_POINT_SCALE = 2**32
# Two gains closer than this (in units of 2**-32 bit * experiences, i.e. about 6e-8 / n bits at a
# node of n experiences) are a tie.  It absorbs the rounding of the fixed-point terms, so splits
# with mathematically equal gains are always ordered by the tie-break rule, never by rounding.
_TIE_TOLERANCE = 256

# Gain of a "split" that leaves one branch empty (far below any real gain, no overflow).
_INVALID = -(2**62)

_NUMERIC = "numeric"
_CATEGORICAL = "categorical"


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
    # Bookkeeping for incremental updates: indices of the experiences in this leaf, and whether
    # they all have the same input (then no test can split them).
    _indices: list[int] = field(default_factory=list, init=False, repr=False, compare=False)
    _one_input: bool = field(default=False, init=False, repr=False, compare=False)

    @property
    def n_experiences(self) -> int:
        """Number of experiences that reached this leaf."""
        return sum(self.counts.values())

    def distribution(self) -> dict[Hashable, float]:
        """The leaf's prediction ``P(outcome) = count / total`` (section IV)."""
        total = self.n_experiences
        return {outcome: count / total for outcome, count in self.counts.items()}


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
    # Bookkeeping for incremental updates: the node's experiences and its row in the tree's
    # table of count tables (see C45Tree._tables).
    _indices: list[int] = field(default_factory=list, init=False, repr=False, compare=False)
    _slot: int = field(default=-1, init=False, repr=False, compare=False)

    @property
    def n_experiences(self) -> int:
        """Number of experiences that reached this node."""
        return len(self._indices)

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
        name = _feature_name(self.feature, feature_names)
        if self.kind == _NUMERIC:
            return f"{name} > {_format_number(self.value)}"
        return f"{name} = {_value_label(self.feature, self.value, value_names)}"


Node = Split | Leaf


class _Choice(NamedTuple):
    """The best split `_best_splits` found for one node."""

    feature: int
    kind: str
    value: float
    gain: float  # bits
    margin: int  # lead over the next best split, in fixed-point n * gain
    true_counts: np.ndarray  # outcome counts of the true branch (table columns)
    false_counts: np.ndarray


# --------------------------------------------------------------------------------------------
# The tree
# --------------------------------------------------------------------------------------------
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
        The tree; None before the first experience.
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
    The tree keeps, for every split node, a table of counts ``[input value, outcome]`` for each
    input, in one array of shape (nodes, distinct input values, outcomes).  That is small for
    RL-DT's discrete inputs; inputs with thousands of distinct values (continuous data) make it
    large and the tree slow.
    """

    def __init__(self, min_gain: float = 1e-12) -> None:
        self.min_gain = min_gain
        self.root_: Node | None = None
        self.n_experiences_ = 0
        self.n_features_in_: int | None = None
        self.outcomes_: list[Hashable] = []
        # The experiences, in arrival order, in growing buffers.
        self._inputs = np.zeros((0, 0))  # (capacity, d) the x vectors
        self._rows = np.zeros((0, 0), dtype=np.int64)  # (capacity, d) row of each x[f] in the tables
        self._outcome_column = np.zeros(0, dtype=np.int64)  # (capacity,) column of each y
        # Distinct values: one row per (input, value) pair, numbered in arrival order.
        self._value_row: list[dict[float, int]] = []
        self._row_feature: list[int] = []
        self._row_value: list[float] = []
        self._outcome_index: dict[Hashable, int] = {}
        self._outcome_list: list[Hashable] = []  # in arrival order (the tables' columns)
        # Count tables of the split nodes: self._tables[node._slot, row, column].
        self._tables = np.zeros((0, 0, 0), dtype=np.int32)
        # Per split node: outcome counts of its true and false branch, and the lead of its test.
        self._branch_counts = np.zeros((0, 2, 0), dtype=np.int64)
        self._margins = np.zeros(0, dtype=np.int64)
        self._free_slots: list[int] = []
        self._next_slot = 0
        self._xlogx = _xlogx_table(2)
        self._layout: CandidateLayout | None = None
        self._sorted_columns: list[tuple[int, Hashable]] | None = None
        self._compiled: CompiledTree | None = None
        self._routed: tuple | None = None  # (inputs, compiled tree, leaf of each input) of predict_all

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
        tree._store_many(X, Y)
        if tree.n_experiences_:
            tree.root_ = tree._grow(np.arange(tree.n_experiences_))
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
        index = self._store(x, y)
        rows = self._rows[index]
        column = int(self._outcome_column[index])
        if self.root_ is None:
            self.root_ = self._make_leaf([index])
            self._compiled = None
            return True

        # Walk the experience down to its leaf, remembering the path.
        x_values = self._inputs[index].tolist()
        path: list[Split] = []
        went_true: list[bool] = []
        node = self.root_
        while isinstance(node, Split):
            path.append(node)
            went_true.append(bool(node.passes(x_values)))
            node = node.true_branch if went_true[-1] else node.false_branch
        leaf = node

        if path:
            for split in path:
                split._indices.append(index)
            slots = np.array([split._slot for split in path], dtype=np.int64)
            sizes = np.array([len(split._indices) for split in path], dtype=np.int64)
            # Count the experience at every node of the path; where the bound proves the node's
            # test still wins, skip the full search (tree_engine.current_gains_and_margins);
            # elsewhere search all splits again.
            gains = np.empty(len(path), dtype=np.int64)
            certain = np.empty(len(path), dtype=np.bool_)
            thresholds = np.maximum(_TIE_TOLERANCE, self.min_gain * sizes * _FIXED_POINT_SCALE)
            add_along_path(self._tables, self._branch_counts, self._margins, slots, sizes,
                           np.array(went_true), rows, column, len(self._outcome_list), self._xlogx,
                           thresholds, gains, certain)
            to_search = np.flatnonzero(~certain)
            searched = {}
            if to_search.size:
                choices, _ = self._best_splits(self._tables, slots[to_search], sizes[to_search])
                searched = dict(zip(to_search.tolist(), choices))
            for depth, split in enumerate(path):
                if depth not in searched:
                    split.gain = int(gains[depth]) / (int(sizes[depth]) * _FIXED_POINT_SCALE)
                    continue
                choice = searched[depth]
                if choice is not None and choice[:3] == (split.feature, split.kind, split.value):
                    split.gain = choice.gain
                    self._margins[split._slot] = choice.margin
                    continue
                # The best test at this node changed: regrow its subtree from its experiences.
                self._replace(path, went_true, depth, self._grow(np.asarray(split._indices)))
                self._release(split)
                return True

        # The experience reached `leaf` and every test above it still stands.
        if leaf._one_input and x_values != self._inputs[leaf._indices[0]].tolist():
            leaf._one_input = False
        leaf._indices.append(index)
        outcome = self._outcome_list[column]
        if outcome in leaf.counts:
            leaf.counts[outcome] += 1
        else:
            leaf.counts[outcome] = 1
            leaf.counts = self._sorted_counts(leaf.counts)
        if len(leaf.counts) == 1:
            return False  # still pure, same outcome: same prediction, no split possible
        self._leaf_changed(leaf)
        if leaf._one_input:
            return True  # one state-action, several outcomes: a new distribution, no split
        regrown = self._grow(np.asarray(leaf._indices))
        if isinstance(regrown, Split):
            self._replace(path, went_true, len(path), regrown)
        return True

    def add_many(self, X: Any, Y: Sequence[Hashable]) -> bool:
        """Add experiences one by one (from scratch in one go when the tree is empty).

        Returns
        -------
        bool
            True when any of the additions may have changed a prediction (see ``add``).
        """
        if self.root_ is None:
            self._store_many(X, Y)
            if self.n_experiences_:
                self.root_ = self._grow(np.arange(self.n_experiences_))
                self._compiled = None
                return True
            return False
        X_checked, Y_list = self._check_many(X, Y)
        changed = False
        for x, y in zip(X_checked, Y_list):
            changed |= self.add(x, y)
        return changed

    # ---------------------------------------------------------------- predictions
    def predict(self, x: Sequence[float]) -> dict[Hashable, float]:
        """The outcome distribution in the leaf matching ``x``: count / total (section IV).

        Raises
        ------
        ValueError
            Before any experience was added, or when ``x`` is malformed.
        """
        leaf = self._leaf_of(self._check_input(x))
        return leaf.distribution()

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

    def predict_all(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``predict_many`` for a model that asks about the same inputs again and again (RL-DT's every state-action).

        ``X`` is trusted: a C-contiguous float64 array that is never modified (it is not checked).
        While the tree's structure did not change since the last call with this ``X``, the
        routing of its rows is reused and only the leaves' distributions are read again.
        """
        compiled = self._compile()
        routed = self._routed
        if routed is None or routed[0] is not X or routed[1] is not compiled:
            self._routed = routed = (X, compiled, compiled.route(X))
        return compiled.outcomes.copy(), compiled.leaf_probabilities[routed[2]]

    def predict_mean_many(self, X: Any) -> np.ndarray:
        """Average outcome of the matching leaf for each row of ``X``, shape (n,)."""
        self._require_numeric_outcomes()
        outcomes, probabilities = self.predict_many(X)
        return probabilities @ outcomes.astype(float)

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
        stack = [] if self.root_ is None else [(self.root_, 0)]
        while stack:
            node, depth = stack.pop()
            yield node, depth
            if isinstance(node, Split):
                stack.append((node.false_branch, depth + 1))
                stack.append((node.true_branch, depth + 1))

    # ---------------------------------------------------------------- showing the tree
    def to_text(
        self,
        feature_names: Sequence[str] | None = None,
        outcome_format: str | Callable[[Hashable], str] | None = None,
        value_names: Mapping[int, Any] | None = None,
    ) -> str:
        """The tree as indented text, one node per line, the true branch first.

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
        self._check_names(feature_names)
        if self.root_ is None:
            return "(empty tree: add experiences first)"
        lines = []
        stack: list[tuple[Node, int, str]] = [(self.root_, 0, "")]
        while stack:
            node, depth, label = stack.pop()
            indent = "    " * depth
            if isinstance(node, Split):
                test = node.describe(feature_names, value_names)
                lines.append(
                    f"{indent}{label}{test}  (gain {node.gain:.3f} bits, n={node.n_experiences})"
                )
                stack.append((node.false_branch, depth + 1, "no: "))
                stack.append((node.true_branch, depth + 1, "yes: "))
            else:
                lines.append(f"{indent}{label}{_leaf_text(node, outcome_format, one_line=True)}")
        return "\n".join(lines)

    def plot(
        self,
        ax: Any = None,
        feature_names: Sequence[str] | None = None,
        outcome_format: str | Callable[[Hashable], str] | None = None,
        value_names: Mapping[int, Any] | None = None,
    ):
        """Draw the tree as a tree: one box per node, edges labelled yes / no.

        Split boxes show the test, leaf boxes the outcome distribution and the number of
        experiences.  Every node is one text artist with a box; edge labels have no box.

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
        import matplotlib.pyplot as plt

        self._check_names(feature_names)
        if self.root_ is None:
            raise ValueError("the tree is empty: add experiences first, then plot it")
        positions, n_leaves, depth = _tree_layout(self.root_)
        if ax is None:
            width = min(max(6.0, 1.25 * n_leaves), 60.0)
            height = max(3.0, 1.35 * (depth + 1))
            _, ax = plt.subplots(figsize=(width, height))
        fontsize = 9 if n_leaves <= 40 else 7
        # Levels 1 unit apart, leaves 1 unit apart; edges first, under the boxes.
        for key, (x, y) in positions.items():
            node = key.node
            if isinstance(node, Split):
                for branch, label in ((node.true_branch, "yes"), (node.false_branch, "no")):
                    bx, by = positions[_Key(branch)]
                    ax.plot([x, bx], [y, by], color="0.45", linewidth=1.0, zorder=1)
                    ax.text(
                        x + 0.55 * (bx - x), y + 0.55 * (by - y), label,
                        ha="center", va="center", fontsize=fontsize - 1, color="0.25",
                        backgroundcolor="white", zorder=2,
                    )  # fmt: skip
        for key, (x, y) in positions.items():
            node = key.node
            if isinstance(node, Split):
                text = node.describe(feature_names, value_names)
                style = dict(boxstyle="round,pad=0.35", facecolor="#dbe9f6", edgecolor="#4a78a8")
            else:
                text = _leaf_text(node, outcome_format, one_line=False)
                pure = len(node.counts) == 1
                style = dict(
                    boxstyle="round,pad=0.35",
                    facecolor="#e3f1dc" if pure else "#fbf0d0",
                    edgecolor="#5c8a4a" if pure else "#b08a2e",
                )
            ax.text(
                x, y, text, ha="center", va="center", fontsize=fontsize,
                bbox=style, zorder=3, linespacing=1.15,
            )  # fmt: skip
        ax.set_xlim(-0.7, n_leaves - 0.3)
        ax.set_ylim(-depth - 0.75, 0.55)
        ax.set_axis_off()
        return ax

    # ---------------------------------------------------------------- input checks
    def _check_input(self, x: Any) -> np.ndarray:
        if self.root_ is None:
            raise ValueError("the tree has no experiences yet: add experiences first")
        values = _plain_input(x, self.n_features_in_)
        return values if values is not None else _as_input_vector(x, self.n_features_in_)

    def _check_inputs(self, X: Any) -> np.ndarray:
        if self.root_ is None:
            raise ValueError("the tree has no experiences yet: add experiences first")
        return _as_input_matrix(X, self.n_features_in_)

    def _check_many(self, X: Any, Y: Sequence[Hashable]) -> tuple[np.ndarray, list[Hashable]]:
        X_checked = _as_input_matrix(X, self.n_features_in_)
        Y_list = list(Y) if not isinstance(Y, np.ndarray) else Y.tolist()
        if len(Y_list) != len(X_checked):
            raise ValueError(
                f"X has {len(X_checked)} rows but Y has {len(Y_list)} outcomes: "
                "give one outcome per input"
            )
        return X_checked, [_check_outcome(y) for y in Y_list]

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

    # ---------------------------------------------------------------- storing experiences
    def _store(self, x: Any, y: Hashable) -> int:
        """Check and append one experience; return its index."""
        values = _plain_input(x, self.n_features_in_)
        if values is None:  # not a plain tuple of numbers: the careful check, with its error messages
            values = _as_input_vector(x, self.n_features_in_).tolist()
        y = _check_outcome(y)
        if self.n_features_in_ is None:
            return self._append(np.array([values], dtype=float), [y])
        return self._append_one(values, y)

    def _append_one(self, values: list[float], y: Hashable) -> int:
        """`_append` for one checked experience, without numpy's per-call overhead (the hot path)."""
        index = self.n_experiences_
        if index == len(self._inputs):
            capacity = 2 * len(self._inputs)
            self._inputs = _grown(self._inputs, capacity)
            self._rows = _grown(self._rows, capacity)
            self._outcome_column = _grown(self._outcome_column, capacity)
        self._inputs[index] = values
        rows = []
        for f, value in enumerate(values):
            value_row = self._value_row[f]
            row = value_row.get(value)
            if row is None:
                row = value_row[value] = len(self._row_feature)
                self._row_feature.append(f)
                self._row_value.append(value)
                self._layout = None
            rows.append(row)
        self._rows[index] = rows
        column = self._outcome_index.get(y)
        if column is None:
            column = self._outcome_index[y] = len(self._outcome_list)
            self._outcome_list.append(y)
            self.outcomes_ = sorted(self._outcome_list, key=_outcome_sort_key)
            self._sorted_columns = None
        self._outcome_column[index] = column
        self.n_experiences_ = index + 1
        if index + 1 >= len(self._xlogx):
            self._xlogx = _xlogx_table(max(index + 2, 2 * len(self._xlogx)), self._xlogx)
        self._reserve_tables(self._next_slot)
        return index

    def _store_many(self, X: Any, Y: Sequence[Hashable]) -> None:
        X_checked, Y_list = self._check_many(X, Y)
        if len(Y_list):
            self._append(X_checked, Y_list)

    def _append(self, X: np.ndarray, Y: list[Hashable]) -> int:
        """Append checked experiences to the buffers; return the index of the first."""
        n_new, d = X.shape
        if self.n_features_in_ is None:
            self.n_features_in_ = d
            self._value_row = [{} for _ in range(d)]
            self._inputs = np.zeros((16, d))
            self._rows = np.zeros((16, d), dtype=np.int64)
            self._outcome_column = np.zeros(16, dtype=np.int64)
        start = self.n_experiences_
        end = start + n_new
        if end > len(self._inputs):
            capacity = max(end, 2 * len(self._inputs))
            self._inputs = _grown(self._inputs, capacity)
            self._rows = _grown(self._rows, capacity)
            self._outcome_column = _grown(self._outcome_column, capacity)
        self._inputs[start:end] = X
        new_values = False
        for f in range(d):
            value_row = self._value_row[f]
            column = X[:, f]
            for value in np.unique(column).tolist():
                if value not in value_row:
                    value_row[value] = len(self._row_feature)
                    self._row_feature.append(f)
                    self._row_value.append(value)
                    new_values = True
            if n_new == 1:
                self._rows[start, f] = value_row[float(column[0])]
            else:
                self._rows[start:end, f] = [value_row[v] for v in column.tolist()]
        new_outcomes = False
        for i, y in enumerate(Y):
            column_index = self._outcome_index.get(y)
            if column_index is None:
                column_index = len(self._outcome_list)
                self._outcome_index[y] = column_index
                self._outcome_list.append(y)
                new_outcomes = True
            self._outcome_column[start + i] = column_index
        self.n_experiences_ = end
        if new_outcomes:
            self.outcomes_ = sorted(self._outcome_list, key=_outcome_sort_key)
            self._sorted_columns = None
        if new_values:
            self._layout = None
        if end >= len(self._xlogx):
            self._xlogx = _xlogx_table(max(end + 1, 2 * len(self._xlogx)), self._xlogx)
        self._reserve_tables(self._next_slot)
        return start

    # ---------------------------------------------------------------- choosing splits
    def _best_splits(
        self, tables: np.ndarray, slots: np.ndarray, sizes: np.ndarray
    ) -> tuple[list[_Choice | None], np.ndarray]:
        """The best split of each node ``tables[slots]`` from its count tables (see tree_engine.best_splits).

        Returns
        -------
        choices : list
            Per node a ``_Choice``, or None when no split gains enough.  Its ``margin`` is how
            much more (n * gain, fixed point) the chosen split gains than any split that divides
            the node differently; `add` uses it to skip searches whose answer cannot have changed.
        totals : int array of shape (nodes, outcomes)
            Outcome counts of each node.
        """
        n_outcomes = len(self._outcome_list)
        search = best_splits(tables, slots, n_outcomes, sizes, self._candidate_layout(), self._xlogx, self.min_gain)
        choices: list[_Choice | None] = []
        for p in range(len(sizes)):
            if not search.found[p]:
                choices.append(None)
                continue
            yes = search.true_counts[p]
            choices.append(
                _Choice(
                    int(search.feature[p]), _NUMERIC if search.numeric[p] else _CATEGORICAL, float(search.value[p]),
                    int(search.gain[p]) / (int(sizes[p]) * _FIXED_POINT_SCALE), int(search.margin[p]),
                    yes, search.totals[p] - yes,
                )
            )  # fmt: skip
        return choices, search.totals

    def _candidate_layout(self) -> CandidateLayout:
        if self._layout is None:
            self._layout = CandidateLayout.build(self._row_feature, self._row_value)
        return self._layout

    def _count_tables(self, groups: list[np.ndarray]) -> np.ndarray:
        """Count tables (len(groups), rows, outcomes) of groups of experiences, by bincount."""
        n_rows, n_outcomes = len(self._row_feature), len(self._outcome_list)
        sizes = np.array([len(g) for g in groups], dtype=np.int64)
        members = np.concatenate(groups)
        group_of = np.repeat(np.arange(len(groups), dtype=np.int64), sizes)
        codes = (group_of[:, None] * n_rows + self._rows[members]) * n_outcomes
        codes += self._outcome_column[members][:, None]
        flat = np.bincount(codes.ravel(), minlength=len(groups) * n_rows * n_outcomes)
        return flat.reshape(len(groups), n_rows, n_outcomes).astype(np.int32)

    # ---------------------------------------------------------------- growing subtrees
    def _grow(self, indices: np.ndarray) -> Node:
        """Grow the C4.5 subtree of a set of experiences from scratch, level by level.

        The nodes of a level are searched together (one batch of numpy work); a pure node
        (one outcome) is a leaf without any search.
        """
        n_rows, n_outcomes = len(self._row_feature), len(self._outcome_list)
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
                outcomes = self._outcome_column[group]
                if (outcomes == outcomes[0]).all():
                    outcome = self._outcome_list[int(outcomes[0])]
                    leaf = Leaf({outcome: len(group)})
                    leaf._indices = group.tolist()
                    leaf._one_input = self._one_input(group)
                    attach(leaf, parent, branch)
                else:
                    work.append((group, parent, branch))
            if not work:
                continue
            groups = [group for group, _, _ in work]
            tables = self._count_tables(groups)
            sizes = np.array([len(g) for g in groups], dtype=np.int64)
            choices, totals = self._best_splits(tables, np.arange(len(groups)), sizes)
            for (group, parent, branch), table, choice, counts in zip(work, tables, choices, totals):
                if choice is None:
                    attach(self._make_leaf(group.tolist(), counts), parent, branch)
                    continue
                node = Split(choice.feature, choice.kind, choice.value, choice.gain, None, None)  # type: ignore[arg-type]
                node._indices = group.tolist()
                node._slot = slot = self._allocate_slot()
                self._tables[slot, :n_rows, :n_outcomes] = table
                self._branch_counts[slot, 0, :n_outcomes] = choice.true_counts
                self._branch_counts[slot, 1, :n_outcomes] = choice.false_counts
                self._margins[slot] = choice.margin
                column = self._inputs[group, choice.feature]
                passes = column > choice.value if choice.kind == _NUMERIC else column == choice.value
                pending.append((group[passes], node, "true_branch"))
                pending.append((group[~passes], node, "false_branch"))
                attach(node, parent, branch)
        return holder[0]

    def _make_leaf(self, indices: list[int], counts: np.ndarray | None = None) -> Leaf:
        """A leaf of these experiences (``counts``: their outcome counts per table column)."""
        if counts is None:
            counts = np.bincount(self._outcome_column[indices], minlength=len(self._outcome_list))
        per_column = counts.tolist()
        leaf = Leaf({outcome: per_column[k] for k, outcome in self._columns_in_outcome_order() if per_column[k]})
        leaf._indices = indices
        leaf._one_input = self._one_input(np.asarray(indices))
        return leaf

    def _one_input(self, indices: np.ndarray) -> bool:
        inputs = self._inputs[indices]
        return bool((inputs == inputs[0]).all())

    def _columns_in_outcome_order(self) -> list[tuple[int, Hashable]]:
        if self._sorted_columns is None:
            self._sorted_columns = sorted(
                enumerate(self._outcome_list), key=lambda item: _outcome_sort_key(item[1])
            )
        return self._sorted_columns

    def _sorted_counts(self, counts: dict[Hashable, int]) -> dict[Hashable, int]:
        return {outcome: counts[outcome] for outcome in sorted(counts, key=_outcome_sort_key)}

    def _replace(self, path: list[Split], went_true: list[bool], depth: int, node: Node) -> None:
        """Put `node` where the path's node at `depth` (the leaf when depth == len(path)) was."""
        self._compiled = None
        if depth == 0:
            self.root_ = node
        elif went_true[depth - 1]:
            path[depth - 1].true_branch = node
        else:
            path[depth - 1].false_branch = node

    # ---------------------------------------------------------------- the table of count tables
    def _allocate_slot(self) -> int:
        if self._free_slots:
            slot = self._free_slots.pop()
            self._tables[slot] = 0
            return slot
        slot = self._next_slot
        self._next_slot += 1
        self._reserve_tables(self._next_slot)
        return slot

    def _release(self, subtree: Node) -> None:
        """Free the table rows of a discarded subtree's splits."""
        stack = [subtree]
        while stack:
            node = stack.pop()
            if isinstance(node, Split):
                self._free_slots.append(node._slot)
                stack.extend((node.true_branch, node.false_branch))

    def _reserve_tables(self, n_slots: int) -> None:
        """Grow the (slots, rows, outcomes) array, doubling any dimension that is too small."""
        need = (n_slots, len(self._row_feature), len(self._outcome_list))
        have = self._tables.shape
        if all(n <= h for n, h in zip(need, have)):
            return
        shape = tuple(h if n <= h else max(n, 2 * h, 4) for n, h in zip(need, have))
        grown = np.zeros(shape, dtype=np.int32)
        grown[: have[0], : have[1], : have[2]] = self._tables
        self._tables = grown
        branch_counts = np.zeros((shape[0], 2, shape[2]), dtype=np.int64)
        branch_counts[: have[0], :, : have[2]] = self._branch_counts
        self._branch_counts = branch_counts
        self._margins = _grown(self._margins, shape[0])

    # ---------------------------------------------------------------- prediction helpers
    def _leaf_of(self, x: np.ndarray) -> Leaf:
        node = self.root_
        while isinstance(node, Split):
            node = node.true_branch if node.passes(x) else node.false_branch
        return node  # type: ignore[return-value]

    def _leaf_changed(self, leaf: Leaf) -> None:
        """The counts of ``leaf`` changed, not the tree's structure: update its flattened distribution in place."""
        compiled = self._compiled
        if compiled is not None and len(compiled.outcomes) == len(self.outcomes_):
            compiled.set_leaf(leaf)
        else:
            self._compiled = None

    def _compile(self) -> CompiledTree:
        if self._compiled is None:
            self._compiled = CompiledTree.build(self.root_, self.outcomes_)  # type: ignore[arg-type]
        return self._compiled


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Key:
    """Hashable handle on a node by identity (dataclass nodes compare by value)."""

    node: Any

    def __hash__(self) -> int:
        return id(self.node)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Key) and other.node is self.node


def _tree_layout(root: Node) -> tuple[dict[_Key, tuple[float, float]], int, int]:
    """Positions for drawing: leaves 1 apart left to right, a split above the middle of its children."""
    positions: dict[_Key, tuple[float, float]] = {}
    next_leaf = 0
    depth_max = 0
    # Post-order without recursion: (node, depth, children placed?)
    stack: list[tuple[Node, int, bool]] = [(root, 0, False)]
    while stack:
        node, depth, expanded = stack.pop()
        depth_max = max(depth_max, depth)
        if isinstance(node, Leaf):
            positions[_Key(node)] = (float(next_leaf), -float(depth))
            next_leaf += 1
        elif not expanded:
            stack.append((node, depth, True))
            stack.append((node.false_branch, depth + 1, False))
            stack.append((node.true_branch, depth + 1, False))
        else:
            left = positions[_Key(node.true_branch)][0]
            right = positions[_Key(node.false_branch)][0]
            positions[_Key(node)] = ((left + right) / 2, -float(depth))
    return positions, next_leaf, depth_max


def _leaf_text(leaf: Leaf, outcome_format: Any, one_line: bool) -> str:
    total = leaf.n_experiences
    if len(leaf.counts) == 1:
        (outcome,) = leaf.counts
        shown = _format_outcome(outcome, outcome_format)
        return f"{shown}  (n={total})" if one_line else f"{shown}\nn={total}"
    parts = [
        f"{_format_outcome(outcome, outcome_format)}: {count / total:.0%}"
        for outcome, count in leaf.counts.items()
    ]
    if one_line:
        return ", ".join(parts) + f"  (n={total})"
    return "\n".join(parts) + f"\nn={total}"


def _format_outcome(outcome: Hashable, outcome_format: Any) -> str:
    if outcome_format is None:
        return _format_number(outcome) if isinstance(outcome, float) else str(outcome)
    if callable(outcome_format):
        return str(outcome_format(outcome))
    return outcome_format.format(outcome)


def _format_number(value: float) -> str:
    return f"{value:g}"


def _feature_name(feature: int, feature_names: Sequence[str] | None) -> str:
    return f"x{feature}" if feature_names is None else str(feature_names[feature])


def _value_label(feature: int, value: float, value_names: Mapping[int, Any] | None) -> str:
    labels = None if value_names is None else value_names.get(feature)
    if labels is not None:
        if isinstance(labels, Mapping):
            for key in (value, int(value) if float(value).is_integer() else None):
                if key in labels:
                    return str(labels[key])
        elif float(value).is_integer() and 0 <= int(value) < len(labels):
            return str(labels[int(value)])
    return _format_number(value)


def _xlogx_table(size: int, previous: np.ndarray | None = None) -> np.ndarray:
    """round(c * log2(c) * 2**32) for c = 0 .. size-1, as int64 (exact sums, see top).

    Computed with Python's math.log2 one count at a time, so an entry never depends on the
    table's size or on how it was grown.
    """
    start = 0 if previous is None else len(previous)
    new = [round(c * math.log2(c) * _FIXED_POINT_SCALE) if c > 1 else 0 for c in range(start, size)]
    table = np.array(new, dtype=np.int64)
    return table if previous is None else np.concatenate([previous, table])


def _grown(array: np.ndarray, capacity: int) -> np.ndarray:
    grown = np.zeros((capacity,) + array.shape[1:], dtype=array.dtype)
    grown[: len(array)] = array
    return grown


def _outcome_sort_key(outcome: Hashable) -> tuple:
    if isinstance(outcome, Real):
        return (0, float(outcome), "")
    return (1, type(outcome).__name__, repr(outcome))


def _check_outcome(y: Any) -> Hashable:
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


def _plain_input(x: Any, n_features: int | None) -> list[float] | None:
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


def _as_input_vector(x: Any, n_features: int | None) -> np.ndarray:
    array = np.asarray(x)
    if array.ndim != 1:
        raise ValueError(
            f"an input must be a flat sequence <a, s1, ..., sn>, got an array of shape "
            f"{array.shape}: pass one input at a time (or use the *_many methods)"
        )
    return _check_matrix(array[None, :], n_features, "input")[0]


def _as_input_matrix(X: Any, n_features: int | None) -> np.ndarray:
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
