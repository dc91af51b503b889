"""Command line for the real robot: check the connection, rehearse without a robot, try the stance.

    python -m rldt_course.hardware check --ip 192.168.1.12 --image frame.png
    python -m rldt_course.hardware rehearse --episodes 2 --log results/rehearsal.jsonl
    python -m rldt_course.hardware try-stance --ip 192.168.1.12

``check`` moves nothing: it reads the torso's tilt, the leg joints and one camera frame.
``rehearse`` runs the NAOqi driver against the dry run (no robot) with you as the operator, so
you see each question and every command that would be sent.  ``try-stance`` walks a real robot
slowly through the kick stance (stand, weight right, lift, shifts out and in, rest), asking
before each stage, to tune :class:`~rldt_course.hardware.driver.KickStance` before a trial.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence

import numpy as np

from rldt_course.hardware.console import OperatorConsole
from rldt_course.hardware.driver import KickStance, NaoqiRobot
from rldt_course.hardware.kinematics import JOINT_LIMITS, LEFT_LEG, RIGHT_LEG
from rldt_course.hardware.recording import RecordingRobot


def check_robot(robot: NaoqiRobot) -> dict:
    """What the robot reports without moving: tilt, fall state, leg joints (and their limits), one frame."""
    names = [*LEFT_LEG, *RIGHT_LEG]
    angles = robot.motion.getAngles(names, True)
    joints = {
        name: {"angle": float(angle), "lower": JOINT_LIMITS[name].lower, "upper": JOINT_LIMITS[name].upper}
        for name, angle in zip(names, angles)
    }
    return {
        "torso_angles_rad": robot.torso_angles(),
        "fallen": robot.has_fallen(),
        "joints": joints,
        "image": robot.camera_image(),
    }


def rehearse(episodes: int, log: str | None, operator: OperatorConsole | None = None, moves_out: int = 4) -> RecordingRobot:
    """Dry-run ``episodes`` episodes of "shift out ``moves_out`` times, then kick" with an operator."""
    robot = RecordingRobot.dry_run(log, operator=operator, algorithm="rehearsal")
    rng = np.random.default_rng(0)
    try:
        for _ in range(episodes):
            robot.reset(30.0, rng)
            for _ in range(moves_out):
                robot.shift_foot(+1)
                if robot.has_fallen():
                    break
            else:
                robot.kick()
    finally:
        robot.close()
    return robot


def try_stance(robot: NaoqiRobot, operator: OperatorConsole, moves: int = 3) -> None:
    """Walk the robot slowly through the stance, asking before each stage; rest at the end (or on stop)."""
    with robot:
        robot.reset(30.0)
        for direction in [+1] * moves + [-1] * (2 * moves):
            operator.wait(f"Shift the foot {'out' if direction > 0 else 'in'} 4 mm?")
            robot.shift_foot(direction)
            print(f"foot shift: commanded {robot.foot_shift_mm():.0f} mm, measured {robot.measured_foot_shift_mm():.1f} mm")
            if robot.has_fallen():
                print("the robot counts as fallen: stopping")
                break


def main(argv: Sequence[str] | None = None, operator: OperatorConsole | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rldt_course.hardware", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    check = commands.add_parser("check", help="connect and report, moving nothing")
    check.add_argument("--ip", required=True)
    check.add_argument("--port", type=int, default=9559)
    check.add_argument("--image", help="save the bottom camera's frame to this PNG")
    dry = commands.add_parser("rehearse", help="dry-run episodes with you as the operator (no robot)")
    dry.add_argument("--episodes", type=int, default=1)
    dry.add_argument("--log", help="JSON-lines command log (default: print it)")
    stance = commands.add_parser("try-stance", help="walk a real robot slowly through the kick stance")
    stance.add_argument("--ip", required=True)
    stance.add_argument("--port", type=int, default=9559)
    stance.add_argument("--moves", type=int, default=3)
    args = parser.parse_args(argv)
    operator = operator or OperatorConsole()

    if args.command == "check":
        robot = NaoqiRobot(args.ip, args.port, operator=operator)
        report = check_robot(robot)
        print(f"torso AngleX, AngleY: {report['torso_angles_rad'][0]:+.3f}, {report['torso_angles_rad'][1]:+.3f} rad;"
              f" fallen: {report['fallen']}")
        for name, joint in report["joints"].items():
            print(f"  {name:13s} {joint['angle']:+.3f} rad   (limits {joint['lower']:+.3f} .. {joint['upper']:+.3f})")
        print(f"camera image: {report['image'].shape}")
        if args.image:
            import matplotlib.pyplot as plt

            plt.imsave(args.image, report["image"])
            print(f"saved {args.image}")
        if robot._camera_handle is not None:
            robot.video.unsubscribe(robot._camera_handle)
        return 0
    if args.command == "rehearse":
        if args.episodes < 1:
            parser.error("--episodes must be at least 1")
        robot = rehearse(args.episodes, args.log or sys.stdout, operator=operator)
        print(robot.episode_log_frame().to_string(index=False))
        return 0
    slow = dataclasses.replace(KickStance(), stance_time_s=3.0, move_time_s=1.0)  # twice as slow as in a trial
    try_stance(NaoqiRobot(args.ip, args.port, operator=operator, stance=slow), operator, moves=args.moves)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
