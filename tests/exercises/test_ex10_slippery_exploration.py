"""Exercise 10 (a patient exploration rule for RL-DT on the slippery lake), graded against the reference rule.

The helpers are checked against their definitions; the agent against RL-DT (with nothing left to
try it must be RL-DT) and against the reference rule on a seeded trial of the slippery FrozenLake
(the same modes and rewards, step for step).  Its gain over RL-DT is measured in notebook 10.
The reference rule lives here, in the grader: nothing in ``rldt_course`` implements it.
"""

import gymnasium as gym
import numpy as np
import pytest
from exercise_cases import graded
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from rldt_course.agents import RLDT
from rldt_course.experiments import make_agent, run_episode, trial_seeds
from rldt_course.grading import Exercise

EXERCISE = Exercise(
    "ex10_slippery_exploration",
    may_import={"rldt_course.agents": ["RLDT"]},
)
LAKE = "rldt_course/FactoredFrozenLake-v0"  # slippery by default
N_EPISODES = 4  # enough to reach the goal or a hole a few times, and to explore past RL-DT's first goal
MIN_VISITS = 5  # the exercise's default
# RL-DT plans after almost every step on the slippery lake (its model changes with each slip): the run
# in the child takes seconds, more than the default per-test time on a slow or busy machine.
LAKE_SECONDS = 60.0


def defined_acted_in(visits):
    return visits.sum(axis=1) > 0


def defined_keep_exploring(visits, min_visits):
    rows = defined_acted_in(visits)
    return bool(rows.any() and visits[rows].min() < min_visits)


class ReferencePatientRLDT(RLDT):
    """The reference rule: the paper's reason to explore, or a state-action of a visited state tried too rarely."""

    def __init__(self, observation_space, action_space, *, min_visits: int = MIN_VISITS, **kwargs):
        super().__init__(observation_space, action_space, **kwargs)
        self.min_visits = min_visits

    def check_policy(self, state: int) -> bool:
        return super().check_policy(state) or defined_keep_exploring(self.visits_, self.min_visits)


visit_tables = arrays(np.int64, st.tuples(st.integers(1, 8), st.integers(1, 4)), elements=st.integers(0, 6))


@pytest.mark.points(2)
@graded(60)
@given(visits=visit_tables)
def test_acted_in_finds_the_states_with_a_visit(ex, visits):
    got = np.asarray(ex.acted_in(visits.copy()), dtype=bool)
    np.testing.assert_array_equal(got, defined_acted_in(visits))


@pytest.mark.points(2)
@graded(80)
@given(visits=visit_tables, min_visits=st.integers(0, 6))
def test_keep_exploring_matches_its_definition(ex, visits, min_visits):
    assert bool(ex.keep_exploring(visits.copy(), min_visits)) == defined_keep_exploring(visits, min_visits)


@pytest.mark.points(2)
def test_keep_exploring_ignores_states_never_acted_in(ex):
    visits = np.array([[9, 9], [0, 0], [0, 0]])  # the agent has only been in state 0: the others may be holes
    assert not ex.keep_exploring(visits, 5)
    assert ex.keep_exploring(np.array([[9, 4], [0, 0]]), 5)


@pytest.mark.points(2)
def test_with_nothing_left_to_try_the_patient_agent_is_rldt(ex):
    env = gym.make("rldt_course/GridWorld-v0")
    agent = RLDT(env.observation_space, env.action_space, rmax=10.0, seed=4)
    expected = [run_episode(env, agent, seed=episode).reward for episode in range(5)]
    assert ex.run(gridworld_returns_in_child) == expected, (
        "with min_visits=0 PatientRLDT must explore exactly when RL-DT does")


def gridworld_returns_in_child(student):
    env = gym.make("rldt_course/GridWorld-v0")
    agent = student.PatientRLDT(env.observation_space, env.action_space, rmax=10.0, seed=4, min_visits=0)
    return [run_episode(env, agent, seed=episode).reward for episode in range(5)]


def lake_run(agent_class):
    env = gym.make(LAKE)
    env_seed, agent_seed = trial_seeds(0, 0)
    agent = make_agent(agent_class, env, agent_seed)
    rewards = [run_episode(env, agent, seed=env_seed if episode == 0 else None).reward for episode in range(N_EPISODES)]
    return rewards, list(agent.mode_history_)


def lake_run_in_child(student):
    return lake_run(student.PatientRLDT)


@pytest.mark.slow
@pytest.mark.points(2)
def test_the_patient_agent_explores_like_the_reference_on_the_slippery_lake(ex):
    expected_rewards, expected_modes = lake_run(ReferencePatientRLDT)
    ex.start_test(LAKE_SECONDS)
    rewards, modes = ex.run(lake_run_in_child)
    step = next((i for i, (e, m) in enumerate(zip(expected_modes, modes)) if e != m), None)
    assert step is None and len(modes) == len(expected_modes), (
        f"on the slippery lake your agent's mode differs from the reference's first at step {step}: "
        "explore for the paper's reason or while keep_exploring(self.visits_, self.min_visits) holds"
    )
    assert list(rewards) == expected_rewards
