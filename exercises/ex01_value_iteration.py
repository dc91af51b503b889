# Generated from solutions/ex01_value_iteration.py by `python -m rldt_course.grading generate`:
# in the course repository regenerate it instead of editing it.  Students: this copy is yours;
# replace each `raise NotImplementedError(...)` with your code and grade it with
# `python -m pytest --impl=exercises`.  Hints, one at a time:
# `from rldt_course.grading import hint; hint("<module>.<function>")`.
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
    # TODO: your code here (replace the raise below).  Stuck? hint('ex01_value_iteration.state_values') shows hint 1 of 2.
    raise NotImplementedError("state_values() is not written yet: see its docstring, or hint('ex01_value_iteration.state_values') shows hint 1 of 2")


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
    # TODO: your code here (replace the raise below).  Stuck? hint('ex01_value_iteration.bellman_backup') shows hint 1 of 3.
    raise NotImplementedError("bellman_backup() is not written yet: see its docstring, or hint('ex01_value_iteration.bellman_backup') shows hint 1 of 3")


def greedy_policy(q: np.ndarray) -> np.ndarray:
    """Eq. 2: pi(s) = argmax_a Q(s, a), the lowest action among equal values.

    Parameters
    ----------
    q : numpy.ndarray of shape (S, A)

    Returns
    -------
    numpy.ndarray of shape (S,), int
    """
    # TODO: your code here (replace the raise below).  Stuck? hint('ex01_value_iteration.greedy_policy') shows hint 1 of 2.
    raise NotImplementedError("greedy_policy() is not written yet: see its docstring, or hint('ex01_value_iteration.greedy_policy') shows hint 1 of 2")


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
    # TODO: your code here (replace the raise below).  Stuck? hint('ex01_value_iteration.value_iteration') shows hint 1 of 3.
    raise NotImplementedError("value_iteration() is not written yet: see its docstring, or hint('ex01_value_iteration.value_iteration') shows hint 1 of 3")
