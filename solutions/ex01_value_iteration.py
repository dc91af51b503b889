"""Exercise 1: value iteration, the paper's eqs. 1 and 2 (section III).

A model of an MDP with S states and A actions is given as two arrays:

- ``transitions[s, a, s2]`` = P(s2 | s, a) for the moves that *continue* the episode.  A row may
  sum to less than 1: the missing probability is the chance that the episode ends there (a
  terminal transition, e.g. reaching the gridworld's goal), which has no future value;
- ``rewards[s, a]`` = R(s, a), the expected one-step reward.

Value iteration repeats the Bellman backup of eq. 1,

    Q(s, a) <- R(s, a) + gamma * sum_s2 P(s2 | s, a) * max_a2 Q(s2, a2),

starting from Q = 0, until no value changes by more than ``tolerance``; the greedy policy of
eq. 2 picks pi(s) = argmax_a Q(s, a).

The reference is ``rldt_course.planning.value_iteration``; the tests compare your functions with
it on many random MDPs and on the Fig. 2 gridworld.
"""

from __future__ import annotations

import numpy as np

GAMMA = 0.99  # section IV: "exact value iteration with a discount factor gamma = 0.99"


def state_values(q: np.ndarray) -> np.ndarray:
    """V(s) = max_a Q(s, a), the value of acting greedily from each state.

    Parameters
    ----------
    q : numpy.ndarray of shape (S, A)
        Action values.

    Returns
    -------
    numpy.ndarray of shape (S,)
    """
    ### HINT 1: V(s) is the best of the row Q(s, .): which numpy reduction gives a row's largest entry?
    ### HINT 2: Reduce over the action axis, the second one; the result has one value per state.
    ### BEGIN SOLUTION
    return np.asarray(q, dtype=np.float64).max(axis=1)
    ### END SOLUTION


def bellman_backup(transitions: np.ndarray, rewards: np.ndarray, q: np.ndarray, gamma: float = GAMMA) -> np.ndarray:
    """One sweep of eq. 1: the new Q from the old one.

    Parameters
    ----------
    transitions : numpy.ndarray of shape (S, A, S)
        P(s2 | s, a) of the continuing moves (rows may sum to less than 1).
    rewards : numpy.ndarray of shape (S, A)
        R(s, a).
    q : numpy.ndarray of shape (S, A)
        The current action values.
    gamma : float
        Discount factor.

    Returns
    -------
    numpy.ndarray of shape (S, A)
        R(s, a) + gamma * sum_s2 P(s2 | s, a) * V(s2), with V = ``state_values(q)``.
    """
    ### HINT 1: Eq. 1 in words: what you get now, plus gamma times what you expect to be worth next. Compute V
    ### HINT 1: = state_values(q) first.
    ### HINT 2: The expected next value of (s, a) is a sum over s2 of P(s2 | s, a) V(s2): a matrix-vector
    ### HINT 2: product over the last axis of transitions.
    ### HINT 3: Missing probability mass (rows summing to less than 1) needs no special case: it multiplies
    ### HINT 3: nothing.
    ### BEGIN SOLUTION
    values = state_values(q)
    return np.asarray(rewards, dtype=np.float64) + gamma * (np.asarray(transitions, dtype=np.float64) @ values)
    ### END SOLUTION


def greedy_policy(q: np.ndarray) -> np.ndarray:
    """Eq. 2: pi(s) = argmax_a Q(s, a), the lowest action among equal values.

    Parameters
    ----------
    q : numpy.ndarray of shape (S, A)

    Returns
    -------
    numpy.ndarray of shape (S,), int
    """
    ### HINT 1: Eq. 2 picks, per state, the index of the best action.
    ### HINT 2: Check what numpy's index-of-maximum function does with ties: the docstring asks for the lowest
    ### HINT 2: action.
    ### BEGIN SOLUTION
    return np.argmax(q, axis=1)
    ### END SOLUTION


def value_iteration(
    transitions: np.ndarray,
    rewards: np.ndarray,
    gamma: float = GAMMA,
    tolerance: float = 1e-6,
    max_iterations: int = 100_000,
) -> tuple[np.ndarray, np.ndarray]:
    """Solve eq. 1 by repeated Bellman backups from Q = 0; return Q and its greedy policy (eq. 2).

    Parameters
    ----------
    transitions : numpy.ndarray of shape (S, A, S)
        P(s2 | s, a) of the continuing moves.
    rewards : numpy.ndarray of shape (S, A)
        R(s, a).
    gamma : float
        Discount factor, 0 <= gamma < 1.
    tolerance : float
        Stop after the first sweep in which no value changed by ``tolerance`` or more.
    max_iterations : int
        Raise a RuntimeError if it has not converged after this many sweeps.

    Returns
    -------
    q : numpy.ndarray of shape (S, A)
    policy : numpy.ndarray of shape (S,)
    """
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma={gamma} is outside [0, 1): value iteration needs a discount below 1")
    rewards = np.asarray(rewards, dtype=np.float64)
    ### HINT 1: Value iteration is a loop: back up, measure how much Q moved, stop when it moved less than the
    ### HINT 1: tolerance.
    ### HINT 2: Start from Q = 0 (the rewards' shape). Each sweep is one bellman_backup; keep the new and the
    ### HINT 2: old Q to compare them.
    ### HINT 3: The change of a sweep is the largest absolute difference between the new and the old Q (an
    ### HINT 3: empty model changes by 0). Return the last Q with its greedy policy; raise the RuntimeError
    ### HINT 3: after max_iterations sweeps.
    ### BEGIN SOLUTION
    q = np.zeros_like(rewards)
    for _ in range(max_iterations):
        new_q = bellman_backup(transitions, rewards, q, gamma)
        change = np.abs(new_q - q).max() if new_q.size else 0.0
        q = new_q
        if change < tolerance:
            return q, greedy_policy(q)
    raise RuntimeError(f"value iteration did not converge to {tolerance} in {max_iterations} sweeps")
    ### END SOLUTION
