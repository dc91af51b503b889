"""Exercise 10 (a patient exploration rule for RL-DT on the slippery lake), graded against the reference rule.

The rule's helper is checked against its definition; the agent against RL-DT (with nothing left to
try it must be RL-DT) and against the reference solution's agent on a seeded trial of the slippery
FrozenLake (the same modes and rewards, step for step).  Its gain over RL-DT is measured in notebook 10.
"""

import gymnasium as gym
import numpy as np
import pytest
from exercise_cases import graded
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from rldt_course import grading
from rldt_course.agents import RLDT
from rldt_course.experiments import make_agent, run_episode, trial_seeds

LAKE = "rldt_course/FactoredFrozenLake-v0"  # slippery by default
N_EPISODES = 6  # enough to reach the goal or a hole a few times, and to explore past RL-DT's first goal


def defined_keep_exploring(visits, min_visits):
    acted_in = visits.sum(axis=1) > 0
    return bool(acted_in.any() and visits[acted_in].min() < min_visits)


@pytest.mark.points(2)
@graded(60)
@given(visits=arrays(np.int64, st.tuples(st.integers(1, 8), st.integers(1, 4)), elements=st.integers(0, 3)))
def test_acted_in_finds_the_states_with_a_visit(ex, visits):
    got = np.asarray(ex.acted_in(visits.copy()), dtype=bool)
    np.testing.assert_array_equal(got, visits.sum(axis=1) > 0)


@pytest.mark.points(2)
@graded(80)
@given(visits=arrays(np.int64, st.tuples(st.integers(1, 8), st.integers(1, 4)), elements=st.integers(0, 6)),
       min_visits=st.integers(0, 6))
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
    returns = []
    for agent in (RLDT(env.observation_space, env.action_space, rmax=10.0, seed=4),
                  ex.PatientRLDT(env.observation_space, env.action_space, rmax=10.0, seed=4, min_visits=0)):
        returns.append([run_episode(env, agent, seed=episode).reward for episode in range(5)])
    assert returns[0] == returns[1], "with min_visits=0 PatientRLDT must explore exactly when RL-DT does"


@pytest.mark.slow
@pytest.mark.points(2)
@pytest.mark.timeout(300)
def test_the_patient_agent_explores_like_the_reference_on_the_slippery_lake(ex):
    reference = grading.load_exercise("ex10_slippery_exploration", "solutions")
    runs = []
    for agent_class in (reference.PatientRLDT, ex.PatientRLDT):
        env = gym.make(LAKE)
        env_seed, agent_seed = trial_seeds(0, 0)
        agent = make_agent(agent_class, env, agent_seed)
        rewards = [run_episode(env, agent, seed=env_seed if episode == 0 else None).reward for episode in range(N_EPISODES)]
        runs.append((rewards, agent.mode_history_))
    (expected_rewards, expected_modes), (rewards, modes) = runs
    step = next((i for i, (e, m) in enumerate(zip(expected_modes, modes)) if e != m), None)
    assert step is None and len(modes) == len(expected_modes), (
        f"on the slippery lake your agent's mode differs from the reference's first at step {step}: "
        "explore for the paper's reason or while keep_exploring(self.visits_, self.min_visits) holds"
    )
    assert rewards == expected_rewards
