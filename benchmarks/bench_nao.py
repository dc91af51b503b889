"""Speed of the PyBullet Nao: ``python -m benchmarks.bench_nao`` prints medians.

An episode here is what the penalty-kick env does with the robot: reset, four MOVE-OUTs, a
head-camera render after the reset and after every move, and a KICK until the referee decides.
Target (issue 3): at least 5 episodes per second on one core with 160x120 camera images.  The
machines are shared, so besides the wall-clock median it prints the median CPU time of this
process per episode (what one free core would take).
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import pybullet as p

from benchmarks.timing import median_seconds, report
from rldt_course.nao.robot import PyBulletNao


def episode(robot: PyBulletNao, seed: int, moves: int = 4) -> int:
    """One env-like episode; returns the number of physics steps it took."""
    robot.reset(30.0, np.random.default_rng(seed))
    robot.camera_image()
    for _ in range(moves):
        robot.shift_foot(+1)
        robot.camera_image()
    robot.kick()
    return robot.engine.steps  # the engine is new each reset and counts every step since


def main(episodes: int = 20, camera_width: int = 160, camera_height: int = 120) -> dict:
    """Print and return median episode time, episodes/s, physics steps/s and render time."""
    robot = PyBulletNao(camera_width=camera_width, camera_height=camera_height)
    episode(robot, 0)  # warm up
    times, cpu_times, steps = [], [], []
    for seed in range(episodes):
        start, cpu_start = time.perf_counter(), time.process_time()
        steps.append(episode(robot, seed))
        times.append(time.perf_counter() - start)
        cpu_times.append(time.process_time() - cpu_start)
    episode_time = statistics.median(times)
    # CPU time of this process: on a shared machine the wall clock also counts other people's work.
    episode_cpu = statistics.median(cpu_times)

    def hundred_steps():
        for _ in range(100):
            p.stepSimulation(physicsClientId=robot.client_id)

    robot.reset(30.0, np.random.default_rng(0))
    step_time = median_seconds(hundred_steps, repeats=10) / 100
    render_time = median_seconds(robot.camera_image, repeats=20)
    reset_time = median_seconds(lambda: robot.reset(30.0, np.random.default_rng(0)), repeats=10)
    third_person_time = median_seconds(lambda: robot.render_third_person(320, 240), repeats=5)
    robot.close()
    figures = {
        "episode_s": episode_time, "episodes_per_s": 1.0 / episode_time,
        "episode_cpu_s": episode_cpu, "episodes_per_cpu_s": 1.0 / episode_cpu,
        "steps_per_episode": statistics.median(steps), "steps_per_s": 1.0 / step_time,
        "render_ms": 1000 * render_time, "reset_ms": 1000 * reset_time,
        "third_person_ms": 1000 * third_person_time,
    }
    report("PyBulletNao episode (reset, 4 moves, kick, 5 camera renders)", episode_time, "s")
    report("PyBulletNao episodes per second", figures["episodes_per_s"], "1/s", ">= 5")
    report("PyBulletNao episodes per CPU second (one core, load-independent)", figures["episodes_per_cpu_s"], "1/s",
           ">= 5")
    report("physics steps per episode (median)", figures["steps_per_episode"], "steps")
    report("physics steps per second (robot, ball, scene)", figures["steps_per_s"], "1/s")
    report(f"head camera render {camera_width}x{camera_height} (TinyRenderer)", figures["render_ms"], "ms")
    report("reset (new robot and ball, stance settled)", figures["reset_ms"], "ms")
    report("third-person render 320x240", figures["third_person_ms"], "ms")
    return figures


if __name__ == "__main__":
    main()
