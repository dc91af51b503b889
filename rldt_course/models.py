"""Models of an MDP learned from experience: R-MAX's table and RL-DT's trees (section IV).

Both models take experiences ``add(state, action, reward, next_state, terminated)`` over a
factored discrete state ``s = <x_1..x_n>`` and turn what they learned into the arrays
value iteration needs (``rldt_course.planning``): sparse continuing transitions of shape
(S * A, S), rewards (S, A) and termination probabilities (S, A).

- ``TabularModel`` counts outcomes per state-action; a state-action is *known* after
  ``known_threshold`` visits (R-MAX's M).  It says nothing about states it has not visited.
- ``TreeModel`` is RL-DT's model: one C4.5 tree per state feature predicting that feature's
  *relative* change x_i' - x_i, one tree predicting the reward (its leaf average) and one
  predicting termination, each from the input <a, x_1..x_n>.  Eq. 3 combines the feature
  trees into P(s^r | s, a), and s' = s + s^r.  Because the trees generalize, it predicts
  the effect of actions in states it has never visited.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sparse

from rldt_course.spaces import StateSpace
from rldt_course.trees import C45Tree


@dataclass
class ModelArrays:
    """A model in the form value iteration takes.

    Parameters
    ----------
    transitions : scipy.sparse.csr_matrix of shape (S * A, S)
        Row ``s * A + a``: P(s' | s, a) for transitions that continue the episode.
    rewards : numpy.ndarray of shape (S, A)
        Expected one-step reward R(s, a).
    terminals : numpy.ndarray of shape (S, A)
        Probability that (s, a) ends the episode (already taken out of ``transitions``).
    """

    transitions: sparse.csr_matrix
    rewards: np.ndarray
    terminals: np.ndarray


class TabularModel:
    """R-MAX's model: counts of next states, rewards and terminations per state-action.

    Parameters
    ----------
    state_space : StateSpace
        The factored discrete state space.
    n_actions : int
        Number of actions.
    known_threshold : int
        M: a state-action is known once it has been visited this many times.
    """

    def __init__(self, state_space: StateSpace, n_actions: int, known_threshold: int = 1):
        if known_threshold < 1:
            raise ValueError(f"known_threshold={known_threshold} must be at least 1 visit")
        self.state_space = state_space
        self.n_actions = n_actions
        self.known_threshold = known_threshold
        n_states = state_space.n_states
        self.visits_ = np.zeros((n_states, n_actions), dtype=np.int64)
        self.reward_sums_ = np.zeros((n_states, n_actions))
        self.terminal_counts_ = np.zeros((n_states, n_actions), dtype=np.int64)
        # Counts of the transitions that continued the episode, one entry per distinct
        # (row s * A + a, s') pair, kept as flat lists so the sparse matrix is built in one go.
        self._entry_of: dict[tuple[int, int], int] = {}
        self._rows: list[int] = []
        self._columns: list[int] = []
        self._counts: list[int] = []

    def add(self, state: int, action: int, reward: float, next_state: int, terminated: bool) -> bool:
        """Record one experience (flat state indices); True if (s, a) just became known."""
        self.visits_[state, action] += 1
        self.reward_sums_[state, action] += reward
        if terminated:
            self.terminal_counts_[state, action] += 1
        else:
            key = (state * self.n_actions + action, next_state)
            entry = self._entry_of.get(key)
            if entry is None:
                self._entry_of[key] = len(self._counts)
                self._rows.append(key[0])
                self._columns.append(next_state)
                self._counts.append(1)
            else:
                self._counts[entry] += 1
        return bool(self.visits_[state, action] == self.known_threshold)

    def known(self) -> np.ndarray:
        """Boolean (S, A): which state-actions have at least ``known_threshold`` visits."""
        return self.visits_ >= self.known_threshold

    def next_state_counts(self, state: int, action: int) -> dict[int, int]:
        """How often each next state followed (s, a) without the episode ending."""
        row = state * self.n_actions + action
        return {column: self._counts[entry] for (r, column), entry in self._entry_of.items() if r == row}

    def to_arrays(self) -> ModelArrays:
        """Maximum-likelihood estimates of P, R and termination for every visited state-action."""
        n_states, n_actions = self.visits_.shape
        visits = np.maximum(self.visits_, 1)
        rows = np.asarray(self._rows, dtype=np.int64)
        probabilities = np.asarray(self._counts, dtype=np.float64) / visits.reshape(-1)[rows]
        transitions = sparse.csr_matrix(
            (probabilities, (rows, np.asarray(self._columns, dtype=np.int64))),
            shape=(n_states * n_actions, n_states),
        )
        return ModelArrays(transitions, self.reward_sums_ / visits, self.terminal_counts_ / visits)


class TreeModel:
    """RL-DT's model: C4.5 trees predicting each feature's relative change, the reward and termination.

    Parameters
    ----------
    state_space : StateSpace
        The factored discrete state space (predicted next states are kept inside it).
    n_actions : int
        Number of actions.
    tree_factory : callable, optional
        Makes one empty tree; defaults to ``C45Tree``.  Anything with the same
        ``add`` / ``predict_many`` / ``predict_mean_many`` methods works, e.g. a student's tree.
    relative_effects : bool
        True (section IV): each feature tree predicts the change x_i' - x_i.  False, an ablation:
        it predicts the next value x_i' itself, so a move learned in one state says nothing
        about another.
    """

    def __init__(self, state_space: StateSpace, n_actions: int, tree_factory=None, relative_effects: bool = True):
        self.state_space = state_space
        self.n_actions = n_actions
        self.tree_factory = tree_factory
        self.relative_effects = bool(relative_effects)
        make = tree_factory if tree_factory is not None else C45Tree
        # One tree per state feature predicting x_i^r = x_i' - x_i (section IV).
        self.feature_trees_ = [make() for _ in range(state_space.n_features)]
        self.reward_tree_ = make()  # predicts R(s, a) as its leaf's average reward
        self.termination_tree_ = make()  # predicts P(episode ends | s, a)
        self.n_experiences_ = 0
        # Inputs <a, x_1..x_n> of every state-action, row s * A + a, for predicting the whole model at once.
        states = state_space.all_features()
        actions = np.tile(np.arange(n_actions), len(states))
        self._all_inputs = np.column_stack([actions, np.repeat(states, n_actions, axis=0)])
        self._cache: dict[str, object] = {}

    def add(self, state, action: int, reward: float, next_state, terminated: bool) -> bool:
        """Add one experience (feature tuples); True if any tree's predictions changed (the paper's CH)."""
        x = (int(action), *state)
        changed = False
        for i, tree in enumerate(self.feature_trees_):
            target = int(next_state[i]) - int(state[i]) if self.relative_effects else int(next_state[i])
            if tree.add(x, target):
                changed = True
                self._cache.pop(f"feature{i}", None)
                self._cache.pop("transitions", None)
        if self.reward_tree_.add(x, float(reward)):
            changed = True
            self._cache.pop("reward", None)
        if self.termination_tree_.add(x, bool(terminated)):
            changed = True
            self._cache.pop("terminal", None)
        self.n_experiences_ += 1
        return changed

    def predict(self, state, action: int) -> tuple[dict[tuple[int, ...], float], float, float]:
        """The model at one state-action: ({s': P(s' | s, a)} (eq. 3, continuing or not), R(s, a), P(end | s, a))."""
        x = (int(action), *state)
        distribution = {tuple(state): 1.0}
        for i, tree in enumerate(self.feature_trees_):
            if tree.n_experiences_:
                changes = tree.predict(x)
            else:  # nothing seen yet: no change
                changes = {0: 1.0} if self.relative_effects else {int(state[i]): 1.0}
            combined: dict[tuple[int, ...], float] = defaultdict(float)
            for partial, probability in distribution.items():
                for change, change_probability in changes.items():
                    if change_probability <= 0.0:
                        continue
                    value = state[i] + change if self.relative_effects else change
                    value = min(max(value, 0), self.state_space.nvec[i] - 1)  # stay inside the space
                    combined[partial[:i] + (value,) + partial[i + 1:]] += probability * change_probability
            distribution = dict(combined)
        reward = self.reward_tree_.predict_mean(x) if self.reward_tree_.n_experiences_ else 0.0
        terminal = self.termination_tree_.predict_mean(x) if self.termination_tree_.n_experiences_ else 0.0
        return distribution, float(reward), float(terminal)

    def to_arrays(self) -> ModelArrays:
        """The model of every state-action at once, vectorized over the (S * A) inputs (eq. 3)."""
        n_states = self.state_space.n_states
        changes = self._feature_transitions()
        terminals = self._mean_prediction("terminal", self.termination_tree_)
        rewards = self._mean_prediction("reward", self.reward_tree_)
        # Continuing transitions: eq. 3's distribution scaled by the chance the episode goes on.
        transitions = changes.copy()
        transitions.data *= np.repeat(1.0 - terminals, np.diff(transitions.indptr))
        transitions.eliminate_zeros()  # rows that always end the episode lead nowhere
        return ModelArrays(
            transitions,
            rewards.reshape(n_states, self.n_actions),
            terminals.reshape(n_states, self.n_actions),
        )

    def _feature_transitions(self) -> sparse.csr_matrix:
        """Eq. 3 for every state-action: P(s' | s, a) from the feature trees, before termination (cached)."""
        cached = self._cache.get("transitions")
        if cached is not None:
            return cached
        n_rows = len(self._all_inputs)
        n_states = self.state_space.n_states
        # Start with every row pointing at its own state with probability 1, then apply each feature's change.
        rows = np.arange(n_rows)
        next_features = np.repeat(self.state_space.all_features(), self.n_actions, axis=0)
        probabilities = np.ones(n_rows)
        for i in range(self.state_space.n_features):
            if not self.relative_effects and self.feature_trees_[i].n_experiences_ == 0:
                continue  # nothing seen yet: no change (a predicted next value of 0 would move the state)
            changes, change_probabilities = self._feature_prediction(i)
            new_rows, new_features, new_probabilities = [], [], []
            for k, change in enumerate(changes):
                p_change = change_probabilities[rows, k] * probabilities
                keep = p_change > 0.0
                if not np.any(keep):
                    continue
                moved = next_features[keep].copy()
                value = moved[:, i] + int(change) if self.relative_effects else int(change)
                moved[:, i] = np.clip(value, 0, self.state_space.nvec[i] - 1)
                new_rows.append(rows[keep])
                new_features.append(moved)
                new_probabilities.append(p_change[keep])
            rows = np.concatenate(new_rows)
            next_features = np.concatenate(new_features)
            probabilities = np.concatenate(new_probabilities)  # eq. 3: product over features
        columns = np.ravel_multi_index(next_features.T, self.state_space.nvec)
        matrix = sparse.csr_matrix((probabilities, (rows, columns)), shape=(n_rows, n_states))
        matrix.sum_duplicates()
        self._cache["transitions"] = matrix
        return matrix

    def _feature_prediction(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        key = f"feature{i}"
        if key not in self._cache:
            tree = self.feature_trees_[i]
            if tree.n_experiences_ == 0:  # nothing seen yet: predict no change
                self._cache[key] = (np.array([0]), np.ones((len(self._all_inputs), 1)))
            else:
                self._cache[key] = tree.predict_many(self._all_inputs)
        return self._cache[key]

    def _mean_prediction(self, key: str, tree) -> np.ndarray:
        if key not in self._cache:
            if tree.n_experiences_ == 0:
                self._cache[key] = np.zeros(len(self._all_inputs))
            else:
                self._cache[key] = np.asarray(tree.predict_mean_many(self._all_inputs), dtype=np.float64)
        return self._cache[key]


def with_optimism(arrays: ModelArrays, optimistic: np.ndarray, value: float) -> ModelArrays:
    """The model with the state-actions in ``optimistic`` (bool (S, A)) worth ``value`` outright.

    R-MAX's optimism (section III): an unknown state-action is assumed to give the maximum
    reward forever, Rmax / (1 - gamma).  Such a row gets no continuing transitions, no
    termination and reward ``value``, so value iteration gives it exactly Q = value.
    """
    optimistic = np.asarray(optimistic, dtype=bool)
    if not optimistic.any():
        return arrays
    keep = sparse.diags((~optimistic).reshape(-1).astype(np.float64))
    rewards = np.where(optimistic, value, arrays.rewards)
    terminals = np.where(optimistic, 0.0, arrays.terminals)
    return ModelArrays((keep @ arrays.transitions).tocsr(), rewards, terminals)
