"""Speed of the penalty-kick environments: ``python -m benchmarks.bench_envs`` prints medians.

Targets (issue 3): the PyBullet env at least 5 episodes per second on one core with the head
camera rendered at the env's default resolution (160x120); the table env at least 50,000 steps
per second.

* Physics env: episodes of "shift the leg out k times, then kick" (k = 0..5 in turn, the kind of
  episode a learning agent runs), camera on; episodes/s and steps/s per round, median of rounds.
* Table env: a fixed seeded stream of random actions (resetting when an episode ends); steps/s
  per round, median of rounds.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np


def bench_physics(episodes: int = 12, rounds: int = 3, camera_width: int = 160, camera_height: int = 120) -> dict:
    from rldt_course.envs.penalty_kick import KICK, MOVE_OUT, NaoPenaltyKickEnv

    env = NaoPenaltyKickEnv(camera_width=camera_width, camera_height=camera_height)
    env.reset(seed=0)  # build the simulator once, outside the timing
    episode_rates, step_rates = [], []
    try:
        for r in range(rounds):
            steps = 0
            started = time.perf_counter()
            for e in range(episodes):
                env.reset(seed=1000 * r + e)
                for action in [MOVE_OUT] * (e % 6) + [KICK]:
                    steps += 1
                    if env.step(action)[2]:
                        break
            elapsed = time.perf_counter() - started
            episode_rates.append(episodes / elapsed)
            step_rates.append(steps / elapsed)
    finally:
        env.close()
    return {"episodes_per_s": statistics.median(episode_rates), "steps_per_s": statistics.median(step_rates),
            "camera": f"{camera_width}x{camera_height}", "episodes_per_round": episodes, "rounds": rounds}


def bench_table(steps: int = 200_000, rounds: int = 5) -> dict:
    from rldt_course.envs.kick_table import PenaltyKickTableEnv

    rates = {}
    for name, offset in (("ball 30 mm", 30.0), ("random ball", None)):
        env = PenaltyKickTableEnv(ball_offset_mm=offset)
        # Mostly moves, some kicks, as an exploring agent acts.
        actions = np.random.default_rng(0).choice(3, size=steps, p=[0.45, 0.35, 0.20]).tolist()
        per_round = []
        for r in range(rounds):
            env.reset(seed=r)
            step, reset = env.step, env.reset
            started = time.perf_counter()
            for action in actions:
                _, _, terminated, truncated, _ = step(action)
                if terminated or truncated:
                    reset()
            per_round.append(steps / (time.perf_counter() - started))
        rates[name] = statistics.median(per_round)
    return {"steps_per_s": rates, "steps_per_round": steps, "rounds": rounds}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_envs", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer episodes and steps")
    parser.add_argument("--skip-physics", action="store_true", help="only the table env")
    args = parser.parse_args(argv)
    if not args.skip_physics:
        physics = bench_physics(episodes=6 if args.quick else 12, rounds=3)
        print(f"NaoPenaltyKick-v0 (PyBullet, camera {physics['camera']}, one core): "
              f"{physics['episodes_per_s']:.2f} episodes/s, {physics['steps_per_s']:.1f} steps/s "
              f"(median of {physics['rounds']} rounds of {physics['episodes_per_round']} episodes; target >= 5 episodes/s)")
    table = bench_table(steps=50_000 if args.quick else 200_000)
    for name, rate in table["steps_per_s"].items():
        print(f"PenaltyKickTable-v0 ({name}): {rate:,.0f} steps/s "
              f"(median of {table['rounds']} rounds of {table['steps_per_round']:,} steps; target >= 50,000)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
