"""The NAOqi driver: the penalty kick's robot interface on a physical Nao (section VI, Fig. 8).

``NaoqiRobot`` implements :class:`rldt_course.nao.interface.NaoRobot` on ALMotion, ALMemory and
ALVideoDevice, so ``NaoPenaltyKickEnv(robot=NaoqiRobot("192.168.1.12"))`` runs the same MDP the
simulator runs.  What only a person can do on a real field (place robot and ball between
episodes, say whether the kick scored) goes through an :class:`OperatorConsole`, as the paper's
authors "manually reset the robots and ball to the correct positions between each episode".

Safety, in one place
--------------------
* **Joint limits: refuse, never clamp.**  Every joint command passes :meth:`NaoqiRobot._send`,
  which checks each target against :data:`~rldt_course.hardware.kinematics.JOINT_LIMITS` and each
  keyframe's speed against the joint's top speed (with a margin for the interpolation's peak).
  A command past a limit raises :class:`JointLimitError` and nothing is sent.  The stance is
  designed to stay inside the limits, so this error means a bug or a bad ``KickStance``.
* **The foot's workspace.**  A MOVE that would take the free foot outside
  ``[min_foot_shift_mm, max_foot_shift_mm]`` (the support foot on one side, the joint limits and
  balance on the other) is not sent: the driver puts both feet down and reports the episode as a
  fall, the MDP's outcome of "shifting its leg too far in either direction" (section V), without
  letting the robot actually topple.  It is logged as ``workspace_limit``.
* **Fallen means stop.**  Once the robot has fallen (torso tilt from ALMemory, NAOqi's fall
  flag, or the operator's word) it refuses to move or kick (:class:`RobotFallenError`) until
  :meth:`reset`, where the operator stands it up.
* **Unknown means unsafe.**  A torso angle that is NaN or cannot be read, and a fall flag that
  cannot be read, count as a fall: the driver does not move a robot whose state it does not
  know.  When the operator overrules a sensed fall, the tilt is read again before a leg moves.
* **Ctrl-C, and any other error.**  A ``KeyboardInterrupt`` during any call (or inside
  ``with NaoqiRobot(...)``) stops the running motion, puts both feet down, crouches, ramps the
  stiffness to zero, then re-raises.  Typing ``stop`` at the operator console takes the same
  path, and so does any other exception during a motion (a dropped connection in the middle of
  a kick): the safe stop is attempted, then the error propagates.  Refusals (a joint limit, a
  fallen robot, a call before :meth:`reset`) send nothing and leave the robot as it stands.

The foot shift
--------------
:meth:`NaoqiRobot.foot_shift_mm` is the commanded lateral distance from the stance (right) hip
joint to the free foot, as in the simulator (``PyBulletNao.foot_shift_mm``).  The real stance
keeps the two soles (88 mm wide) at least ``foot_clearance_mm`` apart, so its workspace lies
farther out than the simulator's: ``foot_shift_range_mm`` says where (about 159 to 200 mm with
the defaults).

The SDK (``qi``) is imported only when a connection is made, never at import time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from rldt_course.hardware.console import OperatorConsole
from rldt_course.hardware.kinematics import (
    HEAD,
    HIP_OFFSET_Y_MM,
    JOINT_LIMITS,
    LEFT_LEG,
    RIGHT_LEG,
    THIGH_LENGTH_MM,
    TIBIA_LENGTH_MM,
    centre_of_mass_mm,
    leg_fk,
    leg_ik,
)
from rldt_course.nao.interface import FALL, FOOT_SHIFT_STEP_MM, KickResult

NAOQI_PORT = 9559

# ALMemory keys the driver reads (and, for the fall flag, clears at each reset).
TORSO_ANGLE_X_KEY = "Device/SubDeviceList/InertialSensor/AngleX/Sensor/Value"  # roll, rad
TORSO_ANGLE_Y_KEY = "Device/SubDeviceList/InertialSensor/AngleY/Sensor/Value"  # pitch, rad
FALL_FLAG_KEY = "robotHasFallen"  # raised by ALMotion's fall manager

# ALVideoDevice constants (alvisiondefinitions.h).
BOTTOM_CAMERA = 1
RESOLUTIONS = {0: (160, 120), 1: (320, 240), 2: (640, 480)}  # kQQVGA, kQVGA, kVGA
YUV422_COLOR_SPACE = 9
RGB_COLOR_SPACE = 11
BGR_COLOR_SPACE = 13

# The stance keeps the torso within a few degrees of upright; tipped 0.5 rad (29 deg) a Nao on
# one leg cannot recover, so that tilt counts as a fall.
FALL_ANGLE_RAD = 0.5


class JointLimitError(ValueError):
    """A joint command would pass a joint's limit or top speed; nothing was sent."""


class RobotFallenError(RuntimeError):
    """The robot has fallen: it must be reset (stood up by the operator) before it moves again."""


