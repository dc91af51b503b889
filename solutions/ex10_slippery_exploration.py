"""Exercise 10: a patient exploration rule for RL-DT on the slippery lake (notebook 10).

On Gymnasium's FrozenLake with slippery ice (``rldt_course/FactoredFrozenLake-v0``,
``is_slippery=True``) a move goes the intended way a third of the time.  RL-DT's CHECK-POLICY
explores only while its model predicts that rewards below 40 % of Rmax are all it can reach.  The
first time it reaches the goal (reward 1 = Rmax), the goal becomes reachable in its model and it
exploits from then on, on a model learned from a handful of visits per state-action and far from
the true lake.  The paper warns of this: RL-DT "may stop exploring before it has found the
optimal policy".

Make it patient.  Keep the paper's reason to explore, and add a second one: explore while some
state-action of a state the agent has already been in has been tried fewer than ``min_visits``
times.  (States it has never been in, such as the holes and the goal, where every episode ends,
can never be tried: they must not keep it exploring for ever.)  While it explores, RL-DT's
exploration bonus drives it to the least-visited state-actions, so the rule fills the model in
before the agent settles on a policy.

1. ``acted_in(visits)``: which states the agent has acted in;
2. ``keep_exploring(visits, min_visits)``: the second reason, from the visit counts alone;
3. ``PatientRLDT.check_policy(state)``: True (explore) for the paper's reason or for yours.

The grade checks ``keep_exploring`` on many visit tables and runs your ``PatientRLDT`` beside the
reference one on a seeded trial of the slippery lake (the same modes, step for step).  Notebook 10
then measures what patience buys: your agent's cumulative reward and model error against RL-DT's
and the reference rule's, on the same seeds.  Try other rules there too (another ``min_visits``,
another reason to explore): the measurement, not the grade, says whether one recovers.
"""

from __future__ import annotations

import numpy as np

from rldt_course.agents import RLDT

MIN_VISITS = 5  # tries of every state-action of a state the agent has been in, before it may exploit


def acted_in(visits: np.ndarray) -> np.ndarray:
    """Bool (S,): the states with at least one visit to one of their state-actions.

    Parameters
    ----------
    visits : numpy.ndarray of shape (S, A)
        How often each state-action was tried (``agent.visits_``).
    """
    ### HINT: a state has been acted in when its row of visits has a non-zero sum.
    ### BEGIN SOLUTION
    return np.asarray(visits).sum(axis=1) > 0
    ### END SOLUTION


def keep_exploring(visits: np.ndarray, min_visits: int = MIN_VISITS) -> bool:
    """True while some state-action of a state already acted in has fewer than ``min_visits`` visits.

    Parameters
    ----------
    visits : numpy.ndarray of shape (S, A)
        How often each state-action was tried (``agent.visits_``).
    min_visits : int
        The tries each state-action of a visited state needs.

    Returns
    -------
    bool
        False when no state has been acted in yet.
    """
    ### HINT: look only at the rows of the states acted_in(visits) finds; with none, there is nothing to try.
    ### BEGIN SOLUTION
    visits = np.asarray(visits)
    rows = acted_in(visits)
    return bool(rows.any() and visits[rows].min() < min_visits)
    ### END SOLUTION


class PatientRLDT(RLDT):
    """RL-DT that keeps exploring until every state-action of the states it has been in is tried ``min_visits`` times."""

    name = "RL-DT, patient"

    def __init__(self, observation_space, action_space, *, min_visits: int = MIN_VISITS, **kwargs):
        super().__init__(observation_space, action_space, **kwargs)
        self.min_visits = min_visits

    def check_policy(self, state: int) -> bool:
        """True (explore) for the paper's reason (``RLDT.check_policy``) or while ``keep_exploring`` says so."""
        ### HINT: super().check_policy(state) is the paper's rule; self.visits_ holds the visit counts.
        ### BEGIN SOLUTION
        return super().check_policy(state) or keep_exploring(self.visits_, self.min_visits)
        ### END SOLUTION
