"""How far a learned model is from the true MDP: the total variation distance per state-action.

A model predicts, for each state-action, a distribution over what happens next: the episode
continues in some s', or it ends.  Its error at (s, a) is the total variation distance between
that distribution and the true one,

    TV(s, a) = 1/2 * ( sum_s' |P_model(s' | s, a) - P(s' | s, a)| + |end_model(s, a) - end(s, a)| ),

0 when the model is exact and 1 when it puts all its probability where the true MDP puts none.
The agents' models give it as :class:`rldt_course.models.ModelArrays`; an environment that knows
its own dynamics (Gymnasium's FrozenLake, ``FactoredFrozenLakeEnv.true_transitions``) gives the
truth.
"""

from __future__ import annotations

import numpy as np

from rldt_course.models import ModelArrays


def total_variation(model: ModelArrays, transitions: np.ndarray, terminals: np.ndarray) -> np.ndarray:
    """TV(s, a) between a learned model and the true MDP, for every state-action.

    Parameters
    ----------
    model : ModelArrays
        The learned model (``agent.model_arrays()`` for RL-DT, ``agent.model_.to_arrays()`` for R-MAX).
    transitions : numpy.ndarray of shape (S, A, S)
        True P(s' | s, a) of the transitions that continue the episode.
    terminals : numpy.ndarray of shape (S, A)
        True probability that (s, a) ends the episode.

    Returns
    -------
    numpy.ndarray of shape (S, A)
    """
    transitions = np.asarray(transitions, dtype=float)
    terminals = np.asarray(terminals, dtype=float)
    n_states, n_actions = terminals.shape
    if transitions.shape != (n_states, n_actions, n_states):
        raise ValueError(f"transitions has the shape {transitions.shape}; with terminals of shape {terminals.shape} "
                         f"it must be {(n_states, n_actions, n_states)}")
    if model.rewards.shape != (n_states, n_actions):
        raise ValueError(f"the model has {model.rewards.shape} state-actions, the true MDP {(n_states, n_actions)}: "
                         "compare a model of the same environment")
    predicted = model.transitions.toarray().reshape(n_states, n_actions, n_states)
    continuing = np.abs(predicted - transitions).sum(axis=2)
    return 0.5 * (continuing + np.abs(model.terminals - terminals))
