"""The Fig. 2 gridworld: Gymnasium API, walls, rewards, pictures, and its exact solution."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rldt_course  # noqa: F401  (registers the environments)
from rldt_course.envs.gridworld import DOWN, LEFT, RIGHT, UP, GridWorldEnv
from rldt_course.planning import value_iteration


def test_check_env_passes():
    check_env(GridWorldEnv(render_mode="rgb_array"))


def test_registered_and_made_through_gymnasium():
    env = gym.make("rldt_course/GridWorld-v0")
    obs, info = env.reset(seed=0)
    assert env.observation_space == gym.spaces.MultiDiscrete([5, 5])
    assert list(obs) == [4, 0]
    assert env.unwrapped.max_reward == 10.0


def test_walls_and_borders_block_moves():
    env = GridWorldEnv()
    assert env.transition(0, 0, LEFT) == (0, 0)  # border
    assert env.transition(2, 0, RIGHT) == (2, 0)  # wall east of (2, 0)
    assert env.transition(3, 0, LEFT) == (3, 0)  # the same wall from the other side
    assert env.transition(2, 2, RIGHT) == (3, 2)  # the door
    assert env.transition(2, 1, UP) == (2, 2)
    assert env.transition(2, 1, DOWN) == (2, 0)


def test_rewards_and_termination():
    env = GridWorldEnv(start=(1, 4))
    env.reset(seed=0)
    obs, reward, terminated, truncated, _ = env.step(LEFT)
    assert list(obs) == [0, 4] and reward == 10.0 and terminated and not truncated
    env = GridWorldEnv(max_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        obs, reward, terminated, truncated, _ = env.step(LEFT)
        assert reward == -1.0 and not terminated
    assert truncated


def test_optimal_return_agrees_with_value_iteration():
    env = GridWorldEnv()
    assert env.optimal_return() == 10.0 - 7.0  # 8 moves through the door
    transitions, rewards = env.true_model()
    q, policy = value_iteration(transitions, rewards, gamma=0.999999, tolerance=1e-9)
    # Following the greedy policy from the start reaches the goal in 8 moves.
    x, y, total = *env.start, 0.0
    for _ in range(20):
        action = policy[x * env.height + y]
        nx, ny = env.transition(x, y, action)
        total += env.goal_reward if (nx, ny) == env.goal else env.step_reward
        x, y = nx, ny
        if (x, y) == env.goal:
            break
    assert total == env.optimal_return()


def test_render_draws_agent_goal_and_walls():
    env = GridWorldEnv(render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    assert image.shape == (5 * 48 + 1, 5 * 48 + 1, 3) and image.dtype == np.uint8
    red = np.all(image == (220, 40, 40), axis=2)
    rows, cols = np.nonzero(red)
    assert rows.min() > 4 * 48 and cols.min() > 4 * 48  # the agent sits in the bottom-right cell
    assert np.all(image == (120, 200, 120), axis=2)[:48, :48].any()  # the goal, top left


@pytest.mark.parametrize("action", [4, -1, 1.5, "LEFT", None])
def test_bad_action_is_a_clear_error(action):
    env = GridWorldEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="Discrete\\(4\\)"):
        env.step(action)


def test_bad_layout_is_a_clear_error():
    with pytest.raises(ValueError, match="goal"):
        GridWorldEnv(goal=(5, 5))
    with pytest.raises(ValueError, match="cannot be reached"):
        GridWorldEnv(east_walls=[(2, y) for y in range(5)]).optimal_return()
