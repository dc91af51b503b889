"""The robot interface of the penalty kick (section V), shared by the simulator and a real Nao.

``NaoPenaltyKickEnv`` talks to the robot only through this interface, so the same MDP runs on
the PyBullet Nao (``rldt_course.nao.robot``) or on a physical robot through the NAOqi driver
(``rldt_course.hardware``).  What the interface covers is what the paper's kick engine does:
stand on the right leg looking down at the ball, shift the free left foot out or in by 4 mm,
kick, look through the head camera, and tell whether the robot has fallen.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

# Section V: "The MOVE-OUT and MOVE-IN actions each moved the leg 4 mm in or out".
FOOT_SHIFT_STEP_MM = 4.0

# Section V: the ball on the penalty mark, 1.8 m from the goal; the centre of the robot's feet
# 15 cm behind the mark.
PENALTY_MARK_DISTANCE_M = 1.8
ROBOT_BEHIND_MARK_M = 0.15

# Outcomes of a kick.
GOAL = "goal"
MISS = "miss"
FALL = "fall"
KICK_OUTCOMES = (GOAL, MISS, FALL)


@dataclass
class KickResult:
    """What happened when the robot kicked.

    Parameters
    ----------
    outcome : str
        ``"goal"`` (the ball crossed the goal line between the posts and under the bar),
        ``"miss"`` (any other way the kick ended) or ``"fall"`` (the robot fell while kicking).
    ball_path : numpy.ndarray or None
        The ball's positions (T, 3) in metres while it moved, where the backend knows them
        (the simulator does; a real robot's operator does not).
    """

    outcome: str
    ball_path: np.ndarray | None = None


@runtime_checkable
class NaoRobot(Protocol):
    """A Nao at the penalty mark: the kick engine of section V behind one interface."""

    def reset(self, ball_offset_mm: float, rng: np.random.Generator) -> None:
        """Place robot and ball for a new episode and stand on the right leg, looking down at the ball.

        ``ball_offset_mm`` is how far left of the penalty mark the ball lies (section VI);
        ``rng`` draws the episode's noise (ball placement jitter, kick variation).
        """

    def shift_foot(self, direction: int) -> None:
        """Shift the free left foot by FOOT_SHIFT_STEP_MM: ``+1`` out from the hip, ``-1`` in toward it."""

    def foot_shift_mm(self) -> float:
        """How far the free foot is shifted out from the hip, in mm (the paper's second state feature)."""

    def has_fallen(self) -> bool:
        """True when the robot has fallen over (from the torso's pose, never from a rule)."""

    def kick(self) -> KickResult:
        """Swing the free leg, kick the ball, and report the outcome once it is decided."""

    def camera_image(self) -> np.ndarray:
        """The head camera's current image, (H, W, 3) uint8 RGB."""

    def close(self) -> None:
        """Release the simulator or the connection to the robot."""
