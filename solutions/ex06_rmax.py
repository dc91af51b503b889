"""Exercise 6: R-MAX's known / unknown test and its optimistic model (section III).

R-MAX "records the number of visits to each state-action in the domain.  State-actions with
more than M visits are considered *known*, while ones with fewer visits are *unknown* and need
to be explored.  The agent is driven to explore the unknown state-actions by assuming they have
the maximum reward in the domain."

Here a state-action is known once it has been visited at least M (``known_threshold``) times,
as in ``rldt_course.agents.RMax``.  An unknown one is valued as if it paid the maximum one-step
reward Rmax forever: Q = Rmax / (1 - gamma).  In the model handed to value iteration that means:
no continuing transitions, no chance of ending, and the reward Rmax / (1 - gamma), so that
eq. 1 gives exactly Q(s, a) = Rmax / (1 - gamma) there.

Models are dense here: ``transitions`` (S, A, S) of continuing moves, ``rewards`` (S, A),
``terminals`` (S, A) the probability that the episode ends.

At the bottom, ``StudentRMax`` (given) is ``rldt_course.agents.RMax`` planning on your
optimistic model; the tests compare it with the reference agent.
"""

from __future__ import annotations

import numpy as np

from rldt_course.agents import RMax
from rldt_course.planning import value_iteration

GAMMA = 0.99


def known_state_actions(visits: np.ndarray, known_threshold: int) -> np.ndarray:
    """Which state-actions are known: visited at least ``known_threshold`` (M) times.

    Parameters
    ----------
    visits : numpy.ndarray of shape (S, A), int
    known_threshold : int
        M, at least 1.

    Returns
    -------
    numpy.ndarray of shape (S, A), bool
    """
    if known_threshold < 1:
        raise ValueError(f"known_threshold={known_threshold} must be at least 1 visit")
    ### HINT 1: A state-action is known once it was tried known_threshold times.
    ### BEGIN SOLUTION
    return np.asarray(visits) >= known_threshold
    ### END SOLUTION


def optimistic_value(rmax: float, gamma: float = GAMMA) -> float:
    """The value of receiving ``rmax`` at every step forever: rmax / (1 - gamma)."""
    ### HINT 1: R-MAX values an unknown state-action as if it paid rmax at every step forever, discounted: a
    ### HINT 1: geometric series.
    ### BEGIN SOLUTION
    return float(rmax) / (1.0 - gamma)
    ### END SOLUTION


def optimistic_model(
    transitions: np.ndarray,
    rewards: np.ndarray,
    terminals: np.ndarray,
    known: np.ndarray,
    rmax: float,
    gamma: float = GAMMA,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """R-MAX's model: the learned model where known, optimism where unknown.

    Parameters
    ----------
    transitions : numpy.ndarray of shape (S, A, S)
        Learned P(s' | s, a) of continuing moves.
    rewards, terminals : numpy.ndarray of shape (S, A)
        Learned R(s, a) and P(episode ends | s, a).
    known : numpy.ndarray of shape (S, A), bool
    rmax : float
        The maximum one-step reward.
    gamma : float

    Returns
    -------
    transitions, rewards, terminals : numpy.ndarray
        New arrays (the inputs are not changed): for every unknown (s, a) the transition row is
        all zeros, the terminal probability 0 and the reward ``optimistic_value(rmax, gamma)``;
        known state-actions keep their learned values.
    """
    known = np.asarray(known, dtype=bool)
    ### HINT 1: Known state-actions keep the learned model; unknown ones become a self-loop paying the
    ### HINT 1: optimistic value once.
    ### HINT 2: Build new arrays (do not change the inputs): choose, entry by entry, between the learned and
    ### HINT 2: the optimistic value with the known mask.
    ### HINT 3: The transitions have one more axis than the mask: give the mask a trailing axis so it
    ### HINT 3: broadcasts.
    ### BEGIN SOLUTION
    value = optimistic_value(rmax, gamma)
    new_transitions = np.where(known[:, :, None], transitions, 0.0)
    new_rewards = np.where(known, rewards, value)
    new_terminals = np.where(known, terminals, 0.0)
    return new_transitions, new_rewards, new_terminals
    ### END SOLUTION


# --------------------------------------------------------------------------------------------
# Given: your optimism inside the reference agent (nothing to write below).
# --------------------------------------------------------------------------------------------
class StudentRMax(RMax):
    """``rldt_course.agents.RMax`` whose values come from value iteration on your ``optimistic_model``."""

    name = "R-MAX (yours)"

    def compute_values(self) -> None:
        arrays = self.model_.to_arrays()
        n_states, n_actions = arrays.rewards.shape
        dense = arrays.transitions.toarray().reshape(n_states, n_actions, n_states)
        known = known_state_actions(self.model_.visits_, self.known_threshold)
        transitions, rewards, terminals = optimistic_model(
            dense, arrays.rewards, arrays.terminals, known, self.rmax, self.gamma
        )
        # The learned transitions already leave out the chance that the episode ends, so the
        # terminal probabilities are not passed again (they would be counted twice).
        self.q_, _ = value_iteration(transitions, rewards, gamma=self.gamma, initial_q=self.q_)
        self._model_changed = False
