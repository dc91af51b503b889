"""Exercise 4 (relative effects and eq. 3), graded against rldt_course.models.TreeModel."""

import gymnasium as gym
import numpy as np
import pytest
from exercise_cases import graded, gridworld_experiences
from hypothesis import given, strategies as st

from rldt_course.agents import RLDT
from rldt_course.envs.gridworld import GridWorldEnv
from rldt_course.experiments import run_episode
from rldt_course.grading import Exercise
from rldt_course.models import TreeModel
from rldt_course.spaces import StateSpace

EXERCISE = Exercise(
    "ex04_relative_effects",
    may_import={"rldt_course.agents": ["RLDT"], "rldt_course.models": ["ModelArrays", "TreeModel"]},
    graded_reference=["rldt_course.models:TreeModel.predict", "rldt_course.models:TreeModel.to_arrays",
                      "rldt_course.models:TreeModel._feature_transitions"],
)


class GivenPrediction:
    """A stand-in tree that predicts a fixed distribution of changes."""

    def __init__(self, distribution):
        self.distribution = distribution
        self.n_experiences_ = 1

    def predict(self, x):
        return dict(self.distribution)


def assert_same_distribution(got, expected):
    got = {tuple(int(v) for v in k): p for k, p in got.items() if p > 0}
    assert set(got) == set(expected), f"next states {sorted(got)} but expected {sorted(expected)}"
    for state, probability in expected.items():
        assert got[state] == pytest.approx(probability, abs=1e-12), f"P({state}) = {got[state]}, expected {probability}"


@st.composite
def feature_predictions(draw):
    n_features = draw(st.integers(1, 3))
    nvec = draw(st.lists(st.integers(1, 5), min_size=n_features, max_size=n_features))
    state = [draw(st.integers(0, n - 1)) for n in nvec]
    predictions = []
    for _ in range(n_features):
        changes = draw(st.lists(st.integers(-3, 3), min_size=1, max_size=4, unique=True))
        weights = np.array(draw(st.lists(st.integers(0, 5), min_size=len(changes), max_size=len(changes)))) + 0.0
        if weights.sum() == 0:
            weights[0] = 1.0
        predictions.append(dict(zip(changes, (weights / weights.sum()).tolist())))
    return tuple(state), predictions, tuple(nvec)


@pytest.mark.points(1)
@graded(40)
@given(pair=st.integers(1, 4).flatmap(lambda n: st.tuples(st.lists(st.integers(0, 9), min_size=n, max_size=n),
                                                            st.lists(st.integers(0, 9), min_size=n, max_size=n))))
def test_relative_effect(ex, pair):
    state, next_state = pair
    assert tuple(ex.relative_effect(state, next_state)) == tuple(b - a for a, b in zip(state, next_state))


@pytest.mark.points(2)
def test_model_training_data_relative_and_absolute(ex):
    X_expected, targets = gridworld_experiences(n_steps=120, seed=1)
    experiences = targets["experiences"]
    X, relative = ex.model_training_data(experiences, relative=True)
    np.testing.assert_array_equal(np.asarray(X), X_expected)
    assert [list(t) for t in relative] == [targets["x"], targets["y"]]
    _, absolute = ex.model_training_data(experiences, relative=False)
    assert [list(t) for t in absolute] == [[e[3][0] for e in experiences], [e[3][1] for e in experiences]]


@pytest.mark.points(3)
@graded(60)
@given(case=feature_predictions(), action=st.integers(0, 2))
def test_combine_feature_predictions_is_eq3_inside_the_space(ex, case, action):
    state, predictions, nvec = case
    model = TreeModel(StateSpace(nvec), n_actions=3)
    model.feature_trees_ = [GivenPrediction(p) for p in predictions]
    expected, _, _ = model.predict(state, action)
    assert_same_distribution(ex.combine_feature_predictions(state, predictions, nvec), expected)


@pytest.mark.points(2)
@graded(10)
@given(seed=st.integers(0, 1000), n_steps=st.integers(1, 150))
def test_predict_next_states_matches_the_tree_model(ex, seed, n_steps):
    env = GridWorldEnv()
    space = StateSpace((env.width, env.height))
    model = TreeModel(space, n_actions=4)
    for state, action, reward, next_state, terminated in gridworld_experiences(n_steps, seed)[1]["experiences"]:
        model.add(state, action, reward, next_state, terminated)
    for x in range(env.width):
        for y in range(env.height):
            for action in range(4):
                expected, _, _ = model.predict((x, y), action)
                got = ex.predict_next_states(model.feature_trees_, (x, y), action, space.nvec)
                assert_same_distribution(got, expected)


@pytest.mark.points(2)
def test_rldt_planning_with_the_student_model_learns_the_gridworld(ex):
    returns, mine = ex.run(rldt_with_student_model_in_child)
    assert returns[-3:] == [GridWorldEnv().optimal_return()] * 3, f"returns per episode: {returns}"
    # The same seed with the reference's model: the same episodes and the same model arrays.
    env = gym.make("rldt_course/GridWorld-v0")
    agent = RLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=0)
    expected = [run_episode(env, agent, seed=episode).reward for episode in range(8)]
    assert returns == expected, "RL-DT planning with your model acts differently from the reference"
    reference = agent.model_.to_arrays()
    np.testing.assert_allclose(mine["transitions"], reference.transitions.toarray(), atol=1e-12)
    np.testing.assert_allclose(mine["rewards"], reference.rewards)
    np.testing.assert_allclose(mine["terminals"], reference.terminals)


def rldt_with_student_model_in_child(student):
    env = gym.make("rldt_course/GridWorld-v0")
    agent = student.rldt_with_student_model(env.observation_space, env.action_space,
                                            rmax=env.unwrapped.max_reward, seed=0)
    returns = [run_episode(env, agent, seed=episode).reward for episode in range(8)]
    arrays = agent.model_.to_arrays()
    return returns, {"transitions": arrays.transitions, "rewards": arrays.rewards, "terminals": arrays.terminals}
