"""Exercise 7 (RL-DT's CHECK-POLICY and exploration bonus), graded against rldt_course.agents.RLDT."""

import gymnasium as gym
import numpy as np
import pytest
import scipy.sparse as sparse
from exercise_cases import graded
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from rldt_course.agents import RLDT
from rldt_course.experiments import run_episode
from rldt_course.grading import Exercise
from rldt_course.models import ModelArrays

EXERCISE = Exercise(
    "ex07_rldt_exploration",
    may_import={"rldt_course.agents": ["RLDT"]},
    graded_reference=["rldt_course.agents:RLDT.check_policy", "rldt_course.agents:RLDT.reachable_states",
                      "rldt_course.agents:RLDT._least_visited"],
)


@st.composite
def models(draw):
    """A sparse learned model (few successors per state-action), a state, and visit counts."""
    n_states, n_actions = draw(st.integers(1, 12)), draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    density = draw(st.sampled_from([0.02, 0.1, 0.3]))
    transitions = rng.random((n_states * n_actions, n_states)) * (rng.random((n_states * n_actions, n_states)) < density)
    sums = transitions.sum(axis=1, keepdims=True)
    transitions = np.divide(transitions, sums, out=np.zeros_like(transitions), where=sums > 0)
    rewards = rng.choice([-1.0, -2.0, 3.0, 4.0, 8.0, 20.0], size=(n_states, n_actions))
    visits = draw(arrays(np.int64, (n_states, n_actions), elements=st.integers(0, 4)))
    state = draw(st.integers(0, n_states - 1))
    rmax = draw(st.sampled_from([10.0, 20.0]))
    return sparse.csr_matrix(transitions), rewards, visits, state, rmax


def reference_agent(transitions, rewards, visits, rmax):
    n_states, n_actions = rewards.shape
    agent = RLDT(gym.spaces.Discrete(n_states), gym.spaces.Discrete(n_actions), rmax=rmax)
    arrays_ = ModelArrays(transitions, rewards, np.zeros_like(rewards))
    agent.model_arrays = lambda: arrays_  # plan on the given model
    agent.visits_ = visits.copy()
    return agent


@pytest.mark.points(3)
@graded(60)
@given(model=models())
def test_reachable_states_match_the_reference(ex, model):
    transitions, rewards, visits, state, rmax = model
    expected = reference_agent(transitions, rewards, visits, rmax).reachable_states(state)
    got = np.asarray(ex.reachable_states(transitions, state, rewards.shape[1]))
    np.testing.assert_array_equal(np.sort(got), expected)
    dense = np.asarray(ex.reachable_states(transitions.toarray(), state, rewards.shape[1]))  # dense models too
    np.testing.assert_array_equal(np.sort(dense), expected)


@pytest.mark.points(2)
@graded(60)
@given(model=models(), threshold=st.sampled_from([0.2, 0.4, 0.9]))
def test_check_policy_matches_the_reference(ex, model, threshold):
    transitions, rewards, visits, state, rmax = model
    agent = reference_agent(transitions, rewards, visits, rmax)
    agent.explore_threshold = threshold
    reachable = agent.reachable_states(state)
    assert bool(ex.check_policy(rewards, reachable, rmax, threshold)) == agent.check_policy(state)


@pytest.mark.points(2)
@graded(60)
@given(model=models())
def test_exploration_bonus_matches_the_reference(ex, model):
    transitions, rewards, visits, state, rmax = model
    agent = reference_agent(transitions, rewards, visits, rmax)
    expected = agent._least_visited(state)
    got = np.asarray(ex.exploration_bonus(visits, agent.reachable_states(state)), dtype=bool)
    np.testing.assert_array_equal(got, expected)


@pytest.mark.points(3)
def test_student_rldt_behaves_like_the_reference_on_the_gridworld(ex):
    returns, modes = ex.run(student_rldt_in_child)
    env = gym.make("rldt_course/GridWorld-v0")
    agent = RLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=5)
    expected = [run_episode(env, agent, seed=episode).reward for episode in range(6)]
    assert list(modes) == list(agent.mode_history_), "the exploration / exploitation modes differ"
    assert returns == expected
    assert "exploration" in modes and modes[-1] == "exploitation"
    assert returns[-1] == env.unwrapped.optimal_return()


def student_rldt_in_child(student):
    env = gym.make("rldt_course/GridWorld-v0")
    agent = student.StudentRLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=5)
    returns = [run_episode(env, agent, seed=episode).reward for episode in range(6)]
    return returns, list(agent.mode_history_)
