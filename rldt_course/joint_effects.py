"""RL-DT's model with one tree for the joint relative effect of an action (beyond the paper, notebook 10).

Eq. 3 of section IV builds the distribution of the next state as a *product* over features,

    P(s^r | s, a) = prod_i P(x_i^r | s, a),

one C4.5 tree per feature.  That is exact when the features change independently, as in the
paper's domains (a deterministic move, or a kick that changes only the leg position).  It is not
when one outcome changes *one feature or another*: on Gymnasium's slippery FrozenLake a move
goes down, left or right, so the row changes or the column does, never both, and the product
of the two marginals puts probability on diagonal moves and on standing still that can never
happen, however much experience the trees get.

``JointTreeModel`` keeps everything else of RL-DT's model (C4.5 trees over the input
<a, x_1..x_n>, relative effects s' = s + s^r, a reward tree, leaf distributions as the
probabilities) and replaces the n feature trees by one tree whose class is the whole relative
change together with whether the episode ended there, (x_1^r, .., x_n^r, ends), coded as one
integer.  Its leaf distribution is eq. 3's P(s^r | s, a) without the product: any joint
distribution of the changes can be represented, "the row or the column" included, and so can
an outcome that ends the episode in one direction and not in another (a hole on one side).
``apply_effects`` turns a leaf's distribution into the next states; ``RLDT(model="joint-tree")``
plans on the model.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sparse

from rldt_course.models import ModelArrays
from rldt_course.spaces import StateSpace
from rldt_course.trees import C45Tree


def joint_effect(state, next_state, terminated: bool) -> tuple:
    """The joint effect tree's class of one experience: (x_1' - x_1, .., x_n' - x_n, terminated)."""
    return (*(int(n) - int(s) for s, n in zip(state, next_state)), bool(terminated))


def apply_effects(state, effects: dict, nvec) -> tuple[dict[tuple[int, ...], float], float]:
    """Eq. 3 without the product: the next states of ``state`` under a distribution of joint effects.

    Parameters
    ----------
    state : sequence of int
        The features <x_1..x_n>.
    effects : dict
        {(x_1^r, .., x_n^r, ends): probability}, a leaf of the joint effect tree.
    nvec : sequence of int
        The number of values of each feature: s' = s + s^r is kept inside [0, n_i - 1].

    Returns
    -------
    continuing : dict
        {s': P(s' and the episode goes on | s, a)}; effects that clip to the same s' add up.
    ends : float
        P(the episode ends | s, a).
    """
    continuing: dict[tuple[int, ...], float] = {}
    ends = 0.0
    for effect, probability in effects.items():
        if effect[-1]:
            ends += probability
            continue
        next_state = tuple(min(max(int(x) + int(change), 0), int(n) - 1) for x, change, n in zip(state, effect, nvec))
        continuing[next_state] = continuing.get(next_state, 0.0) + probability
    return continuing, ends


class JointTreeModel:
    """RL-DT's model with one C4.5 tree predicting the joint relative change (and the episode's end), and a reward tree.

    Parameters
    ----------
    state_space : StateSpace
        The factored discrete state space (predicted next states are kept inside it).
    n_actions : int
        Number of actions.
    tree_factory : callable, optional
        Makes one empty tree; defaults to ``C45Tree``.  Anything with the same ``add`` /
        ``predict`` / ``predict_many`` / ``predict_mean`` / ``predict_mean_many`` methods works.

    Attributes
    ----------
    effect_tree_ : C45Tree
        Predicts the class ``joint_effect(s, s', ends)`` from <a, x_1..x_n>.
    reward_tree_ : C45Tree
        Predicts R(s, a) as its leaf's average reward, as in ``TreeModel``.
    n_experiences_ : int
        Experiences added.
    """

    def __init__(self, state_space: StateSpace, n_actions: int, tree_factory=None):
        self.state_space = state_space
        self.n_actions = n_actions
        self.tree_factory = tree_factory
        make = tree_factory if tree_factory is not None else C45Tree
        self.effect_tree_ = make()
        self.reward_tree_ = make()
        self.n_experiences_ = 0
        states = state_space.all_features()
        actions = np.tile(np.arange(n_actions), len(states))
        self._all_inputs = np.ascontiguousarray(np.column_stack([actions, np.repeat(states, n_actions, axis=0)]),
                                                dtype=np.float64)  # row s * A + a: <a, x_1..x_n>
        self._features = np.repeat(states, n_actions, axis=0)  # row -> its state's features
        self._arrays: ModelArrays | None = None

    def add(self, state, action: int, reward: float, next_state, terminated: bool) -> bool:
        """Add one experience (feature tuples); True if a tree's predictions may have changed (the paper's CH)."""
        x = (int(action), *state)
        changed = self.effect_tree_.add(x, joint_effect(state, next_state, terminated))
        changed = self.reward_tree_.add(x, float(reward)) or changed
        self.n_experiences_ += 1
        if changed:
            self._arrays = None
        return changed

    def predict(self, state, action: int) -> tuple[dict[tuple[int, ...], float], float, float]:
        """The model at one state-action: ({s': P(s' and the episode goes on | s, a)}, R(s, a), P(end | s, a)).

        Before any experience: no change, no reward, the episode goes on.
        """
        x = (int(action), *state)
        if not self.effect_tree_.n_experiences_:
            return {tuple(int(v) for v in state): 1.0}, 0.0, 0.0
        continuing, ends = apply_effects(state, self.effect_tree_.predict(x), self.state_space.nvec)
        reward = self.reward_tree_.predict_mean(x)
        return continuing, float(reward), float(ends)

    def to_arrays(self) -> ModelArrays:
        """``predict`` for every state-action at once, as value iteration takes it; the same object while nothing changed."""
        if self._arrays is not None:
            return self._arrays
        n_states, n_rows, n_features = self.state_space.n_states, len(self._all_inputs), self.state_space.n_features
        if self.effect_tree_.n_experiences_:
            effects, probabilities = self.effect_tree_.predict_many(self._all_inputs)  # (k, n + 1), (rows, k)
            effects = np.asarray(effects, dtype=np.int64).reshape(-1, n_features + 1)
            rewards = np.asarray(self.reward_tree_.predict_mean_many(self._all_inputs), dtype=np.float64)
        else:
            effects, probabilities = np.zeros((1, n_features + 1), dtype=np.int64), np.ones((n_rows, 1))
            rewards = np.zeros(n_rows)
        changes, ends = effects[:, :-1], effects[:, -1].astype(bool)
        # s' = s + s^r for every row and every effect, kept inside the space (as apply_effects).
        upper = np.asarray(self.state_space.nvec, dtype=np.int64) - 1
        next_features = np.clip(self._features[:, None, :] + changes[None, :, :], 0, upper)
        columns = np.ravel_multi_index(tuple(np.moveaxis(next_features, -1, 0)), self.state_space.nvec)
        continuing = np.where(ends[None, :], 0.0, probabilities)
        rows = np.repeat(np.arange(n_rows), len(effects))
        transitions = sparse.csr_matrix((continuing.ravel(), (rows, columns.ravel())), shape=(n_rows, n_states))
        transitions.sum_duplicates()
        transitions.eliminate_zeros()
        terminals = probabilities[:, ends].sum(axis=1)
        self._arrays = ModelArrays(transitions, rewards.reshape(n_states, self.n_actions),
                                   terminals.reshape(n_states, self.n_actions))
        return self._arrays
