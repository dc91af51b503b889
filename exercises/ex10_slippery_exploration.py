# Generated from solutions/ex10_slippery_exploration.py by `python -m rldt_course.grading generate`:
# in the course repository regenerate it instead of editing it.  Students: this copy is yours;
# replace each `raise NotImplementedError(...)` with your code and grade it with
# `python -m pytest --impl=exercises`.  Hints, one at a time:
# `from rldt_course.grading import hint; hint("<module>.<function>")`.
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
    # TODO: your code here (replace the raise below).  Stuck? hint('ex10_slippery_exploration.acted_in') shows hint 1 of 1.
    raise NotImplementedError("acted_in() is not written yet: see its docstring, or hint('ex10_slippery_exploration.acted_in') shows hint 1 of 1")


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
    # TODO: your code here (replace the raise below).  Stuck? hint('ex10_slippery_exploration.keep_exploring') shows hint 1 of 1.
    raise NotImplementedError("keep_exploring() is not written yet: see its docstring, or hint('ex10_slippery_exploration.keep_exploring') shows hint 1 of 1")


class PatientRLDT(RLDT):
    """RL-DT that keeps exploring until every state-action of the states it has been in is tried ``min_visits`` times."""

    name = "RL-DT, patient"

    def __init__(self, observation_space, action_space, *, min_visits: int = MIN_VISITS, **kwargs):
        super().__init__(observation_space, action_space, **kwargs)
        self.min_visits = min_visits

    def check_policy(self, state: int) -> bool:
        """True (explore) for the paper's reason (``RLDT.check_policy``) or while ``keep_exploring`` says so."""
        # TODO: your code here (replace the raise below).  Stuck? hint('ex10_slippery_exploration.PatientRLDT.check_policy') shows hint 1 of 1.
        raise NotImplementedError("check_policy() is not written yet: see its docstring, or hint('ex10_slippery_exploration.PatientRLDT.check_policy') shows hint 1 of 1")
