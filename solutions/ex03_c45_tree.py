"""Exercise 3: building and querying a C4.5 decision tree (section IV).

You grow a tree from experiences ``(x, y)`` by splitting recursively with the best test of
exercise 2, and query it: an input walks down the tests to a leaf, and the leaf predicts the
distribution of the outcomes that reached it, "the number of occurrences of x_i^r in the
matching leaf of the tree divided by the total number of experiences in that leaf".

At the bottom of this file, ``StudentTree`` (given, nothing to write there) wraps your functions
in the interface RL-DT's model uses, so your tree can learn the gridworld::

    from rldt_course.agents import RLDT
    agent = RLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward,
                 tree_factory=StudentTree)

The tests compare your trees with ``rldt_course.trees.C45Tree`` built on the same data (they
give ``grow_tree`` the reference's split chooser, so this exercise is graded on its own; by
default ``grow_tree`` uses your ``best_split`` from exercise 2).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from numbers import Real

import numpy as np

NUMERIC = "numeric"  # x[feature] > value
CATEGORICAL = "categorical"  # x[feature] = value


@dataclass
class LeafNode:
    """A leaf: how many of its experiences had each outcome, e.g. ``{-1: 3, 0: 1}``."""

    counts: dict[Hashable, int]


@dataclass
class SplitNode:
    """An internal node: inputs with ``x[feature] > value`` (numeric) or ``x[feature] == value``
    (categorical) go to ``true_branch``, the others to ``false_branch``."""

    feature: int
    kind: str
    value: float
    gain: float
    true_branch: "SplitNode | LeafNode"
    false_branch: "SplitNode | LeafNode"


Node = SplitNode | LeafNode
# A split chooser: (X, Y) -> an object with .feature, .kind, .value, .gain, or None (no split).
Splitter = Callable[[np.ndarray, Sequence[Hashable]], object]


def default_splitter() -> Splitter:
    """Your ``best_split`` from exercise 2 (imported from the same folder as this file)."""
    from .ex02_information_gain import best_split  # the same folder's exercise 2, imported when first needed

    return best_split


def passes(node: SplitNode, x: Sequence[float]) -> bool:
    """True when input ``x`` goes to ``node.true_branch``.

    Parameters
    ----------
    node : SplitNode
    x : sequence of numbers
        An input <a, s_1, ..., s_n>.

    Returns
    -------
    bool
    """
    ### HINT 1: The node's kind says which comparison to make between x[feature] and the node's value.
    ### BEGIN SOLUTION
    if node.kind == NUMERIC:
        return bool(x[node.feature] > node.value)
    return bool(x[node.feature] == node.value)
    ### END SOLUTION


def grow_tree(X: np.ndarray, Y: Sequence[Hashable], splitter: Splitter | None = None) -> Node:
    """Grow a C4.5 tree on experiences (X, Y) from scratch.

    At each node, ask ``splitter(X_node, Y_node)`` for the best test.  When it returns None the
    node becomes a ``LeafNode`` with the counts of its outcomes; otherwise a ``SplitNode`` with
    the test's feature, kind, value and gain, whose branches are grown the same way from the
    experiences that pass the test (true branch) and those that do not (false branch).

    Parameters
    ----------
    X : numpy.ndarray of shape (n, d), n >= 1
        Inputs <a, s_1, ..., s_n>.
    Y : sequence of hashable, length n
        Outcomes.
    splitter : callable, optional
        The split chooser (default: your exercise-2 ``best_split``).

    Returns
    -------
    SplitNode or LeafNode
    """
    X = np.asarray(X, dtype=np.float64)
    Y = list(Y)
    if len(X) == 0 or len(X) != len(Y):
        raise ValueError(f"grow_tree needs n >= 1 inputs and as many outcomes, got {len(X)} and {len(Y)}")
    if splitter is None:
        splitter = default_splitter()
    ### HINT 1: C4.5 grows a tree by recursion: ask the splitter for a test; none means this node is a leaf.
    ### HINT 2: A leaf stores how often each outcome occurred. A split stores the chosen test and two subtrees
    ### HINT 2: grown the same way.
    ### HINT 3: The true branch is grown from the experiences that pass the test, the false branch from the
    ### HINT 3: others: a boolean mask over the rows of X selects both the inputs and their outcomes.
    ### BEGIN SOLUTION
    choice = splitter(X, Y)
    if choice is None:
        return LeafNode(dict(Counter(Y)))
    column = X[:, choice.feature]
    mask = column > choice.value if choice.kind == NUMERIC else column == choice.value
    true_outcomes = [y for y, goes in zip(Y, mask) if goes]
    false_outcomes = [y for y, goes in zip(Y, mask) if not goes]
    return SplitNode(
        feature=int(choice.feature),
        kind=choice.kind,
        value=float(choice.value),
        gain=float(choice.gain),
        true_branch=grow_tree(X[mask], true_outcomes, splitter),
        false_branch=grow_tree(X[~mask], false_outcomes, splitter),
    )
    ### END SOLUTION


def leaf_for(tree: Node, x: Sequence[float]) -> LeafNode:
    """The leaf that input ``x`` reaches, walking down from the root with ``passes``.

    Parameters
    ----------
    tree : SplitNode or LeafNode
    x : sequence of numbers

    Returns
    -------
    LeafNode
    """
    ### HINT 1: Walk down from the root: at each split, passes() tells which branch to take; stop at a leaf.
    ### BEGIN SOLUTION
    node = tree
    while isinstance(node, SplitNode):
        node = node.true_branch if passes(node, x) else node.false_branch
    return node
    ### END SOLUTION


def predict(tree: Node, x: Sequence[float]) -> dict[Hashable, float]:
    """The distribution the matching leaf predicts: ``{outcome: count / total}`` (section IV).

    Parameters
    ----------
    tree : SplitNode or LeafNode
    x : sequence of numbers

    Returns
    -------
    dict
        Outcome -> probability, summing to 1; outcomes the leaf never saw are left out.
    """
    ### HINT 1: The leaf's counts become probabilities when divided by the leaf's total count.
    ### BEGIN SOLUTION
    counts = leaf_for(tree, x).counts
    total = sum(counts.values())
    return {outcome: count / total for outcome, count in counts.items()}
    ### END SOLUTION


def predict_mean(tree: Node, x: Sequence[float]) -> float:
    """The average outcome in the matching leaf (how the reward tree predicts R(s, a)).

    Parameters
    ----------
    tree : SplitNode or LeafNode
    x : sequence of numbers

    Returns
    -------
    float
        sum over outcomes of probability * outcome (True counts as 1, False as 0).
    """
    ### HINT 1: An average outcome is the sum of probability times outcome; a boolean outcome counts as 0 or
    ### HINT 1: 1.
    ### BEGIN SOLUTION
    return float(sum(probability * float(outcome) for outcome, probability in predict(tree, x).items()))
    ### END SOLUTION


# --------------------------------------------------------------------------------------------
# Given: your tree behind the interface of RL-DT's TreeModel (nothing to write below).
# --------------------------------------------------------------------------------------------
def _sort_key(outcome: Hashable) -> tuple:
    if isinstance(outcome, Real):
        return (0, float(outcome), "")
    return (1, type(outcome).__name__, repr(outcome))


class StudentTree:
    """Your C4.5 tree, grown incrementally, with the methods ``rldt_course.models.TreeModel`` calls.

    ``add`` walks the new experience down the tree and re-asks the splitter for the best test of
    every node on its path; where the test changed, the subtree is regrown with your
    ``grow_tree``.  That gives exactly the tree ``grow_tree`` would build from scratch on all
    the experiences, without rebuilding everything at every step.

    Parameters
    ----------
    splitter : callable, optional
        The split chooser (default: your exercise-2 ``best_split``).
    """

    def __init__(self, splitter: Splitter | None = None):
        self.splitter = splitter
        self.root_: Node | None = None
        self.n_experiences_ = 0
        self._X: list[tuple[float, ...]] = []
        self._Y: list[Hashable] = []

    def _splitter(self) -> Splitter:
        return self.splitter if self.splitter is not None else default_splitter()

    def add(self, x: Sequence[float], y: Hashable) -> bool:
        """Add one experience; True when some prediction may have changed (the paper's CH)."""
        x = tuple(float(v) for v in x)
        y = y.item() if isinstance(y, np.generic) else y
        if self._X and len(x) != len(self._X[0]):
            raise ValueError(f"input {x} has {len(x)} values but earlier inputs had {len(self._X[0])}")
        self._X.append(x)
        self._Y.append(y)
        self.n_experiences_ += 1
        X = np.array(self._X)
        if self.root_ is None:
            self.root_ = grow_tree(X, self._Y, self._splitter())
            return True
        members = np.ones(len(X), dtype=bool)  # the experiences at the current node
        parent, branch, node = None, "", self.root_
        while isinstance(node, SplitNode):
            Y_node = [self._Y[i] for i in np.flatnonzero(members)]
            choice = self._splitter()(X[members], Y_node)
            if choice is None or (choice.feature, choice.kind, float(choice.value)) != (node.feature, node.kind, node.value):
                self._replace(parent, branch, grow_tree(X[members], Y_node, self._splitter()))
                return True
            node.gain = float(choice.gain)
            goes_true = passes(node, x)
            column = X[:, node.feature]
            members &= (column > node.value if node.kind == NUMERIC else column == node.value) == goes_true
            parent, branch = node, "true_branch" if goes_true else "false_branch"
            node = node.true_branch if goes_true else node.false_branch
        if set(node.counts) == {y}:  # a pure leaf seeing its outcome again: same prediction, no split
            node.counts[y] += 1
            return False
        Y_node = [self._Y[i] for i in np.flatnonzero(members)]
        self._replace(parent, branch, grow_tree(X[members], Y_node, self._splitter()))
        return True

    def _replace(self, parent: SplitNode | None, branch: str, node: Node) -> None:
        if parent is None:
            self.root_ = node
        elif branch == "true_branch":
            parent.true_branch = node
        else:
            parent.false_branch = node

    def _check(self) -> None:
        if self.root_ is None:
            raise ValueError("the tree has no experiences yet: add experiences first")

    def predict(self, x: Sequence[float]) -> dict[Hashable, float]:
        """The leaf distribution for input ``x`` (your ``predict``)."""
        self._check()
        return predict(self.root_, tuple(x))

    def predict_mean(self, x: Sequence[float]) -> float:
        """The leaf's average outcome for input ``x`` (your ``predict_mean``)."""
        self._check()
        return predict_mean(self.root_, tuple(x))

    @property
    def outcomes_(self) -> list[Hashable]:
        """Every outcome seen, sorted."""
        return sorted(set(self._Y), key=_sort_key)

    def predict_many(self, X) -> tuple[np.ndarray, np.ndarray]:
        """(outcomes (k,), probabilities (n, k)): the leaf distribution of every row of X."""
        self._check()
        outcomes = self.outcomes_
        column = {outcome: k for k, outcome in enumerate(outcomes)}
        rows = np.asarray(X)
        probabilities = np.zeros((len(rows), len(outcomes)))
        cache: dict[int, dict[Hashable, float]] = {}  # many rows share a leaf
        for i, x in enumerate(rows):
            leaf = leaf_for(self.root_, x)
            distribution = cache.get(id(leaf))
            if distribution is None:
                total = sum(leaf.counts.values())
                distribution = cache[id(leaf)] = {o: c / total for o, c in leaf.counts.items()}
            for outcome, probability in distribution.items():
                probabilities[i, column[outcome]] = probability
        return np.array(outcomes), probabilities

    def predict_mean_many(self, X) -> np.ndarray:
        """The leaf's average outcome for every row of X, shape (n,)."""
        outcomes, probabilities = self.predict_many(X)
        return probabilities @ outcomes.astype(np.float64)
