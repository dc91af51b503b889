# Generated from solutions/ex05_q_learning.py by `python -m rldt_course.grading generate`:
# in the course repository regenerate it instead of editing it.  Students: this copy is yours;
# replace each `raise NotImplementedError(...)` with your code and grade it with
# `python -m pytest --impl=exercises`.  Hints, one at a time:
# `from rldt_course.grading import hint; hint("<module>.<function>")`.
"""Exercise 5: the Q-learning update and epsilon-greedy action choice (section III).

Q-LEARNING, the paper's model-free baseline, keeps a value Q(s, a) for every state-action and,
after each step (s, a, r, s'), moves it toward the one-step target:

    Q(s, a) <- Q(s, a) + alpha * (r + gamma * max_a' Q(s', a') - Q(s, a)),

where a terminal step (the episode ended) has no future: its target is just r.  It explores
epsilon-greedily: "the agent takes a random exploration action epsilon percent of the time
and takes the optimal action the rest of the time" (alpha = 0.3, epsilon = 0.1 in the paper).

At the bottom, ``StudentQLearning`` (given) is ``rldt_course.agents.QLearning`` acting and
learning with your two functions.  Written as the docstrings say, it makes exactly the same
choices as the reference agent from the same seed; the tests check that.
"""

from __future__ import annotations

import numpy as np

from rldt_course.agents import QLearning

ALPHA = 0.3  # section III
EPSILON = 0.1  # section III
GAMMA = 0.99
TIE_TOLERANCE = 1e-9  # action values this close are a tie


def td_target(reward: float, next_q_row: np.ndarray, terminated: bool, gamma: float = GAMMA) -> float:
    """The one-step target r + gamma * max_a' Q(s', a'), or just r when the episode ended.

    Parameters
    ----------
    reward : float
    next_q_row : numpy.ndarray of shape (A,)
        Q(s', .).
    terminated : bool
        True when s' is terminal (a time-limit truncation is not: it still has a future).
    gamma : float

    Returns
    -------
    float
    """
    # TODO: your code here (replace the raise below).  Stuck? hint('ex05_q_learning.td_target') shows hint 1 of 1.
    raise NotImplementedError("td_target() is not written yet: see its docstring, or hint('ex05_q_learning.td_target') shows hint 1 of 1")


def q_learning_update(
    q: np.ndarray,
    state: int,
    action: int,
    reward: float,
    next_state: int,
    terminated: bool,
    alpha: float = ALPHA,
    gamma: float = GAMMA,
) -> float:
    """Apply the Q-learning update to ``q[state, action]`` in place and return the new value.

    Parameters
    ----------
    q : numpy.ndarray of shape (S, A)
        The action values (changed in place).
    state, action, next_state : int
        Flat state indices and the action.
    reward : float
    terminated : bool
    alpha : float
        Learning rate.
    gamma : float

    Returns
    -------
    float
        The updated Q(state, action).
    """
    # TODO: your code here (replace the raise below).  Stuck? hint('ex05_q_learning.q_learning_update') shows hint 1 of 1.
    raise NotImplementedError("q_learning_update() is not written yet: see its docstring, or hint('ex05_q_learning.q_learning_update') shows hint 1 of 1")


def epsilon_greedy(q_row: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
    """Choose an action epsilon-greedily, drawing from ``rng`` in exactly this order:

    1. ``u = rng.random()``; if ``u < epsilon``, return ``int(rng.integers(len(q_row)))``, a
       uniformly random action;
    2. otherwise the greedy action: the actions whose value is at least
       ``q_row.max() - TIE_TOLERANCE`` are the best ones; if there is one, return it, else
       break the tie with ``int(rng.choice(best))`` (``best`` as an array of action indices).

    Parameters
    ----------
    q_row : numpy.ndarray of shape (A,)
        Q(s, .).
    epsilon : float
        Probability of a random action.
    rng : numpy.random.Generator

    Returns
    -------
    int
    """
    q_row = np.asarray(q_row, dtype=np.float64)
    # TODO: your code here (replace the raise below).  Stuck? hint('ex05_q_learning.epsilon_greedy') shows hint 1 of 2.
    raise NotImplementedError("epsilon_greedy() is not written yet: see its docstring, or hint('ex05_q_learning.epsilon_greedy') shows hint 1 of 2")


# --------------------------------------------------------------------------------------------
# Given: your functions inside the reference agent (nothing to write below).
# --------------------------------------------------------------------------------------------
class StudentQLearning(QLearning):
    """``rldt_course.agents.QLearning`` choosing with your ``epsilon_greedy`` and learning with your update."""

    name = "Q-LEARNING (yours)"

    def act(self, observation) -> int:
        state = self.state_space.index(self.state_space.features(observation))
        return epsilon_greedy(self.q_[state], self.epsilon, self.rng_)

    def observe(self, observation, action, reward, next_observation, terminated, truncated) -> None:
        state = self.state_space.index(self.state_space.features(observation))
        next_state = self.state_space.index(self.state_space.features(next_observation))
        self.visits_[state, int(action)] += 1
        q_learning_update(self.q_, state, int(action), float(reward), next_state, bool(terminated), self.alpha, self.gamma)
