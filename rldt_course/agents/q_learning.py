"""Q-LEARNING (Watkins), the model-free baseline of section III, with epsilon-greedy exploration."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from rldt_course.agents.action_selection import greedy_action
from rldt_course.planning import GAMMA
from rldt_course.spaces import (
    LastStateIndex, StateSpace, check_action, check_gamma, check_reward, check_table_size, n_actions_of,
)


class QLearning:
    """Q-LEARNING as the paper runs it: alpha = 0.3, epsilon = 0.1, action values initialised to 0.

    Parameters
    ----------
    observation_space : gymnasium.spaces.Discrete or MultiDiscrete
        The factored discrete state space.
    action_space : gymnasium.spaces.Discrete
        The actions.
    alpha : float
        Learning rate (section III: 0.3).
    epsilon : float
        Chance of a uniformly random exploration action (section III: 0.1).
    gamma : float
        Discount factor.
    initial_q : float
        Initial action value (section III: 0).
    seed : int, optional
        Seeds the agent's own generator (exploration and tie-breaking).
    rmax : float, optional
        Ignored: accepted so the three agents can be built the same way.
    """

    name = "Q-LEARNING"

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        *,
        alpha: float = 0.3,
        epsilon: float = 0.1,
        gamma: float = GAMMA,
        initial_q: float = 0.0,
        seed: int | None = None,
        rmax: float | None = None,
    ):
        self.state_space = StateSpace.from_gym(observation_space)
        self._state_index = LastStateIndex(self.state_space)  # each observation indexed once, not three times
        self.n_actions = n_actions_of(action_space)
        check_table_size(self.state_space, self.n_actions, 2, "Q-LEARNING")
        if not 0.0 < alpha <= 1.0:
            raise ValueError(f"alpha={alpha} must be in (0, 1]")
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon={epsilon} must be a probability in [0, 1]")
        if not np.isfinite(initial_q):
            raise ValueError(f"initial_q={initial_q!r} must be a finite number (section III: 0)")
        self.alpha = alpha
        self.epsilon = epsilon
        self.gamma = check_gamma(gamma, allow_one=True)  # no planning: an undiscounted episodic task is fine
        self.initial_q = initial_q
        self.seed = seed
        self.rng_ = np.random.default_rng(seed)
        self.q_ = np.full((self.state_space.n_states, self.n_actions), float(initial_q))
        self.visits_ = np.zeros((self.state_space.n_states, self.n_actions), dtype=np.int64)

    def act(self, observation) -> int:
        """Epsilon-greedy: a random action with probability epsilon, else argmax_a Q(s, a)."""
        state = self._state_index(observation)
        if self.rng_.random() < self.epsilon:
            return int(self.rng_.integers(self.n_actions))
        return greedy_action(self.q_[state], self.rng_)

    def observe(self, observation, action, reward: float, next_observation, terminated: bool, truncated: bool) -> None:
        """The Q-learning update: Q(s, a) += alpha * (r + gamma * max_a' Q(s', a') - Q(s, a))."""
        reward = check_reward(reward)
        state = self._state_index(observation)
        next_state = self._state_index(next_observation)
        action = check_action(action, self.n_actions)
        self.visits_[state, action] += 1
        # A terminal transition has no future; a truncated one (time limit) does.
        future = 0.0 if terminated else self.gamma * self.q_[next_state].max()
        self.q_[state, action] += self.alpha * (reward + future - self.q_[state, action])

    def q_values(self, observation) -> np.ndarray:
        """Q(s, .) for one observation."""
        return self.q_[self.state_space.state_index(observation)].copy()
