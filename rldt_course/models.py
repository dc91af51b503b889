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

from rldt_course.jit import leaf_njit, njit
from rldt_course.spaces import StateSpace
from rldt_course.tree_engine import mean_of_row, mean_outcomes
from rldt_course.tree_group import TreeGroup
from rldt_course.trees import C45Tree

_FLOAT64 = np.dtype(np.float64)


@dataclass(slots=True)  # (slots: made at every rebuild of the model, in half the time)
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
    changed_rows : numpy.ndarray of int, optional
        The rows of ``transitions`` that may differ from those of ``changed_from``, ascending.
    changed_from : scipy.sparse.csr_matrix, optional
        The transitions of the model's previous arrays, for a model that keeps account of what
        changed (None: it does not).  Such a model never modifies arrays it handed out, so a
        planner may resume from its last solve (``planning.ResumedValueIteration``).
    """

    transitions: sparse.csr_matrix
    rewards: np.ndarray
    terminals: np.ndarray
    changed_rows: np.ndarray | None = None
    changed_from: sparse.csr_matrix | None = None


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
        # Flat views of those counts (row s * A + a), which add() updates one Python number at a time:
        # a few times cheaper than numpy's 2-d indexing, and the same sums.
        self._visits = self.visits_.reshape(-1)
        self._reward_sums = self.reward_sums_.reshape(-1)
        self._terminal_counts = self.terminal_counts_.reshape(-1)
        # Counts of the transitions that continued the episode, one entry per distinct
        # (row s * A + a, s') pair in order of first appearance, in arrays that grow by doubling.
        self._entry_of: dict[tuple[int, int], int] = {}
        self._n_entries = 0
        self._rows = np.zeros(16, dtype=np.int64)
        self._columns = np.zeros(16, dtype=np.int64)
        self._counts = np.zeros(16, dtype=np.int64)
        # The CSR layout of those entries (row by row, next states ascending), kept between plans
        # and laid out again only when a new (s, a, s') pair arrived: R-MAX plans after most
        # episodes, and most of them brought no new pair.
        self._layout: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    def add(self, state: int, action: int, reward: float, next_state: int, terminated: bool) -> bool:
        """Record one experience (flat state indices); True if (s, a) just became known."""
        return self.count(state, action, float(reward), next_state, terminated) == self.known_threshold

    def count(self, state: int, action: int, reward: float, next_state: int, terminated: bool) -> int:
        """Record one experience (flat state indices, a Python float reward) as ``add`` does; (s, a)'s visits so far."""
        row = state * self.n_actions + action
        visits = int(self._visits[row]) + 1
        self._visits[row] = visits
        self._reward_sums[row] = float(self._reward_sums[row]) + reward
        if terminated:
            self._terminal_counts[row] += 1
        else:
            key = (row, next_state)
            entry = self._entry_of.get(key)
            if entry is None:
                entry = self._n_entries
                if entry == len(self._counts):
                    self._rows, self._columns, self._counts = (
                        np.concatenate([a, np.zeros_like(a)]) for a in (self._rows, self._columns, self._counts))
                self._entry_of[key] = entry
                self._rows[entry] = row
                self._columns[entry] = next_state
                self._n_entries = entry + 1
                self._layout = None
            self._counts[entry] += 1
        return visits

    def known(self) -> np.ndarray:
        """Boolean (S, A): which state-actions have at least ``known_threshold`` visits."""
        return self.visits_ >= self.known_threshold

    def next_state_counts(self, state: int, action: int) -> dict[int, int]:
        """How often each next state followed (s, a) without the episode ending."""
        row = state * self.n_actions + action
        return {column: int(self._counts[entry]) for (r, column), entry in self._entry_of.items() if r == row}

    def to_arrays(self) -> ModelArrays:
        """Maximum-likelihood estimates of P, R and termination for every visited state-action."""
        n_states, n_actions = self.visits_.shape
        indptr, indices, probabilities, rewards = self.planning_arrays()
        transitions = sparse.csr_matrix((probabilities, indices, indptr), shape=(n_states * n_actions, n_states))
        transitions.has_sorted_indices = True  # laid out so; scipy need not check it again
        return ModelArrays(transitions, rewards, self.terminal_counts_ / np.maximum(self.visits_, 1))

    def planning_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``to_arrays``' P as CSR arrays (indptr, indices, data) and its R (S, A), without building the
        scipy matrix or the termination probabilities, which R-MAX's planning does not need."""
        visits = np.maximum(self.visits_, 1)
        order, rows, indices, indptr = self._csr_layout()
        # The same divisions as count / visits entry by entry, only in CSR order.
        probabilities = self._counts[order].astype(np.float64) / visits.reshape(-1)[rows]
        return indptr, indices, probabilities, self.reward_sums_ / visits

    def _csr_layout(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(entry of each CSR position, its row, its next state, indptr): rows in turn, next states ascending.

        The layout scipy gives the counts as (row, next state) pairs (``csr_matrix((data, (rows,
        columns)))`` sorts each row's next states); indices int32 where they fit, as scipy keeps them.
        """
        if self._layout is None:
            n = self._n_entries
            rows, columns = self._rows[:n], self._columns[:n]
            n_rows = self.visits_.size
            order = np.lexsort((columns, rows))
            indptr = np.zeros(n_rows + 1, dtype=np.int64)
            np.cumsum(np.bincount(rows, minlength=n_rows), out=indptr[1:])
            indices = columns[order]
            if n < 2**31 and self.visits_.shape[0] < 2**31:
                indptr, indices = indptr.astype(np.int32), indices.astype(np.int32)
            self._layout = (order, rows[order], indices, indptr)
        return self._layout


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

    Notes
    -----
    ``add`` gives the experience to every tree; when they are all our ``C45Tree`` it does so in one
    compiled call for all of them (``tree_group.TreeGroup``: the same trees and flags as adding tree
    by tree).
    ``to_arrays`` keeps the model of every state-action and, after experiences were added, asks
    the trees that changed which state-actions' predictions changed (a ``C45Tree`` keeps the
    leaf of every state-action and knows which leaves changed: ``kept_routing``; another tree's
    predictions are compared), rebuilds eq. 3 only for those (usually a handful of the
    thousands), and makes only those rows of the continuing transitions again.  Each rebuilt row is
    computed exactly as a rebuild of the whole model would compute it, so the arrays are
    bit-identical to a model built from scratch.  While nothing in the model changed it returns
    the same ``ModelArrays`` object; what did not change in a new one (the rewards, the
    terminations, the layout of the transitions) is the same array as in the one before, so
    the arrays handed out are to be read, not modified.  A new one names the rows of the
    transitions it made again (``changed_rows``, against ``changed_from``), so that the planner
    need not look at the others.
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
        self._all_inputs = np.ascontiguousarray(np.column_stack([actions, np.repeat(states, n_actions, axis=0)]),
                                                dtype=np.float64)
        self._next_features = np.repeat(states, n_actions, axis=0)  # row -> its state's features
        # Flat index of a feature vector: sum_i x_i * strides[i] (row-major, as StateSpace.index).
        self._nvec = np.asarray(state_space.nvec, dtype=np.int64)
        self._strides = np.ones(state_space.n_features, dtype=np.int64)
        for i in range(state_space.n_features - 2, -1, -1):
            self._strides[i] = self._strides[i + 1] * self._nvec[i + 1]
        self._stale: set[str] = {"reward", "terminal", *(f"feature{i}" for i in range(state_space.n_features))}
        self._predictions: dict[str, object] = {}
        self._arrays: ModelArrays | None = None
        n_rows = len(self._all_inputs)
        # Eq. 3 per row before termination, padded: entries 0 .. _n_entries[row] - 1, by next state.
        self._columns = np.zeros((n_rows, 1), dtype=np.int64)
        self._probabilities = np.zeros((n_rows, 1))
        self._n_entries = np.zeros(n_rows, dtype=np.int64)
        self._empty_at_build = np.ones(state_space.n_features, dtype=bool)  # which trees had no experience
        self._feature_keys = [f"feature{i}" for i in range(state_space.n_features)]
        self._tree_keys = [*self._feature_keys, "reward", "terminal"]  # what a change of each tree makes stale
        self._stale_of: dict[int, tuple[str, ...]] = {}  # the same, for the trees of the bits set in an int (add)
        self._tree_group: TreeGroup | None = None  # the trees, when they are our C45Trees (made at the first add)
        # What eq. 3 takes from the feature trees (_eq3_arguments), while their outcomes and arrays stand.
        self._eq3_inputs: tuple | None = None
        self._pending = np.empty(n_rows, dtype=np.int64)  # scratch of _eq3_store: the rows it leaves
        self._pending_counts = np.empty(n_rows, dtype=np.int64)
        # Scratch of _eq3_store: one row's combinations being made, (next state, probability) twice.
        self._eq3_columns = np.empty((2, _EQ3_ROW_CAPACITY), dtype=np.int64)
        self._eq3_values = np.empty((2, _EQ3_ROW_CAPACITY))
        # The continuing transitions handed out last, as CSR arrays (never modified once handed out:
        # a changed model gets new arrays).  int32 indices where no row count can overflow them, as
        # scipy keeps them; a scipy matrix over such arrays neither scans nor copies them.
        index_dtype = np.int32 if n_rows * state_space.n_states < 2**31 else np.int64
        self._csr = (np.zeros(n_rows + 1, dtype=index_dtype), np.zeros(0, dtype=index_dtype), np.zeros(0))
        self._all_rows = np.arange(n_rows)
        self._n_states = state_space.n_states

    def add(self, state, action: int, reward: float, next_state, terminated: bool) -> bool:
        """Add one experience (feature tuples); True if any tree's predictions changed (the paper's CH)."""
        action, reward, terminated = int(action), float(reward), bool(terminated)
        trees = (*self.feature_trees_, self.reward_tree_, self.termination_tree_)
        # Our C4.5 trees take the experience together, in one compiled call (tree_group); others one by one.
        group = self._tree_group
        if group is None or group.trees != trees:
            group = self._tree_group = TreeGroup.of(trees)
        if group is not None:  # the common experience (states of Python ints): made in the call
            changed = group.add_transition_changes(action, state, next_state, reward, terminated,
                                                   self.relative_effects)
            if changed is not None:
                return self._added(changed)
        # x = <a, s_1..s_n> and the trees' outcomes made here
        x = (action, *state)
        n_features = len(self.feature_trees_)
        if self.relative_effects:
            targets = [int(next_state[i]) - int(state[i]) for i in range(n_features)]
        else:
            targets = [int(next_state[i]) for i in range(n_features)]
        outcomes = (*targets, reward, terminated)
        if group is not None:
            flags = group.add(x, outcomes)
        else:
            flags = [tree.add(x, y) for tree, y in zip(trees, outcomes)]
        return self._added(sum(1 << t for t, flag in enumerate(flags) if flag))

    def add_counted(self, state: tuple[int, ...], action: int, reward: float, next_state: tuple[int, ...],
                    terminated: bool, visits: np.ndarray, state_index: int) -> bool | None:
        """``add`` for a caller that checked the experience as ``TreeGroup.add_checked_transition`` says (RL-DT's
        observe), with ``visits[state_index, action]`` counted up in the trees' compiled call; None, with nothing
        added or counted, where the trees cannot take it so (not all ours, a first experience): then ``add``."""
        group = self._tree_group
        if group is None or group.trees != (*self.feature_trees_, self.reward_tree_, self.termination_tree_):
            return None
        changed = group.add_checked_transition(action, state, next_state, reward, terminated, self.relative_effects,
                                               visits, state_index, action)
        if changed is None:
            return None
        return self._added(changed)

    def _added(self, changed: int) -> bool:
        """After the trees' group added an experience: CH, with what the trees of the bits set in ``changed`` make
        stale (bit t for tree t, in ``_tree_keys``' order)."""
        self.n_experiences_ += 1
        if not changed:
            return False
        stale = self._stale_of.get(changed)
        if stale is None:
            stale = self._stale_of[changed] = tuple(key for t, key in enumerate(self._tree_keys) if changed >> t & 1)
        self._stale.update(stale)
        return True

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
        """The model of every state-action at once (eq. 3), rebuilt where the trees' predictions changed."""
        if not self._stale and self._arrays is not None:
            return self._arrays
        first = self._arrays is None
        rebuild_all = first  # eq. 3 for every row
        if not self.relative_effects:
            empty = self._empty_trees()
            if not np.array_equal(empty, self._empty_at_build):
                rebuild_all = True  # a tree's first experience: its outcomes are next values from now on
            self._empty_at_build = empty
        eq3_rows = None  # the rows where a feature prediction changed, ascending (None: nowhere)
        for key, tree in zip(self._feature_keys, self.feature_trees_):
            if key not in self._stale:
                continue
            old = self._predictions.get(key)
            outcomes, probabilities, changed_rows = self._feature_prediction(tree)
            self._predictions[key] = (outcomes, probabilities)
            if old is None or old[1] is not probabilities:
                self._eq3_inputs = None  # a new array of the tree's probabilities
            if rebuild_all:
                continue
            if old is None or (changed_rows is None and not _same_outcomes(old[0], outcomes)):
                rebuild_all = True  # a new outcome: compare nothing, rebuild everything
                continue
            if changed_rows is None:  # the tree cannot say which rows changed: compare them
                changed_rows = np.flatnonzero((old[1] != probabilities).any(axis=1))
            eq3_rows = changed_rows if eq3_rows is None else np.union1d(eq3_rows, changed_rows)
        old_terminals = self._predictions.get("terminal")
        old_rewards = self._predictions.get("reward")
        # New predictions equal to the old ones keep the old array, so that "the same array" means
        # "the same predictions" (and the agent's caches keyed on it stay valid).
        terminal_rows = None  # the rows where P(end | s, a) changed, ascending (None: nowhere)
        if "terminal" in self._stale:
            terminals, terminal_rows = self._mean_prediction(self.termination_tree_, old_terminals)
            self._predictions["terminal"] = terminals
        if "reward" in self._stale:
            self._predictions["reward"], _ = self._mean_prediction(self.reward_tree_, old_rewards)
        self._stale.clear()
        terminals, rewards = self._predictions["terminal"], self._predictions["reward"]
        at_once = False  # eq. 3 and the transitions of the rows rescale made in one pass (below)
        if rebuild_all:
            self._eq3_inputs = None
            self._feature_transitions(self._all_rows)
            rescale = self._all_rows
        elif terminal_rows is None and eq3_rows is not None and eq3_rows.size:  # the usual change
            rescale, at_once = eq3_rows, True
        else:
            rescale = eq3_rows if eq3_rows is not None else self._all_rows[:0]
            if rescale.size:
                self._feature_transitions(rescale)
            # The rows to scale by 1 - P(end) again: eq. 3 changed there, or the termination did.
            if terminal_rows is not None:
                rescale = terminal_rows if eq3_rows is None else np.union1d(eq3_rows, terminal_rows)
        if not (first or rescale.size or old_rewards is not rewards):
            return self._arrays  # the trees changed, their predictions did not
        n_states = self._n_states
        if at_once:
            transitions = self._transitions_of_rows(rescale, terminals)
        elif rescale.size:
            transitions = self._continuing_transitions(terminals, rescale)
        else:
            transitions = self._arrays.transitions
        # What did not change is handed over as the same array (the agent keys its caches on them).
        previous = self._arrays
        self._arrays = ModelArrays(
            transitions,
            rewards.reshape(n_states, self.n_actions) if first or old_rewards is not rewards else previous.rewards,
            terminals.reshape(n_states, self.n_actions) if first or old_terminals is not terminals else previous.terminals,
            changed_rows=None if first else rescale,
            changed_from=None if first else previous.transitions,
        )
        return self._arrays

    def _continuing_transitions(self, terminals: np.ndarray, rows: np.ndarray) -> sparse.csr_matrix:
        """Continuing transitions: eq. 3's distribution scaled by the chance the episode goes on (for ``rows``).

        The other rows keep their entries.  Rows that always end the episode lead nowhere: their
        zeros are left out.  New arrays every time (``_updated_csr``): the matrices handed out
        before stay as they were.
        """
        indptr, indices, data = _updated_csr(*self._csr, rows, self._columns, self._probabilities, self._n_entries,
                                             terminals)
        self._csr = (indptr, indices, data)
        return _csr_matrix(data, indices, indptr, (len(self._columns), self._n_states))

    def _transitions_of_rows(self, rows: np.ndarray, terminals: np.ndarray) -> sparse.csr_matrix:
        """``_feature_transitions(rows)`` then ``_continuing_transitions(terminals, rows)``, in one compiled call
        (``_eq3_and_csr``) unless rows are pending (too wide for the compiled pass or the padded rows)."""
        changes, offsets, absolute, probabilities = self._eq3_arguments()
        indptr, indices, data = self._csr
        new_data = np.empty(len(data))
        n_pending, in_place = _eq3_and_csr(
            rows, self._next_features, absolute, changes, offsets, probabilities, self._nvec, self._strides,
            self._columns, self._probabilities, self._n_entries, self._pending, self._pending_counts,
            self._eq3_columns, self._eq3_values, indptr, indices, data, terminals, new_data)
        if n_pending:
            self._store_pending(rows, n_pending)
        if not in_place:  # rows pending, or rows with other next states: the general update
            return self._continuing_transitions(terminals, rows)
        self._csr = (indptr, indices, new_data)
        return _csr_matrix(new_data, indices, indptr, (len(self._columns), self._n_states))

    def _eq3_arguments(self) -> tuple:
        """What eq. 3 takes from the feature trees: (outcomes one after the other, where each tree's begin,
        which trees' outcomes are next values, each tree's probabilities of every row)."""
        if self._eq3_inputs is None:
            predictions = [self._predictions[key] for key in self._feature_keys]
            changes = np.concatenate([np.asarray(p[0], dtype=np.int64) for p in predictions])
            offsets = np.cumsum([0] + [len(p[0]) for p in predictions]).astype(np.int64)
            # Where tree i's outcome is the next value itself (the ablation, once the tree has
            # experience), eq. 3 adds it to 0 instead of x_i (``_origins``).
            absolute = ~self._empty_trees() if not self.relative_effects else np.zeros(len(predictions), dtype=bool)
            self._eq3_inputs = (changes, offsets, absolute, tuple(p[1] for p in predictions))
        return self._eq3_inputs

    def _feature_transitions(self, rows: np.ndarray) -> None:
        """Eq. 3 for the state-actions ``rows``: P(s' | s, a) from the feature trees, before termination.

        Every row starts at its own state with probability 1, then each feature's change is
        applied in turn (product over features); changes that clip to the same next state add up.
        Compiled (``_eq3_store``) for rows of up to 16 combinations, in numpy and scipy
        (``_eq3_rows_sparse``) for bigger ones; both give the same numbers bit for bit.
        """
        changes, offsets, absolute, probabilities = self._eq3_arguments()
        n_pending = _eq3_store(rows, self._next_features, absolute, changes, offsets, probabilities, self._nvec,
                               self._strides, self._columns, self._probabilities, self._n_entries, self._pending,
                               self._pending_counts, self._eq3_columns, self._eq3_values)
        if n_pending:
            self._store_pending(rows, n_pending)

    def _store_pending(self, rows: np.ndarray, n_pending: int) -> None:
        """Eq. 3 for the rows ``_eq3_store`` left pending (``_pending[:n_pending]``, positions in ``rows``): rows
        wider than the padded storage (widened for them), or with more combinations than the compiled pass takes."""
        changes, offsets, absolute, probabilities = self._eq3_arguments()
        pending, pending_counts = self._pending[:n_pending], self._pending_counts[:n_pending]
        small, big = rows[pending[pending_counts >= 0]], rows[pending[pending_counts < 0]]
        width = int(pending_counts.max())
        if big.size:
            big_counts, big_indptr, big_columns, big_values = self._eq3_rows_sparse(big)
            width = max(width, int(big_counts.max()))
        if width > self._columns.shape[1]:
            width = max(width, 2 * self._columns.shape[1])
            self._columns = _widened(self._columns, width)
            self._probabilities = _widened(self._probabilities, width)
        if small.size:
            _eq3_store(small, self._next_features, absolute, changes, offsets, probabilities, self._nvec,
                       self._strides, self._columns, self._probabilities, self._n_entries, pending, pending_counts,
                       self._eq3_columns, self._eq3_values)
        if big.size:
            self._columns[big] = 0
            self._probabilities[big] = 0.0
            row_of_entry = np.repeat(big, big_counts)
            position = np.arange(len(big_columns)) - np.repeat(big_indptr[:-1], big_counts)
            self._columns[row_of_entry, position] = big_columns
            self._probabilities[row_of_entry, position] = big_values
            self._n_entries[big] = big_counts

    def _eq3_rows_sparse(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Eq. 3 for ``rows`` with numpy and scipy: (entries per row, indptr, next states, probabilities)."""
        local = np.arange(len(rows))
        next_features = self._next_features[rows]
        origins = self._origins(next_features)
        probabilities = np.ones(len(rows))
        for i in range(self.state_space.n_features):
            changes, change_probabilities = self._predictions[f"feature{i}"]
            change_probabilities = change_probabilities[rows]
            new_rows, new_features, new_probabilities = [], [], []
            for k, change in enumerate(changes):
                p_change = change_probabilities[local, k] * probabilities
                keep = p_change > 0.0
                if not np.any(keep):
                    continue
                moved = next_features[keep].copy()
                moved[:, i] = np.clip(origins[local[keep], i] + int(change), 0, self.state_space.nvec[i] - 1)
                new_rows.append(local[keep])
                new_features.append(moved)
                new_probabilities.append(p_change[keep])
            local = np.concatenate(new_rows)
            next_features = np.concatenate(new_features)
            probabilities = np.concatenate(new_probabilities)  # eq. 3: product over features
        columns = np.ravel_multi_index(next_features.T, self.state_space.nvec)
        matrix = sparse.csr_matrix((probabilities, (local, columns)), shape=(len(rows), self.state_space.n_states))
        matrix.sum_duplicates()
        return np.diff(matrix.indptr), matrix.indptr, matrix.indices, matrix.data

    def _origins(self, features):
        """What feature tree i's outcome is added to in eq. 3, for the feature rows ``features``.

        x_i itself when the trees predict the *relative* change x_i' - x_i (section IV), and for a
        tree without experiences, which predicts "no change" (outcome 0); 0 in the ablation where
        a tree predicts the next value x_i' itself.
        """
        if self.relative_effects:
            return features
        return np.where(self._empty_trees(), features, 0)

    def _empty_trees(self) -> np.ndarray:
        return np.array([tree.n_experiences_ == 0 for tree in self.feature_trees_])

    def _feature_prediction(self, tree) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(outcomes, probabilities of every state-action, the rows that changed, ascending, or None: unknown)."""
        if tree.n_experiences_ == 0:  # nothing seen yet: predict no change
            return np.array([0]), np.ones((len(self._all_inputs), 1)), None
        if isinstance(tree, C45Tree):  # keeps the routing of the state-actions while the tree's structure stands
            return tree._predict_all(self._all_inputs)
        outcomes, probabilities = tree.predict_many(self._all_inputs)
        return np.asarray(outcomes), np.ascontiguousarray(probabilities, dtype=np.float64), None

    def _mean_prediction(self, tree, old: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
        """The tree's mean outcome for every state-action, and the rows where it differs from ``old``, ascending.

        ``old`` itself (and rows None) where no row differs: the same array means the same predictions.
        """
        if tree.n_experiences_ == 0:
            means = np.zeros(len(self._all_inputs))
        elif isinstance(tree, C45Tree):
            outcomes, probabilities, changed = tree._predict_all(self._all_inputs)
            if outcomes.dtype.kind not in "biuf":  # not all numbers: the tree's own error says so
                tree._require_numeric_outcomes()
            if old is not None and changed is not None:
                # A row's mean follows from its distribution alone (tree_engine.mean_outcomes, as
                # predict_mean_many computes it): only the rows whose distribution changed can differ.
                if not changed.size:
                    return old, None
                values = outcomes if outcomes.dtype == _FLOAT64 else outcomes.astype(np.float64)
                rows, means = _changed_means(probabilities, values, changed, old)
                if not rows.size:
                    return old, None
                return means, rows
            means = mean_outcomes(probabilities, outcomes.astype(np.float64))
        else:
            means = np.asarray(tree.predict_mean_many(self._all_inputs), dtype=np.float64)
        if old is None:
            return means, None
        rows = np.flatnonzero(old != means)
        if not rows.size:
            return old, None
        return means, rows


@njit
def _changed_means(probabilities, values, rows, old):  # pragma: no cover
    """Of ``rows``, those whose mean outcome (``tree_engine.mean_outcomes``) differs from ``old``, and the means of
    every row: a copy of ``old`` with those rows' new means (``old`` itself where none differs)."""
    differ = np.empty(rows.shape[0], dtype=np.int64)
    new_means = np.empty(rows.shape[0])
    n = 0
    for i in range(rows.shape[0]):
        row = rows[i]
        total = mean_of_row(probabilities, row, values)
        if total != old[row]:
            differ[n] = row
            new_means[n] = total
            n += 1
    if n == 0:
        return differ[:0], old
    means = old.copy()
    for i in range(n):
        means[differ[i]] = new_means[i]
    return differ[:n], means


# Rows of eq. 3 with at most this many (change_1, ..., change_n) combinations are built compiled.  Up
# to 16 entries, sorting them by next state with a stable insertion sort puts equal next states in
# the order scipy's sort (std::sort: insertion sort below 17 elements) leaves them, so their sums
# are bit-identical; bigger rows go through scipy itself.
_EQ3_ROW_CAPACITY = 16


@njit
def _eq3_store(rows, features, absolute, changes, offsets, probabilities, nvec, strides, out_columns,
               out_probabilities, out_n_entries, pending, pending_counts, column_scratch,
               value_scratch):  # pragma: no cover
    """Eq. 3 for the state-actions ``rows``, stored in the model's padded rows; returns how many rows are pending.

    A row's entries (next state, probability) are sorted by next state, with zeros past them.
    Feature i's outcome k (``changes[offsets[i] + k]``, probability ``probabilities[i][row, k]``)
    moves x_i to x_i + change (to the change itself where ``absolute[i]``), kept inside the space.
    A row with more than ``_EQ3_ROW_CAPACITY`` combinations (``pending_counts`` -1) or more
    entries than the padded rows hold (``pending_counts`` its entries) is left as it was and its
    position in ``rows`` put in ``pending``.  ``column_scratch`` and ``value_scratch`` (2, ``_EQ3_ROW_CAPACITY``)
    hold a row's combinations as they are made (it allocates nothing: ``_eq3_and_csr`` has no reference counting).
    """
    capacity = _EQ3_ROW_CAPACITY
    width = out_columns.shape[1]
    columns, new_columns = column_scratch[0], column_scratch[1]
    values, new_values = value_scratch[0], value_scratch[1]
    n_features = features.shape[1]
    n_pending = 0
    for t in range(rows.shape[0]):
        row = rows[t]
        base = 0
        for i in range(n_features):
            base += features[row, i] * strides[i]
        columns[0] = base
        values[0] = 1.0
        count = 1
        overflow = False
        for i in range(n_features):
            feature_probabilities = probabilities[i]
            origin = 0 if absolute[i] else features[row, i]
            n_new = 0
            for k in range(offsets[i], offsets[i + 1]):
                value = min(max(origin + changes[k], 0), nvec[i] - 1)  # stay inside the space
                shift = (value - features[row, i]) * strides[i]
                p_change = feature_probabilities[row, k - offsets[i]]
                for e in range(count):
                    p = p_change * values[e]
                    if p > 0.0:
                        if n_new == capacity:
                            overflow = True
                            break
                        new_columns[n_new] = columns[e] + shift
                        new_values[n_new] = p
                        n_new += 1
                if overflow:
                    break
            if overflow:
                break
            for e in range(n_new):
                columns[e] = new_columns[e]
                values[e] = new_values[e]
            count = n_new
        if overflow:
            pending[n_pending] = t
            pending_counts[n_pending] = -1
            n_pending += 1
            continue
        for a in range(1, count):  # stable insertion sort by next state
            column, value = columns[a], values[a]
            b = a - 1
            while b >= 0 and columns[b] > column:
                columns[b + 1] = columns[b]
                values[b + 1] = values[b]
                b -= 1
            columns[b + 1] = column
            values[b + 1] = value
        n_out = 0
        e = 0
        while e < count:  # equal next states add up, in order
            column, total = columns[e], values[e]
            e += 1
            while e < count and columns[e] == column:
                total += values[e]
                e += 1
            new_columns[n_out] = column
            new_values[n_out] = total
            n_out += 1
        if n_out > width:
            pending[n_pending] = t
            pending_counts[n_pending] = n_out
            n_pending += 1
            continue
        for j in range(width):
            if j < n_out:
                out_columns[row, j] = new_columns[j]
                out_probabilities[row, j] = new_values[j]
            else:
                out_columns[row, j] = 0
                out_probabilities[row, j] = 0.0
        out_n_entries[row] = n_out
    return n_pending


@leaf_njit  # (no reference counting: the count numba takes on each of its twenty arrays cost more than its work)
def _eq3_and_csr(rows, features, absolute, changes, offsets, probabilities, nvec, strides, out_columns,
                 out_probabilities, out_n_entries, pending, pending_counts, column_scratch, value_scratch, indptr,
                 indices, data, terminals, new_data):  # pragma: no cover
    """``_eq3_store``, then the continuing transitions' data with the same rows made again, in ``new_data``,
    where that keeps the layout: (rows pending, whether ``new_data`` is the new data).

    The usual change keeps every row's next states (``indptr`` and ``indices`` stay; scipy's
    matrix takes them as they are), and arrays made here cost more to hand back than to fill.
    With rows pending, or a row whose next states changed, ``new_data`` is not filled (False):
    ``_updated_csr`` makes the arrays.
    """
    n_pending = _eq3_store(rows, features, absolute, changes, offsets, probabilities, nvec, strides, out_columns,
                           out_probabilities, out_n_entries, pending, pending_counts, column_scratch, value_scratch)
    if n_pending:
        return n_pending, False
    for t in range(rows.shape[0]):  # the same next states in every row made again?
        row = rows[t]
        scale = 1.0 - terminals[row]
        at, end = indptr[row], indptr[row + 1]
        for j in range(out_n_entries[row]):
            if out_probabilities[row, j] * scale != 0.0:
                if at == end or indices[at] != out_columns[row, j]:
                    return 0, False
                at += 1
        if at != end:
            return 0, False
    for j in range(data.shape[0]):  # (a loop: a slice assignment may copy through a temporary, an allocation)
        new_data[j] = data[j]
    for t in range(rows.shape[0]):  # as _updated_csr writes them
        row = rows[t]
        scale = 1.0 - terminals[row]
        at = indptr[row]
        for j in range(out_n_entries[row]):
            value = out_probabilities[row, j] * scale
            if value != 0.0:
                new_data[at] = value
                at += 1
    return 0, True


@njit
def _updated_csr(indptr, indices, data, rows, columns, probabilities, n_entries, terminals):  # pragma: no cover
    """CSR arrays of the continuing transitions with the rows ``rows`` (ascending) made again; the inputs stay untouched.

    Row ``row`` becomes its padded entries (``columns``, ``probabilities``, ``n_entries``) times
    1 - P(end | row), its zeros left out, in their order; every other row keeps its entries.
    When every such row keeps its number of entries the layout stays: ``indptr`` (and
    ``indices`` when no next state changed) are returned themselves, the rest is copied.
    """
    n_rows = indptr.shape[0] - 1
    n_changed = rows.shape[0]
    same_layout = True
    delta = 0
    for t in range(n_changed):
        row = rows[t]
        scale = 1.0 - terminals[row]
        kept = 0
        for j in range(n_entries[row]):
            if probabilities[row, j] * scale != 0.0:
                kept += 1
        old = indptr[row + 1] - indptr[row]
        if kept != old:
            same_layout = False
        delta += kept - old
    if same_layout:
        new_data = data.copy()
        new_indices = indices  # shared until a next state differs
        copied = False
        for t in range(n_changed):
            row = rows[t]
            scale = 1.0 - terminals[row]
            at = indptr[row]
            for j in range(n_entries[row]):
                value = probabilities[row, j] * scale
                if value != 0.0:
                    new_data[at] = value
                    if new_indices[at] != columns[row, j]:
                        if not copied:
                            new_indices = indices.copy()
                            copied = True
                        new_indices[at] = columns[row, j]
                    at += 1
        return indptr, new_indices, new_data
    n_entries_total = indptr[n_rows] + delta
    new_indptr = np.empty_like(indptr)
    new_indices = np.empty(n_entries_total, dtype=indices.dtype)
    new_data = np.empty(n_entries_total)
    new_indptr[0] = 0
    shift = 0  # how far the entries after the rows made so far moved
    done = 0  # rows before this one are in place
    for t in range(n_changed + 1):
        row = rows[t] if t < n_changed else n_rows
        # The unchanged rows done .. row - 1, in one block.  (Entry by entry: a slice is a view, counted (a
        # reference taken and dropped) each time it is made, four times a changed row.)
        for j in range(indptr[done], indptr[row]):
            new_indices[j + shift] = indices[j]
            new_data[j + shift] = data[j]
        for r in range(done + 1, row + 1):
            new_indptr[r] = indptr[r] + shift
        if t == n_changed:
            break
        scale = 1.0 - terminals[row]
        at = new_indptr[row]
        for j in range(n_entries[row]):
            value = probabilities[row, j] * scale
            if value != 0.0:
                new_indices[at] = columns[row, j]
                new_data[at] = value
                at += 1
        new_indptr[row + 1] = at
        shift = at - indptr[row + 1]
        done = row + 1
    return new_indptr, new_indices, new_data


# How scipy lays out a CSR matrix it built from (data, indices, indptr) without copying them: its
# ``maxprint``, learned on the first call of ``_csr_matrix`` (None: not yet; False: scipy lays a matrix
# out another way, so its constructor is used).
_CSR_MAXPRINT: int | bool | None = None
_CSR, _new_object = sparse.csr_matrix, object.__new__  # (what csr_matrix's __new__ is, checked there)


def _csr_matrix(data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, shape: tuple[int, int]) -> sparse.csr_matrix:
    """``scipy.sparse.csr_matrix((data, indices, indptr), shape)`` for arrays already in canonical CSR form.

    scipy's constructor checks the arrays' types, lengths and index range, about 20 us a call,
    more than the incremental rebuild of the rows; RL-DT's model makes a matrix on most steps from
    arrays it laid out itself.  The matrix is made as the constructor leaves one (the same
    attributes, the arrays taken as they are); if scipy's constructor lays a matrix out in any
    other way (another scipy version), the constructor is used.  (The attributes are set one by
    one: a whole ``__dict__`` given to a new object cost four times as much.)
    """
    global _CSR_MAXPRINT
    if _CSR_MAXPRINT is None:
        matrix = sparse.csr_matrix((data, indices, indptr), shape=shape)
        attributes = dict(matrix.__dict__)
        given = {"data": data, "indices": indices, "indptr": indptr}
        taken = all(attributes.get(name) is array or getattr(attributes.get(name), "base", None) is array
                    for name, array in given.items())  # the arrays themselves or views of them, not copies
        plain = type(matrix).__setattr__ is object.__setattr__ and type(matrix).__new__ is object.__new__
        if set(attributes) == {"_shape", "maxprint", *given} and taken and attributes["_shape"] == shape and plain:
            _CSR_MAXPRINT = attributes["maxprint"]
        else:
            _CSR_MAXPRINT = False
        return matrix
    if _CSR_MAXPRINT is False:
        return sparse.csr_matrix((data, indices, indptr), shape=shape)
    matrix = _new_object(_CSR)
    matrix._shape = shape  # (in the order scipy's constructor sets them today; any order gives the same matrix)
    matrix.maxprint = _CSR_MAXPRINT
    matrix.indices = indices
    matrix.indptr = indptr
    matrix.data = data
    return matrix


def _same_outcomes(old: np.ndarray, new: np.ndarray) -> bool:
    """``numpy.array_equal(old, new)`` for a tree's outcomes, in plain Python for the usual few integers."""
    if old.dtype.kind in "iub" and new.dtype.kind in "iub":
        return old.shape == new.shape and old.tolist() == new.tolist()
    return bool(np.array_equal(old, new))


def _widened(array: np.ndarray, width: int) -> np.ndarray:
    wider = np.zeros((array.shape[0], width), dtype=array.dtype)
    wider[:, : array.shape[1]] = array
    return wider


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
