"""The core's speed: value iteration on a 10,000-state model, and each agent's step on the gridworld.

Run with ``python -m benchmarks.bench_core``.  Targets (issue 2): value iteration on a model of
10,000 states x 3 actions under 50 ms; RL-DT's median step (update + plan) on the gridworld under 2 ms.
Issue 12: the compiled value iteration no slower than the same sweeps with scipy (measured
alternately in one run, medians of CPU time).
"""

from __future__ import annotations

import statistics
import time

import gymnasium as gym
import numpy as np
import scipy.sparse as sparse

import rldt_course  # noqa: F401
from rldt_course.agents import QLearning, RLDT, RMax
from rldt_course.planning import _continuing_matrix, value_iteration
from benchmarks.timing import median_seconds, report


def kick_like_model(ball_bins: int = 100, leg_bins: int = 100):
    """A penalty-kick-shaped model: 10,000 states <ball bin, leg bin>, MOVE-OUT / MOVE-IN / KICK.

    Moves shift the leg bin by one (-1 reward); KICK ends the episode with a reward that
    depends on where the leg is relative to the ball (what RL-DT's learned model looks like).
    """
    n_states, n_actions = ball_bins * leg_bins, 3
    ball, leg = np.divmod(np.arange(n_states), leg_bins)
    rows, cols = [], []
    for action, step in ((0, 1), (1, -1)):
        rows.append(np.arange(n_states) * n_actions + action)
        cols.append(ball * leg_bins + np.clip(leg + step, 0, leg_bins - 1))
    transitions = sparse.csr_matrix(
        (np.ones(2 * n_states), (np.concatenate(rows), np.concatenate(cols))), shape=(n_states * n_actions, n_states)
    )
    rewards = np.full((n_states, n_actions), -1.0)
    rewards[:, 2] = np.where(np.abs(leg - (ball * 7) % leg_bins) < 3, 17.0, -2.0)
    return transitions, rewards


def random_sparse_model(n_states: int = 10_000, n_actions: int = 3, successors: int = 4, end_probability=0.05, seed=0):
    """A random model: each state-action leads to 4 random states and ends the episode 5 % of the time."""
    rng = np.random.default_rng(seed)
    rows = np.repeat(np.arange(n_states * n_actions), successors)
    cols = rng.integers(n_states, size=rows.size)
    probabilities = rng.random(rows.size)
    probabilities /= np.bincount(rows, probabilities)[rows]
    transitions = sparse.csr_matrix((probabilities * (1 - end_probability), (rows, cols)),
                                    shape=(n_states * n_actions, n_states))
    return transitions, rng.normal(size=(n_states, n_actions))


def agent_step_times(agent_class, n_episodes: int = 30, seed: int = 0) -> list[float]:
    """Wall time of every act + observe of one agent learning the gridworld."""
    env = gym.make("rldt_course/GridWorld-v0")
    agent = agent_class(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=seed)
    times = []
    for episode in range(n_episodes):
        observation, _ = env.reset(seed=seed + episode)
        done = False
        while not done:
            start = time.perf_counter()
            action = agent.act(observation)
            next_observation, reward, terminated, truncated, _ = env.step(action)
            agent.observe(observation, action, reward, next_observation, terminated, truncated)
            times.append(time.perf_counter() - start)
            observation, done = next_observation, terminated or truncated
    return times


def scipy_sweeps(transitions, rewards, gamma: float = 0.99, tolerance: float = 1e-6) -> np.ndarray:
    """The reference: value iteration's Jacobi sweeps as numpy and scipy products (how the planner was first
    written).  The compiled planner must give these values bit for bit and be no slower (issue 12)."""
    n_states, n_actions = rewards.shape
    matrix = _continuing_matrix(transitions, n_states, n_actions)  # the same checks as value_iteration
    flat_rewards, q = rewards.reshape(-1), np.zeros(n_states * n_actions)
    while True:
        columns = q.reshape(n_states, n_actions)
        values = columns[:, 0].copy()
        for action in range(1, n_actions):
            np.maximum(values, columns[:, action], out=values)
        new_q = flat_rewards + gamma * (matrix @ values)
        change, q = np.abs(new_q - q).max(), new_q
        if change < tolerance:
            return q.reshape(n_states, n_actions)


def main() -> None:
    for name, (transitions, rewards) in (("kick-shaped", kick_like_model()), ("random sparse", random_sparse_model())):
        assert np.array_equal(value_iteration(transitions, rewards)[0], scipy_sweeps(transitions, rewards))
        # Alternate the two so that both see the same load on a shared machine.
        times = {"compiled": [], "scipy": []}
        for _ in range(9):
            for label, plan in (("compiled", lambda: value_iteration(transitions, rewards)),
                                ("scipy", lambda: scipy_sweeps(transitions, rewards))):
                started = time.process_time()
                plan()
                times[label].append(time.process_time() - started)
        compiled, reference = statistics.median(times["compiled"]), statistics.median(times["scipy"])
        report(f"value iteration, 10,000 states x 3 actions, {name} (CPU)", compiled * 1e3, "ms", "< 50 ms")
        report(f"  the same sweeps with scipy (reference, bit-identical)", reference * 1e3, "ms",
               "compiled no slower")
    for agent_class in (RLDT, RMax, QLearning):
        times = agent_step_times(agent_class)
        target = "< 2 ms" if agent_class is RLDT else ""
        report(f"{agent_class.name} step (act + observe) on GridWorld-v0, median", statistics.median(times) * 1e3,
               "ms", target)
        report(f"{agent_class.name} step, 90th percentile", float(np.percentile(times, 90)) * 1e3, "ms")


if __name__ == "__main__":
    main()