class RobotNotReadyError(RuntimeError):
    """The call needs a robot standing on its right leg (after :meth:`NaoqiRobot.reset`), or an open driver."""


class NaoqiUnavailableError(ImportError):
    """The NAOqi Python SDK (module ``qi``) is not installed."""


# ---------------------------------------------------------------------------------------------
# The stance: where the joints go, as data a student can change
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class KickStance:
    """The kick engine's geometry on the real robot: stand on the right leg, aim the left foot.

    The torso stays upright and moves sideways over the right foot until the centre of mass
    (NAO_FACTS masses, :func:`~rldt_course.hardware.kinematics.centre_of_mass_mm`) is above the
    right ankle; the free left foot hangs beside it, level, lifted ``foot_lift_mm``.  Like the
    paper's engine it balances once, for the starting foot position, and does not re-balance
    when the foot moves: shifting far enough out topples the robot.

    The foot shift is measured as the simulator measures it (``rldt_course.nao.kick_engine``):
    the lateral distance from the stance (right) hip joint to the free foot, mm.

    Parameters
    ----------
    leg_length_mm : float
        Hip-to-ankle distance of the support leg (knees slightly bent; 202.9 mm is straight).
    foot_lift_mm : float
        How far the free sole is lifted above the support sole.
    foot_clearance_mm : float
        Smallest lateral distance between the two ankles: the soles are 88 mm wide (centred on
        the ankle), so closer than that the lifted foot would hit the support foot.
    start_foot_shift_mm : float or None
        Foot shift at the start of an episode; ``None`` lifts the foot straight up from where it
        stood, hip width from the other one, after the weight moved over the right foot (or out
        to ``foot_clearance_mm`` if that is farther), rounded out to whole 4 mm steps.
    max_moves_out : int
        MOVE-OUTs allowed from the start before the driver refuses (and calls it a fall).
    crouch_leg_length_mm : float
        Hip-to-ankle distance in the crouch the robot rests in.
    head_pitch : float
        Head pitch (rad, positive is down) that shows the ball to the bottom camera.
    kick_keyframes : tuple of (forward_mm, lift_mm, time_s)
        The swing as ankle positions in the plane of the (rolled) free leg: ``forward_mm`` ahead
        of the hip, ``lift_mm`` above the ready height, reached at ``time_s`` after the start.
    move_time_s, stance_time_s : float
        Duration of one MOVE and of each stage of getting onto (or off) one leg.
    """

    leg_length_mm: float = 185.0
    foot_lift_mm: float = 20.0
    foot_clearance_mm: float = 92.0
    start_foot_shift_mm: float | None = None
    max_moves_out: int = 8
    crouch_leg_length_mm: float = 120.0
    head_pitch: float = 0.45
    kick_keyframes: tuple[tuple[float, float, float], ...] = (
        (-50.0, 10.0, 0.45),  # backswing: foot back and a little up
        (80.0, 0.0, 0.70),  # strike: through the ball in 0.25 s
        (0.0, 0.0, 1.30),  # back to the ready position
    )
    move_time_s: float = 0.4
    stance_time_s: float = 1.5

    def __post_init__(self) -> None:
        if not 2 * HIP_OFFSET_Y_MM < self.leg_length_mm <= THIGH_LENGTH_MM + TIBIA_LENGTH_MM:
            raise ValueError(
                f"leg_length_mm={self.leg_length_mm} must lie in ({2 * HIP_OFFSET_Y_MM}, 202.9]: the support "
                "ankle has to reach under the centre of mass and a leg is 202.9 mm long"
            )
        if not self.min_foot_shift_mm <= self.start_shift_mm <= self.max_foot_shift_mm:
            raise ValueError(
                f"the start foot shift {self.start_shift_mm:.1f} mm must lie in the workspace "
                f"[{self.min_foot_shift_mm:.1f}, {self.max_foot_shift_mm:.1f}] mm (the lifted foot needs "
                f"foot_clearance_mm={self.foot_clearance_mm} from the support ankle)"
            )

    # -- balance and workspace -----------------------------------------------------------------

    @cached_property
    def support_offset_mm(self) -> float:
        """How far left of its hip the right ankle stands so the centre of mass is above it."""
        offset = HIP_OFFSET_Y_MM
        for _ in range(20):  # the legs' own masses move with the offset: a few fixed-point steps
            left, right = self._legs(self._start_for(offset), offset)
            offset = centre_of_mass_mm(left, right)[1] + HIP_OFFSET_Y_MM  # the right hip is at y = -50
        return offset

    def _start_for(self, support_offset_mm: float) -> float:
        if self.start_foot_shift_mm is not None:
            return float(self.start_foot_shift_mm)
        # Straight up from where the foot stood (or out to the clearance, if that is farther),
        # rounded out to whole 4 mm steps (the state's bins).
        lifted = max(2 * HIP_OFFSET_Y_MM, self.foot_clearance_mm) + support_offset_mm
        return FOOT_SHIFT_STEP_MM * math.ceil(lifted / FOOT_SHIFT_STEP_MM - 1e-9)

    @property
    def support_depth_mm(self) -> float:
        """Vertical hip-to-ankle distance of the support leg."""
        return math.sqrt(self.leg_length_mm**2 - self.support_offset_mm**2)

    @property
    def start_shift_mm(self) -> float:
        """The foot shift each episode starts from."""
        return self._start_for(self.support_offset_mm)

    @property
    def min_foot_shift_mm(self) -> float:
        """Closest the free foot may come: ``foot_clearance_mm`` from the support ankle."""
        return self.support_offset_mm + self.foot_clearance_mm

    @property
    def max_foot_shift_mm(self) -> float:
        """Farthest out the free foot may go: ``max_moves_out`` MOVEs from the start."""
        return self.start_shift_mm + self.max_moves_out * FOOT_SHIFT_STEP_MM

    # -- poses ---------------------------------------------------------------------------------

    def two_feet_pose(self, weight_on_right: bool = False) -> dict[str, float]:
        """Both soles on the ground, hip width apart; with ``weight_on_right`` the torso sits over the right foot."""
        if weight_on_right:
            # Both ankles moved left of their hips by the same amount: the torso moves right, the feet stay put.
            left = right = leg_ik(0.0, self.support_offset_mm, self.support_depth_mm)
        else:
            left = right = leg_ik(0.0, 0.0, self.leg_length_mm)
        return self._pose(left, right)

    def crouch_pose(self) -> dict[str, float]:
        """Both feet down, knees deeply bent: the pose the robot rests in before stiffness is released."""
        legs = leg_ik(0.0, 0.0, self.crouch_leg_length_mm)
        return self._pose(legs, legs)

    def one_leg_pose(self, foot_shift_mm: float, forward_mm: float = 0.0, lift_mm: float = 0.0) -> dict[str, float]:
        """Standing on the right leg with the free foot ``foot_shift_mm`` left of the stance hip.

        ``forward_mm`` and ``lift_mm`` move the free ankle within the plane of the rolled leg
        (used by the kick's keyframes).
        """
        left, right = self._legs(foot_shift_mm, self.support_offset_mm, forward_mm, lift_mm)
        return self._pose(left, right)

    def kick_trajectory(self, foot_shift_mm: float) -> tuple[list[str], list[list[float]], list[list[float]]]:
        """The swing as NAOqi ``angleInterpolation`` arguments: names, angle lists, time lists."""
        poses = [self.one_leg_pose(foot_shift_mm, forward, lift) for forward, lift, _ in self.kick_keyframes]
        times = [t for _, _, t in self.kick_keyframes]
        names = list(LEFT_LEG)
        return names, [[pose[name] for pose in poses] for name in names], [list(times) for _ in names]

    def _legs(self, foot_shift_mm: float, support_offset_mm: float, forward_mm: float = 0.0, lift_mm: float = 0.0):
        depth = math.sqrt(self.leg_length_mm**2 - support_offset_mm**2)
        right = leg_ik(0.0, support_offset_mm, depth)
        below = depth - self.foot_lift_mm
        lateral = foot_shift_mm - 2 * HIP_OFFSET_Y_MM  # from the free (left) hip
        ready = leg_ik(0.0, lateral, below)
        # Kick keyframes: move the ankle along the rolled leg's own plane, keeping its roll.
        reach = math.hypot(lateral, below) - lift_mm
        left = leg_ik(forward_mm, reach * math.sin(ready.hip_roll), reach * math.cos(ready.hip_roll))
        return left, right

    def _pose(self, left, right) -> dict[str, float]:
        pose = {"LHipYawPitch": 0.0}
        pose.update(_flat_foot(left.as_dict("L")))
        pose.update(_flat_foot(right.as_dict("R")))
        pose.update({"HeadYaw": 0.0, "HeadPitch": self.head_pitch})
        return pose


