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
    best = -1
    for action, value in enumerate(values):
        if value >= threshold:
            if best >= 0:  # a tie: draw among all the best
                ties = [a for a, v in enumerate(values) if v >= threshold]
                # (The draw of rng.choice(ties), which takes integers(0, len(ties)) from the generator, without
                # making an array of the list first: a quarter of its cost.)
                return ties[int(rng.integers(len(ties)))]
            best = action
    if best < 0:
        raise ValueError(f"no action value is comparable: Q(s, .) = {values}; the values must not be NaN")
    return best
