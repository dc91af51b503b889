"""Gymnasium's Taxi and FrozenLake with factored states: the same dynamics, observed as features."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rldt_course  # noqa: F401  (registers the environments)
from rldt_course.envs.toy_text import FactoredFrozenLakeEnv, FactoredTaxiEnv


@pytest.mark.parametrize("env_id, kwargs", [
    ("rldt_course/FactoredTaxi-v0", {}),
    ("rldt_course/FactoredFrozenLake-v0", {"is_slippery": False}),
    ("rldt_course/FactoredFrozenLake-v0", {"is_slippery": True}),
])
def test_the_factored_envs_pass_gymnasiums_checker(env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    check_env(env.unwrapped)
    assert isinstance(env.observation_space, gym.spaces.MultiDiscrete)


def test_taxi_observes_gymnasiums_state_decoded_and_steps_like_it():
    ours = FactoredTaxiEnv()
    theirs = gym.make("Taxi-v3").unwrapped
    observation, _ = ours.reset(seed=3)
    state, _ = theirs.reset(seed=3)
    assert list(observation) == list(theirs.decode(state))
    for action in [0, 1, 2, 3, 4, 5, 1, 1, 3]:
        observation, reward, terminated, _, _ = ours.step(action)
        state, expected_reward, expected_terminated, _, _ = theirs.step(action)
        assert list(observation) == list(theirs.decode(state))
        assert (reward, terminated) == (expected_reward, expected_terminated)
    assert ours.max_reward == 20.0 and gym.spec("rldt_course/FactoredTaxi-v0").max_episode_steps == 200


def test_frozen_lake_observes_row_and_column_and_knows_its_true_dynamics():
    lake = FactoredFrozenLakeEnv(is_slippery=True)
    observation, _ = lake.reset(seed=0)
    assert list(observation) == [0, 0] and lake.max_reward == 1.0
    transitions, rewards, terminals = lake.true_transitions()
    np.testing.assert_allclose(transitions.sum(axis=2) + terminals, 1.0)
    # From the start, LEFT: the intended move is blocked by the border, or a slip up (blocked) or down.
    assert transitions[0, 0, 0] == pytest.approx(2 / 3) and transitions[0, 0, 4] == pytest.approx(1 / 3)
    # Next to the goal (row 3, column 2), RIGHT reaches it a third of the time.
    assert rewards[lake.state_index((3, 2)), 2] == pytest.approx(1 / 3)
    solid = FactoredFrozenLakeEnv(is_slippery=False)
    solid.reset(seed=0)
    assert list(solid.step(1)[0]) == [1, 0]  # DOWN moves one row down
    with pytest.raises(ValueError, match="render_mode"):
        FactoredFrozenLakeEnv(render_mode="rgb_array")
