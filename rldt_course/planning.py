"""Exact value iteration on a (learned) model: the paper's eqs. 1 and 2 (section III).

A model is given as

- ``transitions``: P(s' | s, a) for the transitions that *continue* the episode, either a
  dense array of shape (S, A, S) or a sparse matrix of shape (S * A, S) whose row
  ``s * A + a`` holds the distribution over s'.  A row may sum to less than 1: the missing
  mass is the probability that the episode ends (a terminal transition has no future value);
- ``rewards``: R(s, a), shape (S, A);
- optionally ``terminals``: the probability that (s, a) ends the episode, shape (S, A), for
  models that keep the termination apart (RL-DT's termination tree does).  The continuing
  part of the transitions is then scaled by ``1 - terminals``.

Value iteration repeats the Bellman backup of eq. 1,

    Q(s, a) <- R(s, a) + gamma * sum_s' P(s' | s, a) max_a' Q(s', a'),

until the largest change is below ``tolerance``, and the greedy policy is eq. 2,
pi(s) = argmax_a Q(s, a).

The sweeps are synchronous (Jacobi): every Q(s, a) of a sweep is computed from the previous
sweep's values.  They run compiled (numba, ``bellman_sweeps``), in the same order of operations
as ``R + gamma * (P @ V)`` with scipy, so the values are bit-identical to that.  A sweep skips
only backups that would give bit for bit the value they have (rows whose successors' values did
not move, rows that are fixed or end the episode), so the number of sweeps is that of full sweeps too.

``ResumedValueIteration`` is the planner RL-DT keeps between steps: it remembers the state values
its last sweep read, so that after a change to a few rows of the model even the first sweep
recomputes only those rows and the rows leading to states whose value moved since.  The same
numbers again, bit for bit, in the same number of sweeps.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sparse

from rldt_course.jit import leaf_njit, njit

# Section IV: "exact value iteration with a discount factor gamma = 0.99".
GAMMA = 0.99
# Value iteration gives up (an error) after this many sweeps without reaching its tolerance.
MAX_SWEEPS = 100_000


def value_iteration(
    transitions,
    rewards: np.ndarray,
    terminals: np.ndarray | None = None,
    *,
    gamma: float = GAMMA,
    tolerance: float = 1e-6,
    max_iterations: int = MAX_SWEEPS,
    initial_q: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Solve eq. 1 for Q* on a model and return Q* with its greedy policy (eq. 2).

    Parameters
    ----------
    transitions : numpy.ndarray of shape (S, A, S) or scipy.sparse matrix of shape (S * A, S)
        P(s' | s, a) of the transitions that continue the episode (rows may sum to < 1:
        the rest is the chance that the episode ends there).
    rewards : numpy.ndarray of shape (S, A)
        R(s, a), the expected one-step reward.
    terminals : numpy.ndarray of shape (S, A), optional
        Probability that taking a in s ends the episode; scales the continuing transitions
        by ``1 - terminals``.
    gamma : float
        Discount factor, 0 <= gamma < 1 (default 0.99, section IV).
    tolerance : float
        Stop when no Q value changed by more than this in one sweep.
    max_iterations : int
        Give up (with a RuntimeError) after this many sweeps.
    initial_q : numpy.ndarray of shape (S, A), optional
        Starting values (warm start from the previous solution of a model that changed a little).

    Returns
    -------
    q : numpy.ndarray of shape (S, A)
        The action values Q*(s, a).
    policy : numpy.ndarray of shape (S,)
        The greedy action argmax_a Q*(s, a) (the lowest action among ties).
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    if rewards.ndim != 2:
        raise ValueError(f"rewards must have shape (S, A), got {rewards.shape}")
    n_states, n_actions = rewards.shape
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma={gamma} is outside [0, 1): value iteration needs a discount below 1")

    matrix = _continuing_matrix(transitions, n_states, n_actions)
    if terminals is not None:
        terminals = np.asarray(terminals, dtype=np.float64)
        if terminals.shape != (n_states, n_actions):
            raise ValueError(f"terminals must have shape {(n_states, n_actions)}, got {terminals.shape}")
        matrix = sparse.diags(1.0 - terminals.reshape(-1)) @ matrix
    matrix = matrix.tocsr()

    if initial_q is not None:
        initial_q = np.asarray(initial_q, dtype=np.float64)
        if initial_q.shape != (n_states, n_actions):
            raise ValueError(f"initial_q must have shape {(n_states, n_actions)}, got {initial_q.shape}")
    q = solve(matrix, rewards, gamma=gamma, tolerance=tolerance, max_iterations=max_iterations, initial_q=initial_q)
    return q, greedy_policy(q)


def solve(
    matrix: sparse.csr_matrix,
    rewards: np.ndarray,
    *,
    gamma: float = GAMMA,
    tolerance: float = 1e-6,
    max_iterations: int = MAX_SWEEPS,
    initial_q: np.ndarray | None = None,
    optimistic: np.ndarray | None = None,
    optimistic_value: float = 0.0,
) -> np.ndarray:
    """Value iteration on a model already in shape, unchecked (the agents' inner loop): Q of shape (S, A).

    ``matrix`` is the (S * A, S) CSR matrix of continuing transitions, ``rewards`` (S, A).  The
    state-actions in ``optimistic`` (bool (S, A), optional) are worth ``optimistic_value``
    outright, as R-MAX's optimism makes them (``models.with_optimism``) without building that
    model.  See ``value_iteration`` for the rest.
    """
    return solve_arrays(matrix.indptr, matrix.indices, matrix.data, rewards, gamma=gamma, tolerance=tolerance,
                        max_iterations=max_iterations, initial_q=initial_q, optimistic=optimistic,
                        optimistic_value=optimistic_value)


def solve_arrays(
    indptr: np.ndarray,
    indices: np.ndarray,
    data: np.ndarray,
    rewards: np.ndarray,
    *,
    gamma: float = GAMMA,
    tolerance: float = 1e-6,
    max_iterations: int = MAX_SWEEPS,
    initial_q: np.ndarray | None = None,
    optimistic: np.ndarray | None = None,
    optimistic_value: float = 0.0,
) -> np.ndarray:
    """``solve`` on the (S * A, S) matrix given as its CSR arrays (rows in order), without a scipy matrix."""
    n_states, n_actions = rewards.shape
    q = np.zeros(n_states * n_actions) if initial_q is None else np.array(initial_q, dtype=np.float64).reshape(-1)
    fixed = np.zeros(0, dtype=np.bool_) if optimistic is None else np.ascontiguousarray(optimistic, dtype=np.bool_).reshape(-1)
    sweeps = bellman_sweeps(indptr, indices, data, np.ascontiguousarray(rewards, dtype=np.float64).reshape(-1),
                            n_actions, float(gamma), float(tolerance), int(max_iterations), q, fixed, float(optimistic_value))
    if sweeps > max_iterations:
        raise _not_converged(tolerance, max_iterations)
    return q.reshape(n_states, n_actions)


def _not_converged(tolerance: float, max_iterations: int) -> RuntimeError:
    """The error of a value iteration that ran out of sweeps (``solve``, ``ResumedValueIteration``)."""
    return RuntimeError(
        f"value iteration did not converge to {tolerance} in {max_iterations} sweeps: "
        "raise max_iterations or tolerance, or check that transition rows sum to at most 1"
    )


class ResumedValueIteration:
    """COMPUTE-VALUES' value iteration (eq. 1) that goes on from where its last solve stopped.

    RL-DT plans after most steps on a model that changed in a row or two since the last plan,
    warm-started from the last Q.  Full Jacobi sweeps (``solve``) spend their first sweep
    recomputing every state-action although almost none can move: a state-action's backup
    reads only its own row of the model and the values V(s') = max_a' Q(s', a') of its
    successors.  This planner remembers the state values its last sweep read, so the first
    sweep of the next solve recomputes only

    - the rows of the model that changed (``changed_rows``, the rewards, the fixed mask),
    - and the rows leading to a state whose value V(s) differs from the one the last sweep read,

    and every later sweep only the rows leading to a state whose value moved (all rows that
    have successors, where many moved).  Every other row would get bit for bit the value it
    has, so the values, each sweep's largest change and the number of sweeps are exactly those
    of full sweeps from the same warm start (``solve``).  The index of predecessors (which rows
    lead to each state) is kept between solves and updated with the changed rows.

    Parameters
    ----------
    n_states, n_actions : int
        The shape of the models solved, (S * A, S) transitions and (S, A) rewards.
    """

    def __init__(self, n_states: int, n_actions: int):
        n_rows = n_states * n_actions
        self.n_states, self.n_actions = int(n_states), int(n_actions)
        self.sweeps_ = 0  # how many sweeps the last solve took
        self._transitions = None  # the continuing transitions last solved (None: nothing solved yet)
        self._rewards_given = None  # the rewards array last solved
        self._gamma = None
        self._shapes = (n_rows, self.n_states), (self.n_states, self.n_actions)  # of the transitions and rewards
        # The Q the last solve returned (read-only, see finish), and the planner's own writeable view of its rows in
        # the sweeps' order, made before it was handed out read-only.
        self.returned = None
        self.returned_rows = None
        self._rewards_rows = None  # the rewards last solved in the sweeps' order, if that is a view of them
        # (The compiled sweeps take these arrays at each call, which costs ~100 ns an array: those of one
        # length and type are rows of one array.)
        self._kept = np.zeros((2, n_rows))  # [0] Q after the last solve, row s * A + a; [1] the rewards it solved
        self._values = np.zeros(n_states)  # the V(s') its last sweep read
        self._fixed = np.zeros(n_rows, dtype=np.bool_)  # the fixed mask last solved
        self._fixed_value = np.zeros(1)  # the fixed rows' value last solved
        # counters: [0] 1 while the above describe a finished solve, [1] how many states are pending (their
        # V differs from what the last sweep read, in _pending), [2] extra index entries, [3] 1 when the
        # live rows must be listed again, [4] how many there are, [5] how many rows are fixed, [6] the last stamp.
        self._counters = np.zeros(7, dtype=np.int64)
        # Lists of states: [0] the pending states, [1] the head of each state's added predecessors (-1: none),
        # [2] a sweep's states whose value moved (scratch), [3] stamps: which states a list holds already
        # (those whose stamp is the list's, counters[6]).
        self._state_lists = np.zeros((4, n_states), dtype=np.int64)
        self._state_lists[1] = -1
        # Lists of rows: [0] the live rows (with successors, not fixed), [1] the rows a sweep recomputes
        # (scratch), [2] stamps as for the states, [3] the state of each row (a lookup: cheaper than dividing).
        self._row_lists = np.zeros((4, n_rows), dtype=np.int64)
        self._row_lists[3] = np.arange(n_rows, dtype=np.int64) // n_actions
        # The predecessors of each state t (rows with P(t | row) > 0, perhaps more: rows that no
        # longer lead there are harmless, they recompute to the value they have): the rows of
        # _predecessors[_first[t] .. _first[t + 1] - 1] as built, then those added since in a list
        # per state (its head in _state_lists[1], then _additions: [0] the next entry, [1] the row),
        # until the index is built again.
        self._first = np.zeros(n_states + 1, dtype=np.int64)
        self._predecessors = np.zeros(0, dtype=np.int64)
        self._additions = np.empty((2, max(64, n_rows // 4)), dtype=np.int64)
        self._list_sweep_arrays()

    # A copy or a pickle holds copies of the arrays: the views of them are made again, of the copies (a copied view
    # shares nothing with the copy of its base).  The Q returned comes back writeable, so it is compared again.
    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.update(returned_rows=None, _rewards_rows=None, sweep_arrays=None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.returned_rows = None if self.returned is None else self.returned.reshape(-1)
        self._list_sweep_arrays()

    def _list_sweep_arrays(self) -> None:
        """``sweep_arrays``: what the sweeps keep between solves, in the order ``_resumed_sweeps`` takes it (after
        ``q_out``), listed once rather than at each solve."""
        self.sweep_arrays = (self._kept, self._values, self._fixed, self._fixed_value, self._counters,
                             self._state_lists, self._row_lists, self._first, self._predecessors, self._additions)

    def solve(self, transitions: sparse.csr_matrix, rewards: np.ndarray, *, gamma: float = GAMMA,
              tolerance: float = 1e-6, max_iterations: int = MAX_SWEEPS, initial_q: np.ndarray | None = None,
              optimistic: np.ndarray | None = None, optimistic_value: float = 0.0,
              changed_rows: np.ndarray | None = None, changed_from: sparse.csr_matrix | None = None) -> np.ndarray:
        """``solve(transitions, rewards, ...)``, bit for bit, resumed from the last solve where it can be: Q (S, A).

        ``changed_rows`` (int) are the rows of ``transitions`` that may differ from
        those of ``changed_from``.  A model that keeps that account (``changed_from`` not None)
        also promises that a matrix it handed out is never modified: given again, it is taken as
        unchanged, and so are the rewards last solved.  Without ``changed_from``, or when it is not
        the matrix last solved, every row counts as changed.  Other rewards and ``optimistic`` are
        compared with the last solve's, bit for bit.
        A warm start other than the last solve's Q starts afresh.  Returns a new array, read-only: the
        values it holds are the next solve's warm start, read without a copy or a comparison while they
        cannot have been changed.  Copy it (``q.copy()``) to change values; an array made writeable
        again is compared with what the planner returned, bit for bit, when it is given back.
        """
        if transitions.shape != self._shapes[0] or rewards.shape != self._shapes[1]:
            raise ValueError(f"the planner solves models of {self.n_states} states and {self.n_actions} actions: "
                             f"got transitions {transitions.shape} and rewards {rewards.shape}")
        rewards_rows, initial, changed, how = self.prepare(transitions, rewards, gamma, initial_q, changed_rows,
                                                           changed_from)
        fixed = _NO_FIXED if optimistic is None else np.ascontiguousarray(optimistic, dtype=np.bool_).reshape(-1)
        q = np.empty((self.n_states, self.n_actions))
        self._transitions = self._rewards_given = None  # until the sweeps are done
        sweeps = _resumed_sweeps(
            transitions.indptr, transitions.indices, transitions.data, rewards_rows,
            fixed, float(optimistic_value), float(gamma), float(tolerance), int(max_iterations), initial, changed, how,
            q, *self.sweep_arrays)
        return self.finish(transitions, rewards, gamma, rewards_rows, q, sweeps, changed_rows, tolerance,
                           max_iterations)

    # ``solve`` in two halves around the compiled sweeps, for a caller that runs ``_resumed_sweeps`` inside its own
    # compiled code (RL-DT's act: CHECK-POLICY's search and the solve in one call) and may not solve at all.

    def prepare(self, transitions, rewards, gamma, initial_q, changed_rows, changed_from) -> tuple:
        """The arguments of ``_resumed_sweeps`` that depend on the model solved: ``(rewards_rows, initial, changed,
        how)``, the rows in the sweeps' order.  Changes nothing a solve relies on: the caller need not solve."""
        if changed_from is None or self._transitions is None or self._gamma != gamma:
            how, changed = _AFRESH, _NO_ROWS
        elif transitions is self._transitions:
            how, changed = _RESUME, _NO_ROWS
        elif changed_from is self._transitions:
            how, changed = _RESUME, np.asarray(changed_rows, dtype=np.int64)
        else:
            how, changed = _AFRESH, _NO_ROWS
        # The model's promise (changed_from given): the rewards last solved, given again, are unchanged.
        if how == _RESUME and rewards is self._rewards_given:
            how = _RESUME_SAME_REWARDS
        if initial_q is None:
            initial = np.zeros(self.n_states * self.n_actions)
        elif initial_q is self.returned:  # (RL-DT's warm start)
            initial = self.returned_rows
            if not initial_q.flags.writeable:  # read-only as finish handed it out: the values it returned
                how += _TRUSTED
        else:
            initial = np.ascontiguousarray(initial_q, dtype=np.float64).reshape(-1)
        n_entries = len(transitions.indices)
        if n_entries > len(self._predecessors):  # room to index the predecessors afresh (the index kept)
            self._predecessors = np.concatenate([self._predecessors, np.empty(2 * n_entries, dtype=np.int64)])
            self._list_sweep_arrays()
        if rewards is self._rewards_given and self._rewards_rows is not None:  # (a view: it shows any change made)
            rewards_rows = self._rewards_rows
        else:
            rewards_rows = np.ascontiguousarray(rewards, dtype=np.float64).reshape(-1)
        return rewards_rows, initial, changed, how

    def finish(self, transitions, rewards, gamma, rewards_rows, q, sweeps, changed_rows, tolerance,
               max_iterations) -> np.ndarray:
        """After ``_resumed_sweeps`` returned ``sweeps`` with the arguments of ``prepare``: the error it reports, or
        the account of the solve kept for the next one; returns ``q``, the values it wrote."""
        if sweeps < 0 or sweeps > max_iterations:
            self._transitions = self._rewards_given = None  # (the next solve starts afresh)
            if sweeps < 0:
                raise ValueError(f"changed_rows must be rows of the model, 0 .. {self.n_states * self.n_actions - 1}: "
                                 f"got {changed_rows}")
            raise _not_converged(tolerance, max_iterations)
        self._transitions, self._rewards_given, self._gamma = transitions, rewards, gamma
        self.sweeps_ = sweeps
        # Handed out read-only, so that the next solve may take it as the warm start without comparing it with its
        # own Q (a pass over two arrays that the rest of a step has pushed out of the caches): the sweeps read it
        # through the view made first, which stays writeable.
        rows = q.ravel()  # (a view: q is C-ordered)
        q.setflags(write=False)  # (setflags: the flags object's attribute costs three times as much)
        self.returned, self.returned_rows = q, rows
        if rewards_rows is not self._rewards_rows:  # kept if it reads the rewards' memory (not a converted copy)
            self._rewards_rows = rewards_rows if np.may_share_memory(rewards_rows, rewards) else None
        return q


@njit
def bellman_sweeps(indptr, indices, data, rewards, n_actions, gamma, tolerance, max_iterations, q, fixed,
                   fixed_value):  # pragma: no cover
    """Eq. 1 swept until no Q moves by ``tolerance``; Q (flat, row s * A + a) is updated in place.

    Synchronous (Jacobi) sweeps, each computed from the previous sweep's state values
    V(s') = max_a' Q(s', a').  Returns the number of sweeps, or ``max_iterations + 1`` if it did
    not converge.  Rows where ``fixed`` (empty: none) is True are worth ``fixed_value`` outright.

    Two exact ways to the same numbers, chosen by the model's shape: where most rows are *live*
    (they have successors and are not fixed, so their backups read V), or there is no mask,
    ``_every_row_sweeps``; where few are, as in R-MAX's model of the penalty kick (13 % of the
    rows: most state-actions are unknown and worth ``fixed_value``), ``_live_row_sweeps``, which
    after the first sweep looks at the live rows only.
    """
    n_rows = rewards.shape[0]
    # Without a mask (value_iteration, a model planned from scratch) every row is taken to be live,
    # without a look at the rows; with one, the rows are counted until it is clear.
    every_row = fixed.shape[0] == 0
    if not every_row:
        n_fixed = 0
        for row in range(n_rows):
            n_fixed += fixed[row]
        if 2 * n_fixed < n_rows:
            n_live_rows = 0
            for row in range(n_rows):
                if indptr[row + 1] > indptr[row] and not fixed[row]:
                    n_live_rows += 1
                    if 2 * n_live_rows > n_rows:
                        every_row = True
                        break
    if every_row:
        return _every_row_sweeps(indptr, indices, data, rewards, n_actions, gamma, tolerance, max_iterations, q,
                                 fixed, fixed_value)
    return _live_row_sweeps(indptr, indices, data, rewards, n_actions, gamma, tolerance, max_iterations, q, fixed,
                            fixed_value)


@njit
def _every_row_sweeps(indptr, indices, data, rewards, n_actions, gamma, tolerance, max_iterations, q, fixed,
                      fixed_value):  # pragma: no cover
    """Eq. 1 swept until no Q moves by ``tolerance``; Q (flat, row s * A + a) is updated in place.

    Synchronous (Jacobi) sweeps, each computed from the previous sweep's values, but a sweep
    only recomputes the state-actions with a successor whose value V(s') = max_a' Q(s', a')
    moved in the previous sweep.  The others would get bit for bit the Q they have (the same
    numbers in the same order), so the result is exactly that of full sweeps, in a fraction of
    the work when a warm-started model changed in a few places.  Returns the number of sweeps,
    or ``max_iterations + 1`` if it did not converge.  Rows where ``fixed`` (empty: none) is True
    are worth ``fixed_value`` outright.
    """
    n_rows = rewards.shape[0]
    n_states = n_rows // n_actions
    any_fixed = fixed.shape[0] > 0
    # Predecessors: for each state t, the rows (s, a) with P(t | s, a) > 0 (a transposed index,
    # built when the first partial sweep needs it).
    count = np.zeros(n_states + 1, dtype=np.int64)
    predecessors = np.empty(0, dtype=np.int64)
    indexed = False
    values = np.empty(n_states)
    for s in range(n_states):  # V(s') = max_a' Q(s', a')
        best = q[s * n_actions]
        for a in range(1, n_actions):
            if q[s * n_actions + a] > best:
                best = q[s * n_actions + a]
        values[s] = best
    current, spare = q, np.empty(n_rows)  # this sweep's Q and the next's (swapped, not copied)
    swapped = False
    rows = np.empty(n_rows, dtype=np.int64)  # the rows to recompute in a partial sweep
    n_dirty = n_rows
    full = True  # the first sweep computes every row
    marked = np.zeros(n_rows, dtype=np.bool_)
    state_marked = np.zeros(n_states, dtype=np.bool_)
    moved = np.empty(n_states, dtype=np.int64)
    for sweep in range(1, max_iterations + 1):
        if full:
            change = _backup_all(indptr, indices, data, rewards, gamma, values, current, spare, fixed, fixed_value)
        else:
            change = _backup_rows(indptr, indices, data, rewards, gamma, values, current, spare, fixed, fixed_value,
                                  rows, n_dirty)
        # Commit the sweep, and find the states whose value moved.
        n_moved = 0
        if full:
            current, spare = spare, current
            swapped = not swapped
            if change < tolerance:
                break
            for s in range(n_states):
                best = _best_action_value(current, s, n_actions)
                if best != values[s]:
                    values[s] = best
                    moved[n_moved] = s
                    n_moved += 1
        else:
            for i in range(n_dirty):
                row = rows[i]
                current[row] = spare[row]
            if change < tolerance:
                break
            for i in range(n_dirty):
                s = rows[i] // n_actions
                if state_marked[s]:
                    continue
                state_marked[s] = True
                best = _best_action_value(current, s, n_actions)
                if best != values[s]:
                    values[s] = best
                    moved[n_moved] = s
                    n_moved += 1
            for i in range(n_dirty):
                state_marked[rows[i] // n_actions] = False
        # Where many values moved a full sweep is cheaper than finding the rows that depend on them.
        full = 8 * n_moved > n_states
        if not full:
            if not indexed:
                for j in range(indptr[n_rows]):
                    count[indices[j] + 1] += 1
                for t in range(n_states):
                    count[t + 1] += count[t]
                predecessors = np.empty(indptr[n_rows], dtype=np.int64)
                filled = count[:-1].copy()
                for row in range(n_rows):
                    for j in range(indptr[row], indptr[row + 1]):
                        predecessors[filled[indices[j]]] = row
                        filled[indices[j]] += 1
                indexed = True
            n_dirty = 0
            for i in range(n_moved):
                s = moved[i]
                for k in range(count[s], count[s + 1]):
                    row = predecessors[k]
                    if not marked[row]:
                        marked[row] = True
                        rows[n_dirty] = row
                        n_dirty += 1
            for i in range(n_dirty):
                marked[rows[i]] = False
    else:
        sweep = max_iterations + 1
    if swapped:
        q[:] = current
    return sweep


@njit
def _live_row_sweeps(indptr, indices, data, rewards, n_actions, gamma, tolerance, max_iterations, q, fixed,
                     fixed_value):  # pragma: no cover
    """Eq. 1 swept until no Q moves by ``tolerance``; Q (flat, row s * A + a) is updated in place.

    Synchronous (Jacobi) sweeps: every backup of a sweep reads the previous sweep's state values
    V(s') = max_a' Q(s', a'), which are kept apart from Q (so Q itself can be overwritten as the
    sweep goes).  After the first sweep, which computes every row, a sweep recomputes only what
    can still change:

    - the *live* rows, those with successors and not ``fixed``: a fixed row is worth
      ``fixed_value`` and a row without successors (the episode ends) its reward, whatever V is;
    - and of those, only the rows of states with a successor whose value moved in the previous
      sweep, when few values moved (a warm-started model that changed in a few places).

    Every other row would get bit for bit the Q it has (the same numbers in the same order), so
    the values, the largest change and hence the number of sweeps are exactly those of full
    sweeps.  Returns the number of sweeps, or ``max_iterations + 1`` if it did not converge.
    Rows where ``fixed`` (empty: none) is True are worth ``fixed_value`` outright.
    """
    n_rows = rewards.shape[0]
    n_states = n_rows // n_actions
    any_fixed = fixed.shape[0] > 0
    if max_iterations < 1:
        return max_iterations + 1
    values = np.empty(n_states)
    for s in range(n_states):
        values[s] = _best_action_value(q, s, n_actions)
    # The first sweep: every row.
    if any_fixed:
        change = 0.0
        for row in range(n_rows):
            new = fixed_value if fixed[row] else _backup(indptr, indices, data, rewards, gamma, values, row)
            change = max(change, abs(new - q[row]))
            q[row] = new
    else:
        change = _backup_all_in_place(indptr, indices, data, rewards, gamma, values, q)
    if change < tolerance:
        return 1
    if max_iterations < 2:
        return max_iterations + 1
    # The sweep is done: its state values replace the previous ones.
    moved = np.empty(n_states, dtype=np.int64)  # the states whose value moved in the last sweep
    best_values = np.empty(n_states)  # a partial sweep's new values of those states
    n_moved = 0
    for s in range(n_states):
        best = _best_action_value(q, s, n_actions)
        if best != values[s]:
            values[s] = best
            moved[n_moved] = s
            n_moved += 1
    # The live rows, grouped by state: live_rows[live_start[k] .. live_start[k + 1] - 1] are those of
    # live_states[k], the k-th state that has any.
    live_rows = np.empty(n_rows, dtype=np.int64)
    live_states = np.empty(n_states, dtype=np.int64)
    live_start = np.zeros(n_states + 1, dtype=np.int64)
    n_live_rows = 0
    n_live = 0
    for s in range(n_states):
        for row in range(s * n_actions, (s + 1) * n_actions):
            if indptr[row + 1] > indptr[row] and not (any_fixed and fixed[row]):
                live_rows[n_live_rows] = row
                n_live_rows += 1
        if n_live_rows > live_start[n_live]:
            live_states[n_live] = s
            n_live += 1
            live_start[n_live] = n_live_rows
    # Predecessors: for each state t, the live states k with a live row leading to t, each once,
    # predecessors[first[t] .. first[t + 1] - 1] (built when a partial sweep first needs them).
    # (Allocated here at their largest, never reassigned: numba's code for the loop is much slower
    # when an array variable is reassigned in it.)
    n_live_entries = 0
    for i in range(n_live_rows):
        n_live_entries += indptr[live_rows[i] + 1] - indptr[live_rows[i]]
    first = np.zeros(n_states + 1, dtype=np.int64)
    predecessors = np.empty(n_live_entries, dtype=np.int64)
    indexed = False
    work = np.empty(n_live, dtype=np.int64)  # the live states a partial sweep recomputes
    marked = np.zeros(n_live, dtype=np.bool_)
    for sweep in range(2, max_iterations + 1):
        # A partial sweep first looks at every live state that depends on a value that moved: where
        # that is more than sweeping every live state, sweep them all.  (Where as many states moved
        # as there are live ones, that is plain without counting.)
        full = n_moved >= n_live
        if not full:
            if not indexed:
                _predecessor_index(indptr, indices, live_rows, live_start, n_live, first, predecessors)
                indexed = True
            touches = 0
            for i in range(n_moved):
                touches += first[moved[i] + 1] - first[moved[i]]
                if touches > n_live_entries // 2:
                    full = True
                    break
        if full:
            if n_live_rows == n_rows:  # every row: no need to look the rows up
                change = _backup_all_in_place(indptr, indices, data, rewards, gamma, values, q)
            else:
                change = _backup_rows_in_place(indptr, indices, data, rewards, gamma, values, q, live_rows, n_live_rows)
            if change < tolerance:
                return sweep
            # The sweep is done: its state values replace the previous ones.
            n_moved = 0
            for k in range(n_live):
                s = live_states[k]
                best = _best_action_value(q, s, n_actions)
                if best != values[s]:
                    values[s] = best
                    moved[n_moved] = s
                    n_moved += 1
            continue
        n_work = 0
        for i in range(n_moved):
            t = moved[i]
            for j in range(first[t], first[t + 1]):
                k = predecessors[j]
                if not marked[k]:
                    marked[k] = True
                    work[n_work] = k
                    n_work += 1
        # State by state: its live rows, then its value, kept aside until the sweep is done (the
        # other states' backups of this sweep read the previous values).
        change = 0.0
        n_moved = 0
        for i in range(n_work):
            k = work[i]
            marked[k] = False
            for j in range(live_start[k], live_start[k + 1]):
                row = live_rows[j]
                new = _backup(indptr, indices, data, rewards, gamma, values, row)
                change = max(change, abs(new - q[row]))
                q[row] = new
            s = live_states[k]
            best = _best_action_value(q, s, n_actions)
            if best != values[s]:
                moved[n_moved] = s
                best_values[n_moved] = best
                n_moved += 1
        if change < tolerance:
            return sweep
        for i in range(n_moved):
            values[moved[i]] = best_values[i]
    return max_iterations + 1


@njit
def _predecessor_index(indptr, indices, live_rows, live_start, n_live, first, predecessors):  # pragma: no cover
    """For each state t, the live states k with a live row leading to t, each once:
    ``predecessors[first[t] .. first[t + 1] - 1]`` (fills ``first``, S + 1 zeros, and ``predecessors``,
    at least as long as the live rows have entries)."""
    n_states = first.shape[0] - 1
    last = np.full(n_states, -1, dtype=np.int64)  # the last k counted for t
    for k in range(n_live):
        for i in range(live_start[k], live_start[k + 1]):
            row = live_rows[i]
            for j in range(indptr[row], indptr[row + 1]):
                t = indices[j]
                if last[t] != k:
                    last[t] = k
                    first[t + 1] += 1
    for t in range(n_states):
        first[t + 1] += first[t]
    filled = first[:-1].copy()
    last[:] = -1
    for k in range(n_live):
        for i in range(live_start[k], live_start[k + 1]):
            row = live_rows[i]
            for j in range(indptr[row], indptr[row + 1]):
                t = indices[j]
                if last[t] != k:
                    last[t] = k
                    predecessors[filled[t]] = k
                    filled[t] += 1


@njit
def _backup_all_in_place(indptr, indices, data, rewards, gamma, values, q):  # pragma: no cover  (compiled)
    """Eq. 1 for every row, in place (the backups read only ``values``); the largest change."""
    change = 0.0
    for row in range(rewards.shape[0]):
        new = _backup(indptr, indices, data, rewards, gamma, values, row)
        change = max(change, abs(new - q[row]))
        q[row] = new
    return change


@njit
def _backup_rows_in_place(indptr, indices, data, rewards, gamma, values, q, rows, n):  # pragma: no cover  (compiled)
    """Eq. 1 for the rows rows[0 .. n - 1], in place (the backups read only ``values``); the largest change."""
    change = 0.0
    for i in range(n):
        row = rows[i]
        new = _backup(indptr, indices, data, rewards, gamma, values, row)
        change = max(change, abs(new - q[row]))
        q[row] = new
    return change


@njit(inline="always")
def _best_action_value(q, state, n_actions):  # pragma: no cover  (compiled)
    """max over a of Q(state, a), eq. 1's max, with the first action winning ties as in numpy's max.

    Inlined where it is called (numba's ``inline="always"``): left to LLVM, the sweeps of
    ``_resumed_sweeps`` called it as a function, passing Q's array on the stack, for each state
    whose value they check."""
    best = q[state * n_actions]
    for a in range(1, n_actions):
        if q[state * n_actions + a] > best:
            best = q[state * n_actions + a]
    return best


@leaf_njit
def _backup(indptr, indices, data, rewards, gamma, values, row):  # pragma: no cover  (compiled)
    """Eq. 1 for one state-action (one row of the (S * A, S) model): R(s, a) + gamma sum_s' P(s' | s, a) V(s').

    The sum runs in the matrix's order, as scipy's product sums it, so the values are bit-identical.
    The positions are taken as unsigned (a CSR matrix has no negative ones): numba then leaves out
    its test for a negative index at each of the three reads, which made this loop twice as slow.
    """
    total = 0.0
    for j in range(np.uint64(indptr[row]), np.uint64(indptr[row + 1])):
        total += data[j] * values[np.uint64(indices[j])]
    return rewards[row] + gamma * total


@njit
def _backup_all(indptr, indices, data, rewards, gamma, values, q, new_q, fixed, fixed_value):  # pragma: no cover
    """Eq. 1 for every row into new_q; the largest change."""
    change = 0.0
    if fixed.shape[0] == 0:  # the common case, without a test per row
        for row in range(rewards.shape[0]):
            new_q[row] = _backup(indptr, indices, data, rewards, gamma, values, row)
            change = max(change, abs(new_q[row] - q[row]))
        return change
    for row in range(rewards.shape[0]):
        new_q[row] = fixed_value if fixed[row] else _backup(indptr, indices, data, rewards, gamma, values, row)
        change = max(change, abs(new_q[row] - q[row]))
    return change


@njit
def _backup_rows(indptr, indices, data, rewards, gamma, values, q, new_q, fixed, fixed_value, rows,
                 n):  # pragma: no cover
    """Eq. 1 for the rows rows[0 .. n - 1] into new_q; the largest change."""
    change = 0.0
    any_fixed = fixed.shape[0] > 0
    for i in range(n):
        row = rows[i]
        if any_fixed and fixed[row]:
            new_q[row] = fixed_value
        else:
            new_q[row] = _backup(indptr, indices, data, rewards, gamma, values, row)
        difference = abs(new_q[row] - q[row])
        if difference > change:
            change = difference
    return change


_NO_ROWS = np.zeros(0, dtype=np.int64)
_NO_FIXED = np.zeros(0, dtype=np.bool_)
# How ResumedValueIteration's sweeps start: afresh (every row changed), resumed with the rows that changed, and
# resumed with the rows that changed and the rewards last solved.
_AFRESH, _RESUME, _RESUME_SAME_REWARDS = range(3)
# Added to those when the warm start is the Q the last solve returned, still read-only: it holds the values the
# planner returned (it cannot have been written to), so it is not compared with them.
_TRUSTED = 4
# ResumedValueIteration's counters.
_SOLVED, _N_PENDING, _N_EXTRA, _LIVE_STALE, _N_LIVE, _N_FIXED, _STAMP = range(7)
# The rows compared at a time when looking for the few rewards that changed.
_BLOCK = 64


@njit
def _resumed_sweeps(indptr, indices, data, rewards, fixed, fixed_value, gamma, tolerance, max_iterations, initial_q,
                    changed, how, q_out, kept, values, kept_fixed, kept_fixed_value, counters, state_lists, row_lists,
                    first, predecessors, additions):  # pragma: no cover  (compiled)
    """Eq. 1 swept until no Q moves by ``tolerance``, resumed from the last solve: ``ResumedValueIteration.solve``.

    Every backup of a sweep reads ``values``, the previous sweep's V(s') (kept apart from Q, so Q
    is updated in place).  A sweep recomputes one of: every row (a fresh start), the rows in
    ``rows`` (those that changed or lead to a state whose value moved), or the live rows (those
    with successors that are not fixed: where many values moved).  The rows it leaves out would
    get bit for bit the Q they have.  Returns the number of sweeps, ``max_iterations + 1`` if it
    did not converge; Q, once converged, is also copied to ``q_out`` (S, A).
    """
    q, kept_rewards = kept[0], kept[1]
    pending, head, moved, state_stamps = state_lists[0], state_lists[1], state_lists[2], state_lists[3]
    live_rows, rows, row_stamps, state_of_row = row_lists[0], row_lists[1], row_lists[2], row_lists[3]
    link, extra_rows = additions[0], additions[1]
    trusted = how >= _TRUSTED
    if trusted:
        how -= _TRUSTED
    all_changed, same_rewards = how == _AFRESH, how == _RESUME_SAME_REWARDS
    n_rows = q.shape[0]
    n_states = values.shape[0]
    n_actions = n_rows // n_states
    any_fixed = fixed.shape[0] > 0
    for i in range(changed.shape[0]):
        if not 0 <= changed[i] < n_rows:
            return -1  # (before anything changed)
    warm = counters[_SOLVED] == 1 and not all_changed
    counters[_SOLVED] = 0  # until this solve is done
    if warm and not trusted:  # the warm start is the last solve's Q, bit for bit
        last, given = q.view(np.int64), initial_q.view(np.int64)
        differ = 0
        for row in range(n_rows):  # (without a branch: the loop runs vectorized)
            differ |= last[row] ^ given[row]
        warm = differ == 0
    if max_iterations < 1:
        return max_iterations + 1
    n_dirty = 0
    if not warm:
        for row in range(n_rows):  # (loops, not slice assignments: see _build_predecessor_index)
            q[row] = initial_q[row]
        for s in range(n_states):
            values[s] = _best_action_value(q, s, n_actions)
        for row in range(n_rows):
            kept_rewards[row] = rewards[row]
        n_fixed = 0
        for row in range(n_rows):
            kept_fixed[row] = any_fixed and fixed[row]
            n_fixed += kept_fixed[row]
        counters[_N_FIXED] = n_fixed
        kept_fixed_value[0] = fixed_value
        _build_predecessor_index(indptr, indices, first, predecessors, head)
        counters[_N_EXTRA] = 0
        counters[_N_PENDING] = 0
        counters[_LIVE_STALE] = 1
    else:
        counters[_STAMP] += 1
        stamp = counters[_STAMP]
        # The rows whose model changed: their transitions (and their new successors into the index) ...
        rebuild = False
        for i in range(changed.shape[0]):
            row = changed[i]
            n_dirty = _mark(row, rows, row_stamps, stamp, n_dirty)
            for j in range(indptr[row], indptr[row + 1]):
                if rebuild or _indexed(indices[j], row, first, predecessors, head, link, extra_rows):
                    continue
                entry = counters[_N_EXTRA]
                if entry == link.shape[0]:  # the list of additions is full: index the model afresh
                    rebuild = True
                    continue
                t = indices[j]
                link[entry] = head[t]
                extra_rows[entry] = row
                head[t] = entry
                counters[_N_EXTRA] = entry + 1
        if rebuild:
            _build_predecessor_index(indptr, indices, first, predecessors, head)
            counters[_N_EXTRA] = 0
        if changed.shape[0] > 0:
            counters[_LIVE_STALE] = 1
        # ... their rewards, bit for bit (unless they are the rewards last solved) ...
        if not same_rewards:
            # A few rows in thousands differ: each block of rows is compared without a branch (the loop
            # runs vectorized), and row by row only where it differs.
            new_rewards, old_rewards = rewards.view(np.int64), kept_rewards.view(np.int64)
            for start in range(0, n_rows, _BLOCK):
                end = min(start + _BLOCK, n_rows)
                differ = 0
                for row in range(start, end):
                    differ |= new_rewards[row] ^ old_rewards[row]
                if differ == 0:
                    continue
                for row in range(start, end):
                    if new_rewards[row] != old_rewards[row]:
                        kept_rewards[row] = rewards[row]
                        n_dirty = _mark(row, rows, row_stamps, stamp, n_dirty)
        # ... and whether they are fixed, at which value (none were, none are: nothing to compare).
        kept_value = kept_fixed_value[0]  # (bit for bit: a zero's sign too)
        value_changed = fixed_value != kept_value or math.copysign(1.0, fixed_value) != math.copysign(1.0, kept_value)
        if any_fixed or counters[_N_FIXED] > 0:
            n_fixed = 0
            for row in range(n_rows):
                now_fixed = any_fixed and fixed[row]
                n_fixed += now_fixed
                if now_fixed != kept_fixed[row]:
                    kept_fixed[row] = now_fixed
                    counters[_LIVE_STALE] = 1
                    n_dirty = _mark(row, rows, row_stamps, stamp, n_dirty)
                elif now_fixed and value_changed:
                    n_dirty = _mark(row, rows, row_stamps, stamp, n_dirty)
            counters[_N_FIXED] = n_fixed
        kept_fixed_value[0] = fixed_value
        # The states whose value the last solve moved after its last sweep read them: the rows leading there.
        for i in range(counters[_N_PENDING]):
            s = pending[i]
            values[s] = _best_action_value(q, s, n_actions)
            n_dirty = _mark_predecessors(s, first, predecessors, head, link, extra_rows, rows, row_stamps, stamp,
                                         n_dirty)
        counters[_N_PENDING] = 0
    if not warm:  # a fresh start: the first sweep recomputes every row
        for row in range(n_rows):
            rows[row] = row
        n_dirty = n_rows
    # Each sweep recomputes rows[:n_dirty].  (The loops are written out here: a compiled helper that
    # writes to arrays passed to it costs ~100 ns a call, more than the backup itself.)
    for sweep in range(1, max_iterations + 1):
        change = 0.0
        # (The test for fixed rows only where there are any; positions taken as unsigned, as in _backup.)
        if any_fixed:
            for i in range(n_dirty):
                row = np.uint64(rows[i])
                if fixed[row]:
                    new = fixed_value
                else:
                    new = _backup(indptr, indices, data, rewards, gamma, values, row)
                change = max(change, abs(new - q[row]))
                q[row] = new
        else:
            for i in range(n_dirty):
                row = np.uint64(rows[i])
                new = _backup(indptr, indices, data, rewards, gamma, values, row)
                change = max(change, abs(new - q[row]))
                q[row] = new
        done = change < tolerance
        # The states of the rows recomputed whose value moved: the next sweep reads their new values.  After
        # the last sweep they are pending instead (the next solve's first sweep reads them).
        n_moved = 0
        counters[_STAMP] += 1
        stamp = counters[_STAMP]
        for i in range(n_dirty):
            s = np.uint64(state_of_row[np.uint64(rows[i])])
            if state_stamps[s] != stamp:
                state_stamps[s] = stamp
                best = _best_action_value(q, s, n_actions)
                if best != values[s]:
                    if not done:
                        values[s] = best
                    moved[n_moved] = s
                    n_moved += 1
        if done:
            for i in range(n_moved):
                pending[i] = moved[i]
            counters[_N_PENDING] = n_moved
            counters[_SOLVED] = 1
            # (Copied in a loop: numba compiles the slice assignment ``[:] = q`` to a copy that checks every
            # index for broadcasting, several times slower.)
            q_rows = q_out.reshape(n_rows)
            for row in range(n_rows):
                q_rows[row] = q[row]
            return sweep
        if 4 * n_moved > n_states:
            # Many values moved: sweeping every live row is cheaper than finding the rows that depend on them.
            if counters[_LIVE_STALE]:
                n_live = 0
                for row in range(n_rows):
                    if indptr[row + 1] > indptr[row] and not kept_fixed[row]:
                        live_rows[n_live] = row
                        n_live += 1
                counters[_N_LIVE] = n_live
                counters[_LIVE_STALE] = 0
            n_dirty = counters[_N_LIVE]
            for i in range(n_dirty):
                rows[i] = live_rows[i]
            continue
        n_dirty = 0
        counters[_STAMP] += 1
        stamp = counters[_STAMP]
        for i in range(n_moved):
            s = moved[i]
            # (Positions taken as unsigned, as in _backup: no test for a negative index at each read.)
            for k in range(np.uint64(first[s]), np.uint64(first[s + 1])):
                row = np.uint64(predecessors[k])
                if row_stamps[row] != stamp:
                    row_stamps[row] = stamp
                    rows[n_dirty] = row
                    n_dirty += 1
            entry = head[s]
            while entry >= 0:
                row = extra_rows[entry]
                if row_stamps[row] != stamp:
                    row_stamps[row] = stamp
                    rows[n_dirty] = row
                    n_dirty += 1
                entry = link[entry]
    return max_iterations + 1


@leaf_njit
def _mark(row, rows, stamps, stamp, n):  # pragma: no cover  (compiled)
    """Append ``row`` to rows[:n] unless it is there already (its stamp is ``stamp``); the new n."""
    if stamps[row] != stamp:
        stamps[row] = stamp
        rows[n] = row
        n += 1
    return n


@leaf_njit
def _mark_predecessors(state, first, predecessors, head, link, extra_rows, rows, stamps, stamp,
                       n):  # pragma: no cover  (compiled)
    """Append the indexed predecessors of ``state`` to rows[:n] (each once); the new n."""
    for k in range(first[state], first[state + 1]):
        n = _mark(predecessors[k], rows, stamps, stamp, n)
    entry = head[state]
    while entry >= 0:
        n = _mark(extra_rows[entry], rows, stamps, stamp, n)
        entry = link[entry]
    return n


@leaf_njit
def _indexed(state, row, first, predecessors, head, link, extra_rows):  # pragma: no cover  (compiled)
    """Whether the index of predecessors lists ``row`` for ``state`` (its built part is ascending: bisected)."""
    low, high = first[state], first[state + 1]
    while low < high:
        middle = (low + high) // 2
        if predecessors[middle] < row:
            low = middle + 1
        else:
            high = middle
    if low < first[state + 1] and predecessors[low] == row:
        return True
    entry = head[state]
    while entry >= 0:
        if extra_rows[entry] == row:
            return True
        entry = link[entry]
    return False


@njit
def _build_predecessor_index(indptr, indices, first, predecessors, head):  # pragma: no cover  (compiled)
    """Index the predecessors of every state: ``predecessors[first[t] .. first[t + 1] - 1]`` the rows with
    an entry for t, ascending (``predecessors`` at least as long as ``indices``); no additions (``head``).

    (Arrays are copied in loops here and in ``_resumed_sweeps``: numba compiles a slice assignment between
    arrays that may overlap to a copy through a temporary, an allocation, which the reference-count-free
    callers, ``compiled_act._check_and_plan``, cannot make.)"""
    n_states = first.shape[0] - 1
    n_rows = indptr.shape[0] - 1
    first[:] = 0
    for j in range(indptr[n_rows]):
        first[indices[j] + 1] += 1
    for t in range(n_states):
        first[t + 1] += first[t]
    for t in range(n_states):  # where each state's next predecessor goes
        head[t] = first[t]
    for row in range(n_rows):
        for j in range(indptr[row], indptr[row + 1]):
            t = indices[j]
            predecessors[head[t]] = row
            head[t] += 1
    head[:] = -1



def reachable_states(transitions: sparse.csr_matrix, state: int, n_actions: int) -> np.ndarray:
    """The states a (S * A, S) model can reach from ``state`` (including it), ascending: breadth-first search."""
    n_states = transitions.shape[1]
    seen = np.zeros(n_states, dtype=np.bool_)
    _breadth_first(transitions.indptr, transitions.indices, int(state), np.zeros((0, int(n_actions))), 0.0, seen,
                   np.empty(n_states, dtype=np.int64), 0)
    return np.flatnonzero(seen)


def reaches_reward(transitions: sparse.csr_matrix, rewards: np.ndarray, state: int, threshold: float,
                   seen: np.ndarray) -> bool:
    """Whether a state-action with reward >= ``threshold`` is reachable from ``state``: CHECK-POLICY's test.

    ``rewards[reachable_states(...)].max() >= threshold`` (a NaN reward counts, as it makes that
    max NaN), by the same search stopped at the first such reward.  ``seen`` (bool, S zeros) is
    filled with the states visited: on False, every reachable state.  (``RewardSearch`` asks the
    same question with its scratch space kept.)
    """
    rewards = np.ascontiguousarray(rewards, dtype=np.float64)
    return _breadth_first(transitions.indptr, transitions.indices, int(state), rewards, float(threshold), seen,
                          np.empty(len(seen), dtype=np.int64), 0) < 0


class RewardSearch:
    """``reaches_reward`` asked at every step (RL-DT's CHECK-POLICY), with its scratch space kept between searches.

    After a search that found no such reward, ``reached()`` lists every state reachable from the
    start, ascending, as ``reachable_states`` does.

    Parameters
    ----------
    n_states : int
        The number of states of the models searched.
    """

    def __init__(self, n_states: int):
        self._seen = np.zeros(n_states, dtype=np.bool_)  # all False between searches
        self._visited = np.empty(n_states, dtype=np.int64)  # the states the last search visited, in order
        self._n_visited = 0

    def reaches(self, transitions: sparse.csr_matrix, rewards: np.ndarray, state: int, threshold: float) -> bool:
        """``reaches_reward(transitions, rewards, state, threshold, ...)``; ``rewards`` float64 (S, A), C-ordered."""
        found = _breadth_first(transitions.indptr, transitions.indices, state, rewards, threshold, self._seen,
                               self._visited, 1)
        self._n_visited = -found if found < 0 else found
        return found < 0

    def reached(self) -> np.ndarray:
        """The states the last search visited, ascending (after a False answer: every state reachable)."""
        return np.sort(self._visited[:self._n_visited])


@njit
def _breadth_first(indptr, indices, state, rewards, threshold, seen, visited, forget):  # pragma: no cover
    """Visit the states reachable from ``state`` breadth first, marking them in ``seen`` and listing them in
    ``visited``; with ``rewards`` (S, A) (else (0, A)) stop at the first reachable state-action whose reward is
    not below ``threshold``.  Returns the number of states visited, negated if it stopped at such a reward.
    With ``forget`` 1 ``seen`` is left as it was given (all False), for the next search."""
    n_actions = rewards.shape[1]
    look = rewards.shape[0] > 0
    seen[state] = True
    visited[0] = state
    end = 1
    start = 0
    found = False
    while start < end and not found:
        s = visited[start]
        start += 1
        if look:
            for a in range(n_actions):
                if not rewards[s, a] < threshold:
                    found = True
            if found:
                break
        # The rows s * A .. s * A + A - 1 of P hold the successors of s.
        for j in range(indptr[s * n_actions], indptr[(s + 1) * n_actions]):
            t = indices[j]
            if not seen[t]:
                seen[t] = True
                visited[end] = t
                end += 1
    if forget:
        for i in range(end):
            seen[visited[i]] = False
    return -end if found else end


def greedy_policy(q: np.ndarray) -> np.ndarray:
    """Eq. 2: the action with the highest value in each state (the lowest action among ties)."""
    return np.argmax(q, axis=1)


def _continuing_matrix(transitions, n_states: int, n_actions: int) -> sparse.csr_matrix:
    """The transitions as a sparse (S * A, S) matrix, checked for shape and for rows that are distributions."""
    if sparse.issparse(transitions):
        matrix = sparse.csr_matrix(transitions, dtype=np.float64)
        if matrix.shape != (n_states * n_actions, n_states):
            raise ValueError(
                f"sparse transitions must have shape (S * A, S) = {(n_states * n_actions, n_states)}, "
                f"got {matrix.shape}; row s * A + a holds P(. | s, a)"
            )
    else:
        dense = np.asarray(transitions, dtype=np.float64)
        if dense.shape != (n_states, n_actions, n_states):
            raise ValueError(
                f"dense transitions must have shape (S, A, S) = {(n_states, n_actions, n_states)}, got {dense.shape}"
            )
        matrix = sparse.csr_matrix(dense.reshape(n_states * n_actions, n_states))
    if matrix.nnz and (matrix.data.min() < 0.0):
        raise ValueError("transition probabilities must be non-negative")
    row_sums = np.asarray(matrix.sum(axis=1)).reshape(-1)
    if row_sums.size and row_sums.max() > 1.0 + 1e-9:
        worst = int(np.argmax(row_sums))
        raise ValueError(
            f"P(. | s={worst // n_actions}, a={worst % n_actions}) sums to {row_sums[worst]:.6g} > 1: "
            "each row must be a distribution over next states (less than 1 only where the episode may end)"
        )
    return matrix
