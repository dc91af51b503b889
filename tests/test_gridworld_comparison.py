"""Issue 2's evidence on the gridworld: over 30 seeds every agent reaches the optimal return, and
RL-DT needs fewer episodes than R-MAX and gathers more reward (the paper's claim, section VI)."""

import gymnasium as gym
import numpy as np
import pytest

import rldt_course  # noqa: F401
from rldt_course.agents import RLDT, QLearning, RMax
from rldt_course.experiments import run_episode

N_SEEDS = 30


def learn(agent_class, seed, n_episodes):
    env = gym.make("rldt_course/GridWorld-v0")
    agent = agent_class(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=seed)
    rewards = [run_episode(env, agent, seed=seed * 1000 + episode).reward for episode in range(n_episodes)]
    return np.array(rewards), env.unwrapped.optimal_return()


def episodes_to_optimal(rewards, optimal):
    hits = np.flatnonzero(rewards == optimal)
    return int(hits[0]) + 1 if len(hits) else np.inf  # counting the episode that scored it


@pytest.fixture(scope="module")
def results():
    n_episodes = {RLDT: 30, RMax: 30, QLearning: 100}
    table = {}
    for agent_class, episodes in n_episodes.items():
        runs = [learn(agent_class, seed, episodes) for seed in range(N_SEEDS)]
        table[agent_class] = dict(
            to_optimal=np.array([episodes_to_optimal(rewards, optimal) for rewards, optimal in runs]),
            cumulative_30=np.array([rewards[:30].sum() for rewards, _ in runs]),
        )
    return table


@pytest.mark.slow
def test_every_agent_reaches_the_optimal_return_in_every_seed(results):
    for agent_class, result in results.items():
        assert np.all(np.isfinite(result["to_optimal"])), agent_class.name


@pytest.mark.slow
def test_rldt_needs_fewer_episodes_and_gathers_more_reward_than_rmax(results):
    rldt, rmax, q_learning = results[RLDT], results[RMax], results[QLearning]
    assert np.median(rldt["to_optimal"]) < np.median(rmax["to_optimal"]) < np.median(q_learning["to_optimal"])
    assert np.median(rldt["cumulative_30"]) > np.median(rmax["cumulative_30"]) > np.median(q_learning["cumulative_30"])
