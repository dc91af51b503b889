"""The three agents the paper compares (section III): RL-DT, R-MAX and Q-learning.

All three share one interface, for any environment with a ``Discrete`` or ``MultiDiscrete``
observation space and a ``Discrete`` action space::

    action = agent.act(obs)
    agent.observe(obs, action, reward, next_obs, terminated, truncated)
"""

from rldt_course.agents.q_learning import QLearning
from rldt_course.agents.rldt import RLDT
from rldt_course.agents.rmax import RMax

__all__ = ["RLDT", "RMax", "QLearning"]
