"""Leg geometry of the real Nao's kick stance: joint limits, and planar inverse kinematics.

The paper's kick engine (section V) stands the robot on its right leg and moves the free left
foot 4 mm out or in.  On the simulator the physics engine moves the foot; on a real robot
someone has to turn "put the left ankle 112 mm out from the hip line" into joint angles.  This
module does that with two planar problems a student can follow on paper:

* **frontal plane** (y lateral, z up): ``HipRoll`` tilts the whole leg sideways, so the ankle's
  lateral offset from its hip is ``depth * sin(HipRoll)``;
* **sagittal plane of the tilted leg**: ``HipPitch`` and ``KneePitch`` make a two-link arm
  (thigh, tibia) whose length sets that ``depth``; ``AnklePitch`` and ``AnkleRoll`` undo the hip's
  pitch and roll so the sole stays parallel to the ground.

Coordinates are the torso frame of the Nao documentation: x forward, y left, z up, millimetres,
``HipYawPitch`` held at zero.  Angles follow NAOqi's signs: a negative ``HipPitch`` swings the leg
forward, a positive ``KneePitch`` bends the knee, a positive ``LHipRoll`` moves the left foot out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# Aldebaran "Links" page (V3.3), as collected in shared/NAO_FACTS.md, mm.
HIP_OFFSET_Y_MM = 50.0
HIP_OFFSET_Z_MM = 85.0
THIGH_LENGTH_MM = 100.0
TIBIA_LENGTH_MM = 102.9
FOOT_HEIGHT_MM = 45.19

# The 21 joints of the RoboCup Nao V3 (NAO_FACTS.md).  LHipYawPitch and RHipYawPitch share one
# motor; the driver commands only LHipYawPitch and lets the right one follow.
JOINT_NAMES = (
    "HeadYaw", "HeadPitch",
    "LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll",
    "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll",
    "LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll",
    "RHipRoll", "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll",
)

LEFT_LEG = ("LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll")
RIGHT_LEG = ("RHipRoll", "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll")
HEAD = ("HeadYaw", "HeadPitch")


@dataclass(frozen=True)
class JointLimit:
    """The range and top speed of one joint (rad, rad/s)."""

    lower: float
    upper: float
    max_velocity: float

    def contains(self, angle: float) -> bool:
        """True when ``angle`` lies inside ``[lower, upper]``."""
        return self.lower <= angle <= self.upper


# Leg limits: NAO_FACTS.md (identical in the V3.2 to V5 generated URDFs); velocities from the
# same table (HipYawPitch/HipRoll/AnkleRoll 4.16174 rad/s, the pitch joints 6.40239 rad/s).
# Head limits: Aldebaran's joint documentation for the Nao head (HeadYaw +-2.0857 rad,
# HeadPitch -0.6720..0.5149 rad, the tighter V3.3-to-V5 range); NAO_FACTS.md does not list them.
# The driver commands no arm joint, so the arms need no entry: a command naming a joint missing
# from this table is refused.
JOINT_LIMITS: dict[str, JointLimit] = {
    "HeadYaw": JointLimit(-2.0857, 2.0857, 8.26797),
    "HeadPitch": JointLimit(-0.6720, 0.5149, 7.19407),
    "LHipYawPitch": JointLimit(-1.14529, 0.740718, 4.16174),
    "LHipRoll": JointLimit(-0.379435, 0.79046, 4.16174),
    "LHipPitch": JointLimit(-1.53589, 0.48398, 6.40239),
    "LKneePitch": JointLimit(-0.0923279, 2.11255, 6.40239),
    "LAnklePitch": JointLimit(-1.18944, 0.922581, 6.40239),
    "LAnkleRoll": JointLimit(-0.397761, 0.768992, 4.16174),
    "RHipRoll": JointLimit(-0.79046, 0.379435, 4.16174),
    "RHipPitch": JointLimit(-1.53589, 0.48398, 6.40239),
    "RKneePitch": JointLimit(-0.0923279, 2.11255, 6.40239),
    "RAnklePitch": JointLimit(-1.1863, 0.932006, 6.40239),
    "RAnkleRoll": JointLimit(-0.768992, 0.397761, 4.16174),
}


class UnreachableError(ValueError):
    """The leg cannot put its ankle where it was asked to (too far, or too close to the hip)."""


@dataclass(frozen=True)
class LegAngles:
    """One leg's joint angles (rad) in NAOqi's sign convention, ``HipYawPitch`` at zero."""

    hip_roll: float
    hip_pitch: float
    knee_pitch: float
    ankle_pitch: float
    ankle_roll: float

    def as_dict(self, side: str) -> dict[str, float]:
        """The angles keyed by NAOqi joint name for ``side`` ``"L"`` or ``"R"``."""
        if side not in ("L", "R"):
            raise ValueError(f"side {side!r} must be 'L' or 'R'")
        return {
            f"{side}HipRoll": self.hip_roll,
            f"{side}HipPitch": self.hip_pitch,
            f"{side}KneePitch": self.knee_pitch,
            f"{side}AnklePitch": self.ankle_pitch,
            f"{side}AnkleRoll": self.ankle_roll,
        }


def sagittal_ik(forward_mm: float, depth_mm: float) -> tuple[float, float]:
    """Hip and knee pitch that put the ankle ``forward_mm`` ahead of and ``depth_mm`` below the hip.

    The two-link arm thigh-tibia in the plane of the (possibly rolled) leg, knee bent backward
    as a Nao's knee bends.  Returns ``(hip_pitch, knee_pitch)`` in rad.
    """
    reach = math.hypot(forward_mm, depth_mm)
    if depth_mm <= 0:
        raise UnreachableError(f"the ankle must lie below the hip, got depth {depth_mm:.1f} mm")
    longest = THIGH_LENGTH_MM + TIBIA_LENGTH_MM
    shortest = abs(TIBIA_LENGTH_MM - THIGH_LENGTH_MM)
    if not shortest < reach <= longest:
        raise UnreachableError(
            f"the ankle is {reach:.1f} mm from the hip; a Nao leg reaches between "
            f"{shortest:.1f} and {longest:.1f} mm: ask for a point closer to the hip"
        )
    # Law of cosines: angle between the hip-ankle line and the thigh, and the tibia.
    cos_thigh = (THIGH_LENGTH_MM**2 + reach**2 - TIBIA_LENGTH_MM**2) / (2 * THIGH_LENGTH_MM * reach)
    cos_tibia = (TIBIA_LENGTH_MM**2 + reach**2 - THIGH_LENGTH_MM**2) / (2 * TIBIA_LENGTH_MM * reach)
    thigh_offset = math.acos(min(1.0, max(-1.0, cos_thigh)))
    tibia_offset = math.acos(min(1.0, max(-1.0, cos_tibia)))
    # Pitch of the hip-ankle line from straight down (negative when the ankle is ahead).
    line_pitch = math.atan2(-forward_mm, depth_mm)
    hip_pitch = line_pitch - thigh_offset  # the thigh points ahead of the line
    knee_pitch = thigh_offset + tibia_offset  # the tibia points behind it
    return hip_pitch, knee_pitch


def sagittal_fk(hip_pitch: float, knee_pitch: float) -> tuple[float, float]:
    """Forward kinematics of :func:`sagittal_ik`: ``(forward_mm, depth_mm)`` of the ankle from the hip."""
    forward = -THIGH_LENGTH_MM * math.sin(hip_pitch) - TIBIA_LENGTH_MM * math.sin(hip_pitch + knee_pitch)
    depth = THIGH_LENGTH_MM * math.cos(hip_pitch) + TIBIA_LENGTH_MM * math.cos(hip_pitch + knee_pitch)
    return forward, depth


def leg_ik(forward_mm: float, lateral_mm: float, below_hip_mm: float) -> LegAngles:
    """Joint angles that put a leg's ankle at a point relative to its hip, sole parallel to the ground.

    Parameters
    ----------
    forward_mm, lateral_mm, below_hip_mm : float
        The ankle's position relative to the hip joint in the torso frame: ahead (+x),
        to the left (+y) and below (-z, given as a positive distance).

    Returns
    -------
    LegAngles
        Angles of either leg (the sign convention is shared; only the limits differ by side).
    """
    # Frontal plane: the roll that tilts the leg toward the target, and the leg's length
    # along its tilted axis.
    hip_roll = math.atan2(lateral_mm, below_hip_mm)
    depth = math.hypot(lateral_mm, below_hip_mm)
    hip_pitch, knee_pitch = sagittal_ik(forward_mm, depth)
    # Foot flat: the ankle undoes the hip's pitch and roll.
    return LegAngles(
        hip_roll=hip_roll,
        hip_pitch=hip_pitch,
        knee_pitch=knee_pitch,
        ankle_pitch=-(hip_pitch + knee_pitch),
        ankle_roll=-hip_roll,
    )


def leg_fk(hip_roll: float, hip_pitch: float, knee_pitch: float) -> tuple[float, float, float]:
    """The ankle relative to its hip ``(forward_mm, lateral_mm, below_hip_mm)`` for the given angles."""
    forward, depth = sagittal_fk(hip_pitch, knee_pitch)
    return forward, depth * math.sin(hip_roll), depth * math.cos(hip_roll)


# ---------------------------------------------------------------------------------------------
# Where the mass is: enough to put the centre of mass over the stance foot
# ---------------------------------------------------------------------------------------------

# Link masses, kg (NAO_FACTS.md, V3.3 URDF; limb values per side).  The upper body is lumped at
# three points: the torso at its origin, neck and head above it, each arm hanging beside it.
NECK_OFFSET_Z_MM = 126.5
HEAD_CENTRE_Z_MM = NECK_OFFSET_Z_MM + 62.0  # the project's URDF puts the head's mass 62 mm above HeadPitch
ARM_MASS_KG = 0.06996 + 0.12309 + 0.05971 + 0.07724 + 0.16653
UPPER_BODY_MASSES = (
    (1.03948, (0.0, 0.0, 0.0)),  # torso
    (0.0593, (0.0, 0.0, NECK_OFFSET_Z_MM)),  # neck
    (0.52065, (0.0, 0.0, HEAD_CENTRE_Z_MM)),  # head
    (ARM_MASS_KG, (0.0, 98.0, 40.0)),  # left arm, hanging from the shoulder
    (ARM_MASS_KG, (0.0, -98.0, 40.0)),  # right arm
)
PELVIS_AND_HIP_KG = 0.07117 + 0.1353
THIGH_KG = 0.39798
TIBIA_KG = 0.29159
ANKLE_KG = 0.13892
FOOT_KG = 0.16175


def _rotation_x(angle: float):
    c, s = math.cos(angle), math.sin(angle)
    return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))


def _rotation_y(angle: float):
    c, s = math.cos(angle), math.sin(angle)
    return ((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c))


def _matmul(a, b):
    return tuple(tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)) for i in range(3))


def _apply(rotation, vector):
    return tuple(sum(rotation[i][k] * vector[k] for k in range(3)) for i in range(3))


def leg_masses(hip_y_mm: float, angles: LegAngles) -> list[tuple[float, tuple[float, float, float]]]:
    """A leg's masses and where they are (torso frame, mm): hip, mid-thigh, mid-tibia, ankle, foot."""
    hip = (0.0, hip_y_mm, -HIP_OFFSET_Z_MM)
    thigh_rotation = _matmul(_rotation_x(angles.hip_roll), _rotation_y(angles.hip_pitch))
    knee = tuple(h + d for h, d in zip(hip, _apply(thigh_rotation, (0.0, 0.0, -THIGH_LENGTH_MM))))
    tibia_rotation = _matmul(thigh_rotation, _rotation_y(angles.knee_pitch))
    ankle = tuple(k + d for k, d in zip(knee, _apply(tibia_rotation, (0.0, 0.0, -TIBIA_LENGTH_MM))))
    foot = (ankle[0] + 20.0, ankle[1], ankle[2] - 30.0)  # the foot's mass sits low, a little ahead
    middle = lambda a, b: tuple((u + v) / 2 for u, v in zip(a, b))  # noqa: E731
    return [(PELVIS_AND_HIP_KG, hip), (THIGH_KG, middle(hip, knee)), (TIBIA_KG, middle(knee, ankle)),
            (ANKLE_KG, ankle), (FOOT_KG, foot)]


def centre_of_mass_mm(left: LegAngles, right: LegAngles) -> tuple[float, float, float]:
    """The whole robot's centre of mass in the torso frame (mm), from NAO_FACTS masses at lumped points."""
    masses = [*UPPER_BODY_MASSES, *leg_masses(HIP_OFFSET_Y_MM, left), *leg_masses(-HIP_OFFSET_Y_MM, right)]
    total = sum(mass for mass, _ in masses)
    return tuple(sum(mass * point[i] for mass, point in masses) / total for i in range(3))
