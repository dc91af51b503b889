"""Pictures of the PyBullet penalty kick for the notebooks: ``python notebooks/figures/make_penalty_kick_figures.py``.

Writes, next to this file:

* ``penalty_kick_third_person.png``: the spectator's view at the start of an episode (ball 30 mm
  left of the mark, the robot on its right leg looking down at it, the crouched keeper);
* ``penalty_kick_head_camera.png``: what the robot's bottom camera sees, the detected ball
  marked, and the state the agent gets from it;
* ``penalty_kick_kick.png``: spectator views during one kick from the paper's best leg position
  and the ball's path seen from above.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib.pyplot as plt  # noqa: E402

from rldt_course.envs.penalty_kick import MOVE_OUT, NaoPenaltyKickEnv  # noqa: E402
from rldt_course.nao import vision  # noqa: E402
from rldt_course.nao.scene import GOAL_INNER_WIDTH_M, GOAL_LINE_X_M  # noqa: E402

HERE = Path(__file__).resolve().parent


def main(out_dir: Path = HERE, seed: int = 0) -> list[Path]:
    env = NaoPenaltyKickEnv(ball_offset_mm=30.0, render_mode="rgb_array")
    written = []
    try:
        observation, info = env.reset(seed=seed)
        robot = env.robot
        third = robot.render_third_person(640, 480)
        path = out_dir / "penalty_kick_third_person.png"
        plt.imsave(path, third)
        written.append(path)

        image = env.camera_image()
        detection = vision.find_ball(image)
        marked = vision.mark_ball(image, detection)
        figure, axis = plt.subplots(figsize=(6.4, 5.2))
        axis.imshow(marked, interpolation="nearest")
        where = "no ball in view" if detection is None else f"ball at x = {detection.x:.1f} px"
        axis.set_title(f"bottom camera {image.shape[1]}x{image.shape[0]}: {where}\n"
                       f"state <ball bin {observation[0]}, leg bin {observation[1]}> "
                       f"(foot {info['foot_shift_mm']:.0f} mm from the stance hip)", fontsize=10)
        axis.set_xlabel("image x (px)")
        axis.set_ylabel("image y (px)")
        path = out_dir / "penalty_kick_head_camera.png"
        figure.savefig(path, dpi=100, bbox_inches="tight")
        plt.close(figure)
        written.append(path)

        # One kick from four shifts out (the paper's best position for the 30 mm ball).
        env.reset(seed=seed)
        for _ in range(4):
            env.step(MOVE_OUT)
        frames = [robot.render_third_person(320, 240)]
        result = robot.kick()  # the robot itself (not env.step) so its KickResult, with the ball's path, is ours
        frames.append(robot.render_third_person(320, 240))
        result_path = result.ball_path
        figure, axes = plt.subplots(1, 3, figsize=(13, 3.6))
        for axis, frame, title in zip(axes, frames, ("leg shifted out 4 x 4 mm", f"after the kick: {result.outcome}")):
            axis.imshow(frame)
            axis.set_title(title)
            axis.axis("off")
        axis = axes[2]
        half = GOAL_INNER_WIDTH_M / 2
        axis.plot([GOAL_LINE_X_M, GOAL_LINE_X_M], [-half, half], color="goldenrod", lw=4, label="goal mouth")
        axis.plot([GOAL_LINE_X_M] * 2, [-2, 2], color="0.7", lw=1)
        if result_path is not None and len(result_path):
            axis.plot(result_path[:, 0], result_path[:, 1], color="darkorange", label="ball path (until decided)")
        axis.plot(0, 0, "k+", label="penalty mark")
        axis.set_xlim(-0.3, 2.4)
        axis.set_ylim(-1.0, 1.0)
        axis.set_aspect("equal")
        axis.set_xlabel("x toward the goal (m)")
        axis.set_ylabel("y, robot's left (m)")
        axis.legend(fontsize=7, loc="lower left")
        axis.set_title("seen from above")
        path = out_dir / "penalty_kick_kick.png"
        figure.savefig(path, dpi=90, bbox_inches="tight")
        plt.close(figure)
        written.append(path)
    finally:
        env.close()
    return written


if __name__ == "__main__":
    for written_path in main():
        print(f"wrote {written_path}")
    sys.exit(0)
