"""Choosing an action from action values, with seeded tie-breaking."""

from __future__ import annotations

import numpy as np


def greedy_action(q_row: np.ndarray, rng: np.random.Generator) -> int:
    """argmax_a Q(s, a) (eq. 2), breaking ties uniformly at random with the agent's own generator.

    Ties are common early on (all values start equal), and always picking the lowest action
    would make an agent walk into the same wall forever.
    """
    # In plain Python: a handful of actions, every step (the same floats as numpy's max and >=).
    values = q_row.tolist()
    threshold = max(values) - 1e-9
    best = [action for action, value in enumerate(values) if value >= threshold]
    return best[0] if len(best) == 1 else int(rng.choice(best))
