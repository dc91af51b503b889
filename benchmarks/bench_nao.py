"""Speed of the PyBullet Nao: ``python -m benchmarks.bench_nao`` prints medians.

An episode here is what the penalty-kick env does with the robot: reset, four MOVE-OUTs, a
head-camera render after the reset and after every move, and a KICK until the referee decides.
Target (issue 3): at least 5 episodes per second on one core with 160x120 camera images.  The
machines are shared, so besides the wall-clock median it prints the median CPU time of this
process per episode (what one free core would take).

``python -m benchmarks.bench_nao --scoring`` instead measures the kick's outcomes per leg position
(the table in robots/nao_urdf/README.md): seeded kicks of the physics robot from each number of
MOVE-OUTs (negative: MOVE-INs) in the foot's workspace, without the camera, the ball placed
exactly (section VI's first experiment; ``--ball-jitter`` for the hand-placed ball), printing
goals, falls, the commanded and measured foot shift and the ball's heading.
"""

from __future__ import annotations

import argparse
import math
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


def ball_heading_deg(path: np.ndarray, distance: float = 0.25) -> float:
    """Direction (degrees, + to the robot's left) of the ball's first ``distance`` metres of travel."""
    path = np.asarray(path)
    travelled = np.linalg.norm(path[:, :2] - path[0, :2], axis=1)
    far = np.flatnonzero(travelled > distance)
    end = path[far[0] if far.size else -1, :2] - path[0, :2]
    return math.degrees(math.atan2(end[1], end[0]))


def scoring_table(ball_offset_mm: float = 30.0, positions=None, kicks: int = 20, seed: int = 0,
                  robot: PyBulletNao | None = None, ball_jitter_mm: float = 0.0) -> list[dict]:
    """Goals and falls of ``kicks`` seeded kicks from each leg position (MOVE-OUTs from the start).

    Kick ``i`` of every position uses the generator ``default_rng([seed, i])``: the same ball
    placement and kick variation at each position, so positions differ only by the leg.
    ``positions`` defaults to every position of the foot's workspace.
    """
    own = robot is None
    robot = PyBulletNao(ball_jitter_std_mm=ball_jitter_mm) if own else robot
    rows = []
    try:
        if positions is None:
            low, high = robot.foot_shift_range_mm
            start = 1000 * robot.kick_parameters.start_foot_shift
            positions = range(-round((start - low) / 4), round((high - start) / 4) + 1)
        for position in positions:
            outcomes, shifts, measured, headings = [], [], [], []
            for i in range(kicks):
                robot.reset(ball_offset_mm, np.random.default_rng([seed, i]))
                for _ in range(abs(position)):
                    robot.shift_foot(1 if position > 0 else -1)
                    if robot.has_fallen():
                        break
                shifts.append(robot.foot_shift_mm())
                measured.append(robot.measured_foot_shift_mm())
                if robot.has_fallen():
                    outcomes.append("fall")
                    continue
                result = robot.kick()
                outcomes.append(result.outcome)
                if result.outcome != "fall":
                    headings.append(ball_heading_deg(result.ball_path))
            row = {"position": position, "shift_mm": float(np.mean(shifts)),
                   "measured_shift_mm": float(np.mean(measured)), "kicks": kicks,
                   "goals": outcomes.count("goal"), "falls": outcomes.count("fall"),
                   "heading_deg": float(np.mean(headings)) if headings else float("nan"),
                   "heading_std_deg": float(np.std(headings)) if headings else float("nan")}
            rows.append(row)
            print(f"{position:+3d} MOVE-OUTs  shift {row['shift_mm']:6.1f} mm (measured {row['measured_shift_mm']:6.1f})  "
                  f"goals {row['goals']:3d}/{kicks} ({100 * row['goals'] / kicks:3.0f} %)  "
                  f"falls {row['falls']:3d}  heading {row['heading_deg']:6.1f} +- {row['heading_std_deg']:4.1f} deg",
                  flush=True)
    finally:
        if own:
            robot.close()
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scoring", action="store_true", help="measure goals per leg position instead of speed")
    parser.add_argument("--offset", type=float, default=30.0, help="ball offset, mm left of the mark")
    parser.add_argument("--kicks", type=int, default=20, help="seeded kicks per leg position")
    parser.add_argument("--ball-jitter", type=float, default=0.0, metavar="MM",
                        help="ball placement noise per axis for --scoring, mm (default 0: placed exactly)")
    arguments = parser.parse_args()
    if arguments.scoring:
        print(f"ball {arguments.offset:g} mm left of the mark, placement noise {arguments.ball_jitter:g} mm, "
              f"{arguments.kicks} seeded kicks per leg position")
        scoring_table(arguments.offset, kicks=arguments.kicks, ball_jitter_mm=arguments.ball_jitter)
    else:
        main()
