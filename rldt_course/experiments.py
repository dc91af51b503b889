"""Running agents on environments: episodes, trials and the experiments of section VI."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym


@dataclass
class EpisodeResult:
    """One episode: its undiscounted return, its length, and the env's last info."""

    reward: float
    steps: int
    terminated: bool
    truncated: bool
    info: dict


def run_episode(env: gym.Env, agent, *, seed: int | None = None) -> EpisodeResult:
    """Run one episode of ``agent`` (act / observe) on ``env`` and return its result."""
    observation, info = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        action = agent.act(observation)
        next_observation, reward, terminated, truncated, info = env.step(action)
        agent.observe(observation, action, reward, next_observation, terminated, truncated)
        total += float(reward)
        steps += 1
        observation = next_observation
        if terminated or truncated:
            return EpisodeResult(total, steps, bool(terminated), bool(truncated), info)
