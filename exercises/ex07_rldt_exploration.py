# Generated from solutions/ex07_rldt_exploration.py by `python -m rldt_course.grading generate`:
# in the course repository regenerate it instead of editing it.  Students: this copy is yours;
# replace each `raise NotImplementedError(...)` with your code and grade it with
# `python -m pytest --impl=exercises`.  Hints, one at a time:
# `from rldt_course.grading import hint; hint("<module>.<function>")`.
"""Exercise 7: RL-DT's CHECK-POLICY and its exploration bonus (section IV, Algorithm 1).

RL-DT has two modes.  "If the model predicts that the agent can only reach states with rewards
< 40 % of the maximum one-step reward in the domain (given to the algorithm ahead of time) from
any state, then the agent goes into *exploration* mode, exploring the state-actions with the
fewest visits.  If it predicts that it can reach state-actions with better rewards, then it goes
into *exploitation* mode."  In exploration mode "the least visited states are given a reward
bonus to drive the agent to explore them".

As in ``rldt_course.agents.RLDT``, from the agent's current state:

1. the *reachable* states are the states the learned model says can be reached (with
   probability > 0, by any sequence of actions), the current state included;
2. CHECK-POLICY explores when the best predicted reward R(s, a) over the reachable states and
   all actions is below ``explore_threshold * rmax`` (0.4 Rmax);
3. the bonus goes to the reachable state-actions with the fewest visits (all of those tied at
   the minimum); COMPUTE-VALUES then values them as R-MAX values unknown state-actions.

The model's continuing transitions are a matrix of shape (S * A, S) (row ``s * A + a`` holds
P(. | s, a)), sparse in the agent; ``successors`` (given) reads it for you.

At the bottom, ``StudentRLDT`` (given) is the reference agent deciding its mode and bonus with
your functions.  Done right, it behaves exactly like ``RLDT`` from the same seed.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sparse

from rldt_course.agents import RLDT

EXPLORE_THRESHOLD = 0.4  # section IV: explore while only rewards < 40 % of Rmax are reachable


def successors(transitions, state: int, n_actions: int) -> np.ndarray:
    """The states that some action can lead to from ``state`` with probability > 0 (given).

    Parameters
    ----------
    transitions : scipy.sparse matrix or numpy.ndarray of shape (S * A, S)
        Row ``state * n_actions + a`` holds P(. | state, a).
    state : int
    n_actions : int

    Returns
    -------
    numpy.ndarray of int
        Sorted, without repeats.
    """
    rows = transitions[state * n_actions:(state + 1) * n_actions]
    if sparse.issparse(rows):
        rows = rows.toarray()
    return np.flatnonzero(np.asarray(rows).max(axis=0) > 0.0)


def reachable_states(transitions, state: int, n_actions: int) -> np.ndarray:
    """Every state the model can reach from ``state``, ``state`` included (breadth-first search).

    Parameters
    ----------
    transitions : scipy.sparse matrix or numpy.ndarray of shape (S * A, S)
    state : int
    n_actions : int

    Returns
    -------
    numpy.ndarray of int
        The reachable states, sorted.
    """
    # TODO: your code here (replace the raise below).  Stuck? hint('ex07_rldt_exploration.reachable_states') shows hint 1 of 2.
    raise NotImplementedError("reachable_states() is not written yet: see its docstring, or hint('ex07_rldt_exploration.reachable_states') shows hint 1 of 2")


def check_policy(
    rewards: np.ndarray, reachable: np.ndarray, rmax: float, explore_threshold: float = EXPLORE_THRESHOLD
) -> bool:
    """CHECK-POLICY: True (explore) when no reachable state-action is predicted to pay ``explore_threshold * rmax`` or more.

    Parameters
    ----------
    rewards : numpy.ndarray of shape (S, A)
        The model's predicted R(s, a).
    reachable : numpy.ndarray of int
        The reachable states.
    rmax : float
        The maximum one-step reward, given ahead of time.
    explore_threshold : float

    Returns
    -------
    bool
        True for exploration mode, False for exploitation mode.
    """
    # TODO: your code here (replace the raise below).  Stuck? hint('ex07_rldt_exploration.check_policy') shows hint 1 of 1.
    raise NotImplementedError("check_policy() is not written yet: see its docstring, or hint('ex07_rldt_exploration.check_policy') shows hint 1 of 1")


def exploration_bonus(visits: np.ndarray, reachable: np.ndarray) -> np.ndarray:
    """Which state-actions get the exploration bonus: the reachable ones with the fewest visits.

    Parameters
    ----------
    visits : numpy.ndarray of shape (S, A), int
        visits(s, a) of Algorithm 1.
    reachable : numpy.ndarray of int
        The reachable states.

    Returns
    -------
    numpy.ndarray of shape (S, A), bool
        True for every (s, a) with s reachable and visits(s, a) equal to the smallest visit count
        among the reachable state-actions; False elsewhere (unreachable states never get it).
    """
    # TODO: your code here (replace the raise below).  Stuck? hint('ex07_rldt_exploration.exploration_bonus') shows hint 1 of 2.
    raise NotImplementedError("exploration_bonus() is not written yet: see its docstring, or hint('ex07_rldt_exploration.exploration_bonus') shows hint 1 of 2")


# --------------------------------------------------------------------------------------------
# Given: your functions inside the reference agent (nothing to write below).
# --------------------------------------------------------------------------------------------
class StudentRLDT(RLDT):
    """``rldt_course.agents.RLDT`` choosing its mode and exploration bonus with your functions."""

    name = "RL-DT (yours)"

    def reachable_states(self, state: int) -> np.ndarray:
        return reachable_states(self.model_arrays().transitions, state, self.n_actions)

    def check_policy(self, state: int) -> bool:
        arrays = self.model_arrays()
        return check_policy(arrays.rewards, self.reachable_states(state), self.rmax, self.explore_threshold)

    def _least_visited(self, state: int) -> np.ndarray:
        return exploration_bonus(self.visits_, self.reachable_states(state))