def _flat_foot(leg: dict[str, float]) -> dict[str, float]:
    """Keep the sole flat while the ankle roll can; past its range the lifted foot tilts a little.

    This is a choice of pose (only the lifted foot ever needs more roll than the ankle has), not a
    safety clamp: :meth:`NaoqiRobot._send` still refuses anything past a limit.
    """
    name = next(key for key in leg if key.endswith("AnkleRoll"))
    limit = JOINT_LIMITS[name]
    return {**leg, name: min(limit.upper, max(limit.lower, leg[name]))}


# ---------------------------------------------------------------------------------------------
# Camera images
# ---------------------------------------------------------------------------------------------


def naoqi_image_to_rgb(image: Sequence[Any]) -> np.ndarray:
    """Turn ALVideoDevice's image container into an (H, W, 3) uint8 RGB array.

    ``getImageRemote`` returns ``[width, height, layers, colour_space, seconds, microseconds,
    pixels, camera, ...]``; RGB, BGR and packed YUV422 (Y0 U Y1 V, the camera's native format)
    are understood.
    """
    if image is None:
        raise RuntimeError(
            "ALVideoDevice returned no image: another module may hold the camera, or the "
            "subscription lapsed; close other vision clients and try again"
        )
    width, height, layers, colour_space = (int(v) for v in image[:4])
    pixels = np.frombuffer(bytes(image[6]), dtype=np.uint8)
    if colour_space in (RGB_COLOR_SPACE, BGR_COLOR_SPACE):
        if layers != 3 or pixels.size != width * height * 3:
            raise ValueError(f"an RGB/BGR image of {width}x{height} needs {width * height * 3} bytes, got {pixels.size}")
        rgb = pixels.reshape(height, width, 3)
        return np.ascontiguousarray(rgb if colour_space == RGB_COLOR_SPACE else rgb[:, :, ::-1])
    if colour_space == YUV422_COLOR_SPACE:
        if width % 2 or pixels.size != width * height * 2:
            raise ValueError(f"a YUV422 image of {width}x{height} needs {width * height * 2} bytes, got {pixels.size}")
        return _yuv422_to_rgb(pixels.reshape(height, width // 2, 4))
    raise ValueError(
        f"colour space {colour_space} is not supported: subscribe with kRGBColorSpace ({RGB_COLOR_SPACE}), "
        f"kBGRColorSpace ({BGR_COLOR_SPACE}) or kYUV422ColorSpace ({YUV422_COLOR_SPACE})"
    )


def _yuv422_to_rgb(packed: np.ndarray) -> np.ndarray:
    """Packed YUYV (two pixels share U and V) to RGB with the full-range BT.601 equations."""
    y = packed[:, :, [0, 2]].astype(np.float64).reshape(packed.shape[0], -1)
    u = np.repeat(packed[:, :, 1].astype(np.float64) - 128.0, 2, axis=1)
    v = np.repeat(packed[:, :, 3].astype(np.float64) - 128.0, 2, axis=1)
    rgb = np.stack([y + 1.402 * v, y - 0.344136 * u - 0.714136 * v, y + 1.772 * u], axis=-1)
    return np.clip(np.rint(rgb), 0, 255).astype(np.uint8)


# ---------------------------------------------------------------------------------------------
# Connecting
# ---------------------------------------------------------------------------------------------


def connect_naoqi(ip: str, port: int = NAOQI_PORT) -> Any:
    """Open a ``qi.Session`` to the robot, or say clearly why it cannot be done."""
    try:
        import qi  # the optional NAOqi SDK: imported only here
    except ImportError as error:
        raise NaoqiUnavailableError(
            "NaoqiRobot needs the NAOqi Python SDK (module `qi`), which is not installed. "
            "On the computer that talks to the robot run `pip install qi` (the LibQi Python "
            "bindings), or put Aldebaran's pynaoqi SDK on PYTHONPATH. The course and its tests never "
            "need it; to rehearse an episode without a robot use RecordingRobot.dry_run()."
        ) from error
    url = f"tcp://{ip}:{port}"
    session = qi.Session()
    try:
        session.connect(url)
    except Exception as error:  # qi raises RuntimeError with the socket's message
        raise ConnectionError(
            f"cannot reach the Nao at {url} ({error}). Check that the robot is switched on and has "
            f"finished booting, that this computer is on its network (`ping {ip}`; pressing the chest "
            "button makes the robot say its address), and that NAOqi listens on port "
            f"{port}."
        ) from error
    return session


# ---------------------------------------------------------------------------------------------
# The driver
# ---------------------------------------------------------------------------------------------


@dataclass
class _State:
    foot_shift_mm: float
    standing_on_one_leg: bool = False
    stiff: bool = False
    fallen_reason: str | None = None  # set: the episode ended in a fall
    toppled: bool = False  # the robot really lies on the ground (not a refused MOVE)
    pose: dict[str, float] = field(default_factory=dict)


class NaoqiRobot:
    """The penalty kick's Nao on real hardware: NAOqi's ALMotion, ALMemory and ALVideoDevice.

    Parameters
    ----------
    ip : str or None
        The robot's address; ignored when ``session`` is given.
    port : int
        NAOqi's port (9559).
    operator : OperatorConsole or None
        Who places robot and ball and says whether the kick scored; a console on the terminal
        by default.
    session : object or None
        An open ``qi.Session`` (or anything with ``service(name)``); tests pass a fake one.
    stance : KickStance
        The kick engine's geometry.
    camera_resolution : int
        ALVideoDevice resolution index: 0 is 160x120 (the simulator's camera, so the ball's image
        coordinate has the same bins), 1 is 320x240, 2 is 640x480.
    fall_angle_rad : float
        Torso tilt (roll or pitch) that counts as a fall.
    command_log : object or None
        Anything with ``write(record: dict)`` (a :class:`~rldt_course.hardware.recording.CommandLog`):
        every NAOqi call is written to it with a timestamp.
    sleep : callable
        ``time.sleep`` by default; tests pass a no-op.
    settle_s : float
        Pause after a motion before reading the torso's tilt.
    """

    def __init__(
        self,
        ip: str | None = None,
        port: int = NAOQI_PORT,
        *,
        operator: OperatorConsole | None = None,
        session: Any = None,
        stance: KickStance | None = None,
        camera_resolution: int = 0,
        fall_angle_rad: float = FALL_ANGLE_RAD,
        command_log: Any = None,
        sleep: Callable[[float], None] = time.sleep,
        settle_s: float = 0.3,
    ) -> None:
        if camera_resolution not in RESOLUTIONS:
            raise ValueError(f"camera_resolution={camera_resolution} must be one of {sorted(RESOLUTIONS)} (see RESOLUTIONS)")
        if not 0.0 < fall_angle_rad < math.pi / 2:
            raise ValueError(f"fall_angle_rad={fall_angle_rad} must lie in (0, pi/2)")
        if session is None:
            if not ip:
                raise ValueError("give the robot's address (ip='192.168.1.12') or an open session")
            session = connect_naoqi(ip, port)
        self.session = session
        self.operator = operator if operator is not None else OperatorConsole()
        self.stance = stance if stance is not None else KickStance()
        self.camera_resolution = camera_resolution
        self.fall_angle_rad = fall_angle_rad
        self.command_log = command_log
        self.sleep = sleep
        self.settle_s = settle_s
        try:
            self.motion = session.service("ALMotion")
            self.memory = session.service("ALMemory")
            self.video = session.service("ALVideoDevice")
        except Exception as error:
            raise ConnectionError(
                f"connected, but NAOqi did not give the ALMotion/ALMemory/ALVideoDevice services ({error}): "
                "restart NAOqi on the robot and try again"
            ) from error
        self._camera_handle: str | None = None
        self._closed = False
        self._state = _State(foot_shift_mm=self.stance.start_shift_mm)
        self._call("ALMotion", "setFallManagerEnabled", True)
        self._read_pose()

    # -- the NaoRobot interface ---------------------------------------------------------------

    def reset(self, ball_offset_mm: float, rng: np.random.Generator | None = None) -> None:
        """Have the operator place robot and ball, then stand on the right leg looking at the ball.

        ``rng`` is accepted for the interface and not used: on a real field the noise of placing
        robot and ball by hand is the episode's noise (section VI).
        """
        if isinstance(ball_offset_mm, bool) or not isinstance(ball_offset_mm, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(ball_offset_mm)):
            raise ValueError(f"ball_offset_mm={ball_offset_mm!r} must be a finite number of mm left of the penalty mark")
        with self._safe_on_interrupt():
            self._check_open()
            fallen = self._state.toppled or self._torso_tilted()
            if fallen:
                self.operator.stand_up_fallen_robot()
            self._state.fallen_reason, self._state.toppled = None, False
            self._read_pose()  # the joints may have moved (fall manager, the operator's hands)
            self._stiffness(1.0, duration_s=1.0)
            if fallen:
                self._move(self.stance.crouch_pose(), 2 * self.stance.stance_time_s)
            self._move(self.stance.two_feet_pose(), self.stance.stance_time_s)
            self._state.standing_on_one_leg = False
            self.operator.place_robot_and_ball(float(ball_offset_mm))
            self.sleep(self.settle_s)
            tilt = self._tilt_problem()
            if tilt is not None:
                raise RobotFallenError(
                    f"the robot is not upright after placement ({tilt}): stand it on both feet, facing the goal, "
                    "check the inertial unit's readings, and reset again"
                )
            self._call("ALMemory", "insertData", FALL_FLAG_KEY, 0)  # a fall flag from an earlier episode
            # Weight over the right foot, then lift the left one to the start shift (section V).
            self._move(self.stance.two_feet_pose(weight_on_right=True), self.stance.stance_time_s)
            start = self.stance.start_shift_mm
            self._move(self.stance.one_leg_pose(start), self.stance.stance_time_s)
            self._state.foot_shift_mm = start
            self._state.standing_on_one_leg = True
            self.sleep(self.settle_s)
            self.has_fallen()

    def shift_foot(self, direction: int) -> None:
        """MOVE-OUT (``+1``) or MOVE-IN (``-1``): the free foot 4 mm out from or in toward the hip."""
        if direction not in (1, -1) or isinstance(direction, bool):
            raise ValueError(f"direction={direction!r} must be +1 (MOVE-OUT) or -1 (MOVE-IN)")
        with self._safe_on_interrupt():
            self._check_ready_to_move("shift the foot")
            target = self._state.foot_shift_mm + direction * FOOT_SHIFT_STEP_MM
            low, high = self.stance.min_foot_shift_mm, self.stance.max_foot_shift_mm
            if not low - 1e-9 <= target <= high + 1e-9:
                # Too far in either direction: on the real robot this ends the episode as a fall
                # (section V) without letting it topple over.
                self._log("workspace_limit", foot_shift_mm=target, workspace_mm=[low, high])
                self._state.fallen_reason = f"workspace_limit: foot shift {target:.0f} mm is outside [{low:.0f}, {high:.0f}] mm"
                self._both_feet_down()
                return
            self._move(self.stance.one_leg_pose(target), self.stance.move_time_s)
            self._state.foot_shift_mm = target
            self.sleep(self.settle_s)
            # Commanded and measured side by side: how well the real leg follows (section VI's noise).
            self._log("foot_shift", commanded_mm=target, measured_mm=self.measured_foot_shift_mm())
            self.has_fallen()

    def foot_shift_mm(self) -> float:
        """The free foot's commanded lateral distance from the stance (right) hip joint, mm."""
        return float(self._state.foot_shift_mm)

    @property
    def foot_shift_range_mm(self) -> tuple[float, float]:
        """The free foot's workspace ``(min, max)`` in mm: a MOVE beyond it is refused and ends as a fall."""
        return (self.stance.min_foot_shift_mm, self.stance.max_foot_shift_mm)

    def has_fallen(self) -> bool:
        """True once the torso tilts past ``fall_angle_rad``, NAOqi's fall flag rises, or a MOVE left the workspace."""
        if self._state.fallen_reason is None and not self._closed:
            tilt = self._tilt_problem()
            if tilt is not None:
                # A robot tilted past the limit lies on the ground; one whose tilt is unknown may
                # still stand, so its motors keep holding it until the operator has looked.
                self._mark_fallen(tilt, toppled=not tilt.startswith("unknown"))
            else:
                flag = self._fall_flag()
                if flag is None:
                    self._mark_fallen(f"unknown: NAOqi's fall flag ({FALL_FLAG_KEY}) could not be read", toppled=False)
                elif flag:
                    self._mark_fallen(f"ALMemory {FALL_FLAG_KEY}")
        return self._state.fallen_reason is not None

    def kick(self) -> KickResult:
        """Swing the free leg through the ball; the operator says whether it scored."""
        with self._safe_on_interrupt():
            self._check_ready_to_move("kick")
            names, angles, times = self.stance.kick_trajectory(self._state.foot_shift_mm)
            self._send(names, angles, times, label="kick")
            self.sleep(self.settle_s)
            if self.has_fallen():
                outcome = FALL if self.operator.confirm_fall() else self.operator.kick_outcome(allow_fall=False)
                if outcome == FALL and not self._state.toppled:
                    # The sensors did not know (unknown reading); the operator saw it fall: release the motors.
                    self._mark_fallen(f"the operator confirmed a fall ({self._state.fallen_reason})")
                if outcome != FALL:  # the operator overrules the sensors
                    overruled = self._state.fallen_reason
                    self._state.fallen_reason, self._state.toppled = None, False
                    tilt = self._tilt_problem()  # read again: no leg moves on the sensed fall's old reading
                    if tilt is not None:
                        self._state.fallen_reason = (f"{tilt}, after the operator overruled the sensed fall "
                                                     f"({overruled}): no leg motion sent")
                        self._log("overrule_refused", reason=self._state.fallen_reason)
                        self._log("kick_outcome", outcome=outcome)
                        return KickResult(outcome=outcome, ball_path=None)
                    self._read_pose()
                    self._stiffness(1.0, duration_s=1.0)  # hold the robot again
            else:
                outcome = self.operator.kick_outcome()
                if outcome == FALL:
                    self._mark_fallen("the operator saw a fall")
            self._log("kick_outcome", outcome=outcome)
            if outcome != FALL:
                self._both_feet_down()
            return KickResult(outcome=outcome, ball_path=None)

    def camera_image(self) -> np.ndarray:
        """The bottom camera's current image, (H, W, 3) uint8 RGB."""
        with self._safe_on_interrupt():
            self._check_open()
            if self._camera_handle is None:
                self._camera_handle = self._call(
                    "ALVideoDevice", "subscribeCamera", "rldt_course_kick", BOTTOM_CAMERA,
                    self.camera_resolution, RGB_COLOR_SPACE, 15,
                )
            return naoqi_image_to_rgb(self._call("ALVideoDevice", "getImageRemote", self._camera_handle))

    def close(self) -> None:
        """Rest the robot (feet down, crouch, stiffness off), unsubscribe the camera, close the session."""
        if self._closed:
            return
        try:
            self.rest()
        finally:
            if self._camera_handle is not None:
                self._call("ALVideoDevice", "unsubscribe", self._camera_handle)
                self._camera_handle = None
            self._closed = True
            closer = getattr(self.session, "close", None)
            if callable(closer):
                closer()

    # -- safety --------------------------------------------------------------------------------

    def rest(self) -> None:
        """The safe pose: stop motion, both feet down (unless fallen), crouch, then release stiffness.

        Stiffness is released only in the crouch (or after a fall): a standing Nao without
        stiffness collapses.  Does nothing when the driver holds no stiffness.
        """
        if not self._state.stiff:
            return
        self._log("safe_stop", fallen=self._state.fallen_reason)
        self._call("ALMotion", "killAll")  # stop an interpolation still running on the robot
        self._read_pose()
        if not self._state.toppled and not self._torso_tilted():
            self._both_feet_down()
            self._move(self.stance.crouch_pose(), self.stance.stance_time_s)
        self._stiffness(0.0, duration_s=1.0)

    def __enter__(self) -> "NaoqiRobot":
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
            self._log("interrupted", where="with-block")
        self.close()

    @contextmanager
    def _safe_on_interrupt(self) -> Iterator[None]:
        try:
            yield
        except (JointLimitError, RobotFallenError, RobotNotReadyError):
            raise  # a refusal: nothing was sent, the robot stands as it stood
        except BaseException as error:
            # Ctrl-C, the operator typing "stop", or anything else mid-motion (a dropped
            # connection): attempt the safe pose first, then let the error propagate.
            interrupted = isinstance(error, KeyboardInterrupt)
            self._log("interrupted" if interrupted else "error", where="episode",
                      **({} if interrupted else {"error": f"{type(error).__name__}: {error}"}))
            try:
                self.rest()
            except Exception as stop_error:  # the safe stop failed too (e.g. the connection is gone)
                if hasattr(error, "add_note"):
                    error.add_note(f"the safe stop after it failed as well ({type(stop_error).__name__}: "
                                   f"{stop_error}): check the robot by hand before touching it")
            raise

    def _check_open(self) -> None:
        if self._closed:
            raise RobotNotReadyError("this NaoqiRobot is closed: create a new one to talk to the robot again")

    def _check_ready_to_move(self, what: str) -> None:
        self._check_open()
        # A fall already known is refused before anything is read; then the robot must stand on
        # one leg; then the sensors are read afresh.
        known_fall = self._state.fallen_reason is not None
        if not known_fall and not self._state.standing_on_one_leg:
            raise RobotNotReadyError(f"cannot {what} before reset() has put the robot on its right leg")
        if known_fall or self.has_fallen():
            raise RobotFallenError(
                f"refusing to {what}: the robot has fallen or its state is unknown ({self._state.fallen_reason}); "
                "call reset() so the operator can stand it up"
            )

    def _mark_fallen(self, reason: str, toppled: bool = True) -> None:
        self._state.fallen_reason, self._state.toppled = reason, toppled
        self._log("fallen", reason=reason)
        if toppled:
            # A fallen robot's motors should not fight the ground (NAOqi's fall manager does the same).
            self._stiffness(0.0, duration_s=0.2)

    def _both_feet_down(self) -> None:
        if self._state.standing_on_one_leg:
            self._move(self.stance.two_feet_pose(weight_on_right=True), self.stance.stance_time_s)
            self._state.standing_on_one_leg = False
        self._move(self.stance.two_feet_pose(), self.stance.stance_time_s)

    # -- sensors ---------------------------------------------------------------------------------

    def torso_angles(self) -> tuple[float, float]:
        """The inertial unit's torso roll and pitch (ALMemory AngleX, AngleY), rad."""
        return (
            float(self._call("ALMemory", "getData", TORSO_ANGLE_X_KEY)),
            float(self._call("ALMemory", "getData", TORSO_ANGLE_Y_KEY)),
        )

    def measured_foot_shift_mm(self) -> float:
        """The free foot's shift from the joint sensors (forward kinematics), to compare with the command."""
        hip_roll, hip_pitch, knee = self._call("ALMotion", "getAngles", ["LHipRoll", "LHipPitch", "LKneePitch"], True)
        _, lateral, _ = leg_fk(float(hip_roll), float(hip_pitch), float(knee))
        return 2 * HIP_OFFSET_Y_MM + lateral  # the free hip is 100 mm left of the stance hip

    def _tilt_problem(self) -> str | None:
        """Why the torso reading is unsafe (tilted past ``fall_angle_rad``, NaN, unreadable), or None if upright."""
        try:
            angle_x, angle_y = self.torso_angles()
        except Exception as error:  # noqa: BLE001  (any failed read: the tilt is unknown)
            return f"unknown: the torso angles could not be read ({type(error).__name__}: {error})"
        if not (math.isfinite(angle_x) and math.isfinite(angle_y)):
            # max() and > are both False on NaN: an unknown angle must never read as upright.
            return f"unknown: the torso angle reads AngleX {angle_x}, AngleY {angle_y}"
        if max(abs(angle_x), abs(angle_y)) > self.fall_angle_rad:
            return f"torso tilted (AngleX {angle_x:+.2f}, AngleY {angle_y:+.2f} rad)"
        return None

    def _torso_tilted(self) -> bool:
        """True if the torso is tilted past the limit or its tilt is unknown."""
        return self._tilt_problem() is not None

    def _fall_flag(self) -> bool | None:
        """NAOqi's fall flag, or None if it cannot be read (unknown, which counts as unsafe)."""
        try:
            value = self._call("ALMemory", "getData", FALL_FLAG_KEY)
        except Exception:  # noqa: BLE001  (reset() writes the key, so a failed read is a real failure)
            return None
        try:
            if isinstance(value, float) and not math.isfinite(value):
                return None
            return bool(value)
        except Exception:  # noqa: BLE001  (a value that is not a flag)
            return None

    # -- the one gate every joint command passes ---------------------------------------------

    def _move(self, pose: Mapping[str, float], duration_s: float) -> None:
        """Interpolate to ``pose`` in ``duration_s`` seconds (one keyframe per joint)."""
        names = [name for name in (*HEAD, *LEFT_LEG, *RIGHT_LEG) if name in pose]
        self._send(names, [[pose[name]] for name in names], [[duration_s] for _ in names], label="pose")

    def _send(self, names: list[str], angles: list[list[float]], times: list[list[float]], label: str) -> None:
        """Check a keyframed joint command against every limit, then send it with ``angleInterpolation``."""
        check_joint_command(names, angles, times, start=self._state.pose)
        self._call("ALMotion", "angleInterpolation", names, angles, times, True, label=label)
        self._state.pose.update({name: keys[-1] for name, keys in zip(names, angles)})

    def _stiffness(self, value: float, duration_s: float) -> None:
        self._call("ALMotion", "stiffnessInterpolation", "Body", value, duration_s)
        self._state.stiff = value > 0.0

    def _read_pose(self) -> None:
        """Take the joints' measured angles as the start of the next command (for its speed check)."""
        names = [*HEAD, *LEFT_LEG, *RIGHT_LEG]
        measured = self._call("ALMotion", "getAngles", names, True)
        self._state.pose = {name: float(angle) for name, angle in zip(names, measured)}

    def _call(self, service: str, method: str, *args: Any, label: str | None = None) -> Any:
        target = {"ALMotion": self.motion, "ALMemory": self.memory, "ALVideoDevice": self.video}[service]
        record = {"level": "naoqi", "service": service, "method": method, "args": _jsonable(args)}
        if label is not None:
            record["label"] = label
        if self.command_log is not None:
            self.command_log.write(record)
        return getattr(target, method)(*args)

    def _log(self, event: str, **fields: Any) -> None:
        if self.command_log is not None:
            self.command_log.write({"level": "driver", "event": event, **_jsonable(fields)})


# Interpolation between keyframes peaks above the average speed; keep the average this far below
# the joint's top speed.
VELOCITY_MARGIN = 1.5


def check_joint_command(
    names: Sequence[str],
    angles: Sequence[Sequence[float]],
    times: Sequence[Sequence[float]],
    start: Mapping[str, float] | None = None,
) -> None:
    """Refuse a keyframed joint command that passes a joint's range or top speed.

    Parameters
    ----------
    names, angles, times : sequences
        As ``ALMotion.angleInterpolation`` takes them: joint names, each joint's target angles
        (rad) and the times (s, increasing, positive) at which they are reached.
    start : mapping or None
        The joints' angles before the command, to check the first keyframe's speed; joints missing
        from it are checked on range only.

    Raises
    ------
    JointLimitError
        Naming the joint, the value and its allowed range or speed.
    """
    if not (len(names) == len(angles) == len(times)):
        raise JointLimitError(f"{len(names)} names, {len(angles)} angle lists and {len(times)} time lists must match")
    start = start or {}
    for name, keys, stamps in zip(names, angles, times):
        limit = JOINT_LIMITS.get(name)
        if limit is None:
            raise JointLimitError(f"joint {name!r} has no known limit, so the driver will not command it (known: {sorted(JOINT_LIMITS)})")
        if len(keys) != len(stamps) or not keys:
            raise JointLimitError(f"{name}: {len(keys)} angles but {len(stamps)} times")
        previous_angle, previous_time = start.get(name), 0.0
        for angle, stamp in zip(keys, stamps):
            angle, stamp = float(angle), float(stamp)
            if not math.isfinite(angle) or not limit.contains(angle):
                raise JointLimitError(f"{name} = {angle:.4f} rad is outside its range [{limit.lower}, {limit.upper}] rad")
            if not stamp > previous_time:
                raise JointLimitError(f"{name}: keyframe times must increase from 0, got {stamp} after {previous_time}")
            if previous_angle is not None:
                speed = abs(angle - previous_angle) / (stamp - previous_time)
                if speed * VELOCITY_MARGIN > limit.max_velocity:
                    raise JointLimitError(
                        f"{name} would move at {speed:.2f} rad/s (x{VELOCITY_MARGIN} margin) but its top speed is "
                        f"{limit.max_velocity} rad/s: give the motion more time"
                    )
            previous_angle, previous_time = angle, stamp


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(key): _jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(item) for item in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, (bytes, bytearray)):
        return f"<{len(value)} bytes>"
    return value
