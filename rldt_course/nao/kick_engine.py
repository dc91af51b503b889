"""The kick engine of section V: stand on the right leg, shift the free left foot, swing and kick.

"For each episode, the agent started our normal kick engine, standing on its right leg and
looking down at the ball. The learning algorithm then controlled the free left leg with three
available actions: MOVE-OUT, MOVE-IN, and KICK."  This module is that engine for the PyBullet
Nao of ``robots/nao_urdf``:

* **Stance.**  The torso leans over the right (stance) foot until the robot's centre of mass is
  above the middle of that foot; the free left foot hangs beside it, level and lifted a little
  off the carpet; the head pitches down so the ball is in the bottom camera's image.  The lean
  is solved once from the model's own masses (:meth:`KickEngine.solve_balance`) for the starting
  foot position and then kept: like the paper's engine it does not re-balance when the foot is
  shifted, so shifting too far changes what the robot stands on.
* **MOVE-OUT / MOVE-IN.**  Inverse kinematics in the frontal plane: the free foot's target moves
  4 mm sideways at constant height, the hip roll and ankle roll (and the knee, for the leg
  length) follow from planar geometry, and the foot stays level (:func:`leg_inverse_kinematics`)
  (the ankle roll's range allows it throughout the foot's workspace, below).
* **KICK.**  A backswing (hip pitch back, knee bent) and a forward swing (hip pitch forward, knee
  extending) through the ball, every joint a PyBullet ``POSITION_CONTROL`` motor limited to the
  URDF's effort and velocity.  The ball moves only by contact with the foot.
* **The foot's workspace** (section V: the robot falls "by shifting its leg too far in either
  direction").  Inward the free foot may not be driven into the stance foot (its target must keep
  the soles' inner edges apart); outward the free ankle roll must still be able to hold the sole
  level (beyond its joint limit the foot hangs tilted and the kick meets the ball with its edge).
  A MOVE past either limit is not carried out and counts as a fall, as on the real robot
  (``rldt_course.hardware.driver``): :meth:`KickEngine.foot_shift_limits`.
* **Falling** is read from the torso's pose: tilted more than ``FALL_TILT_RAD`` from upright, or
  the torso origin lower than ``FALL_TORSO_HEIGHT_M``; or a MOVE left the foot's workspace.

All lengths are metres and angles radians, in the world frame of ``rldt_course.nao.scene`` (+x
toward the goal, +y to the robot's left, z up) unless a name says otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from rldt_course.nao import urdf as nao_urdf
from rldt_course.nao.interface import FOOT_SHIFT_STEP_MM

# Link lengths of the Nao V3.3 (NAO_FACTS.md; the same numbers build robots/nao_urdf/nao.urdf).
HIP_OFFSET_Y = 0.050
HIP_OFFSET_Z = 0.085
THIGH_LENGTH = 0.100
TIBIA_LENGTH = 0.1029
FOOT_HEIGHT = 0.04519
# The footprint (robots/nao_urdf/README.md): 110 mm ahead of the ankle to 47 mm behind it, 50 mm
# outward and 38 mm inward of it.  The inner edges of the two feet meet when the ankles are
# 2 x 38 mm apart; each sole's middle (its Sole_frame) lies 6 mm outboard of its ankle.
FOOT_INNER_Y = 0.038
FOOT_OUTER_Y = 0.050
SOLE_OUTBOARD_Y = (FOOT_OUTER_Y - FOOT_INNER_Y) / 2

# Fall detection from the torso's pose.
FALL_TILT_RAD = 0.6  # about 34 degrees from upright: position-controlled legs cannot recover from that
FALL_TORSO_HEIGHT_M = 0.20  # the torso origin stands about 0.32 m high on one leg

LEG_JOINT_SUFFIXES = ("HipRoll", "HipPitch", "KneePitch", "AnklePitch", "AnkleRoll")


def _rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def leg_inverse_kinematics(ankle: np.ndarray, foot_roll: float = 0.0, foot_pitch: float = 0.0) -> dict[str, float]:
    """Joint angles that put a leg's ankle at ``ankle`` with the foot at a given roll and pitch.

    Planar geometry, with the hip yaw-pitch joint at zero:

    * frontal plane: the hip roll points the leg at the ankle, ``roll = atan2(y, -z)``, and the
      ankle roll undoes it (plus ``foot_roll``), which keeps the foot level;
    * sagittal plane of the rolled leg: the thigh and the tibia are a two-link arm reaching
      ``(x, -sqrt(y^2 + z^2))``; the knee angle follows from the law of cosines, the hip pitch
      from the direction to the ankle, and the ankle pitch cancels their sum (plus ``foot_pitch``).

    Parameters
    ----------
    ankle : array (3,)
        The ankle joint relative to the hip joint, in the torso frame (x forward, y left, z up).
    foot_roll, foot_pitch : float
        The foot's roll and pitch relative to the torso (0 keeps the sole parallel to the torso's
        x-y plane).

    Returns
    -------
    dict
        ``{"HipRoll", "HipPitch", "KneePitch", "AnklePitch", "AnkleRoll"}`` in radians (Aldebaran's
        signs: positive hip pitch swings the leg backward, positive knee pitch bends the knee).
        A target out of reach is pulled back onto the sphere the leg can reach.
    """
    x, y, z = (float(v) for v in ankle)
    hip_roll = math.atan2(y, -z)
    reach_down = math.hypot(y, z)  # hip-to-ankle distance within the rolled leg's plane, downward
    distance = math.hypot(x, reach_down)
    longest = THIGH_LENGTH + TIBIA_LENGTH - 1e-6
    shortest = abs(THIGH_LENGTH - TIBIA_LENGTH) + 1e-6
    distance = min(max(distance, shortest), longest)
    cos_knee = (distance**2 - THIGH_LENGTH**2 - TIBIA_LENGTH**2) / (2 * THIGH_LENGTH * TIBIA_LENGTH)
    knee = math.acos(max(-1.0, min(1.0, cos_knee)))
    # Angle of the hip-ankle line behind straight down, and of the tibia's offset from the thigh.
    direction = math.atan2(-x, reach_down)
    offset = math.atan2(TIBIA_LENGTH * math.sin(knee), THIGH_LENGTH + TIBIA_LENGTH * math.cos(knee))
    hip_pitch = direction - offset
    ankle_pitch = foot_pitch - (hip_pitch + knee)
    ankle_roll = foot_roll - hip_roll
    return {"HipRoll": hip_roll, "HipPitch": hip_pitch, "KneePitch": knee,
            "AnklePitch": ankle_pitch, "AnkleRoll": ankle_roll}


def leg_forward_kinematics(angles: dict[str, float]) -> np.ndarray:
    """The ankle relative to the hip (torso frame) for leg joint angles; the inverse of the IK's position."""
    roll, pitch, knee = angles["HipRoll"], angles["HipPitch"], angles["KneePitch"]
    in_plane_x = -THIGH_LENGTH * math.sin(pitch) - TIBIA_LENGTH * math.sin(pitch + knee)
    in_plane_down = THIGH_LENGTH * math.cos(pitch) + TIBIA_LENGTH * math.cos(pitch + knee)
    return np.array([in_plane_x, in_plane_down * math.sin(roll), -in_plane_down * math.cos(roll)])


@dataclass
class KickParameters:
    """The kick engine's settings (metres, radians, seconds).

    The defaults were chosen by measuring the PyBullet model (README of robots/nao_urdf): a
    slightly bent stance knee, a lean that puts the centre of mass over the stance foot, the free
    foot 12 mm off the carpet (so its rounded toe meets the 65 mm ball near its equator), a slow
    backswing and a strike at the motors' full speed.
    """

    # Stance.
    stance_leg_length: float = 0.190  # hip-to-ankle height of the stance leg (0.2029 is straight)
    torso_roll: float = 0.10  # lean of the torso toward the stance side
    foot_lift: float = 0.012  # free sole above the carpet
    # Free ankle from the stance hip at the start of an episode: section VI's 4 MOVE-OUTs put the
    # paper's foot 112 mm from the hip, so it started 96 mm from the middle of the hips, which is
    # 146 mm from the stance hip (identification.py; the stance foot's balance then leaves 8 mm
    # between the soles' inner edges).
    start_foot_shift: float = 0.146
    head_pitch: float = 0.50  # look down: the ball lies in the bottom camera's image
    arms: dict[str, float] = field(default_factory=lambda: {
        "LShoulderPitch": 1.45, "RShoulderPitch": 1.45, "LShoulderRoll": 0.15, "RShoulderRoll": -0.15,
        "LElbowYaw": -1.2, "RElbowYaw": 1.2, "LElbowRoll": -0.5, "RElbowRoll": 0.5})
    # Motors: PyBullet's position motor drives each joint toward its target at
    # position_gain x error / time step, capped by the URDF's velocity and effort.
    position_gain: float = 0.10  # stance leg, arms, head: higher gains make the one-legged stance rock
    free_leg_position_gain: float = 0.35  # the free leg follows its targets briskly
    # Settling.
    settle_time: float = 0.15  # after placing the robot in its stance
    move_time: float = 0.06  # minimum simulated time of one MOVE (the foot gets there in about 50 ms)
    move_max_time: float = 1.2  # a MOVE ends at the latest after this, or earlier once the robot is still
    still_angular_speed: float = 0.05  # rad/s of the torso: "still"
    # Kick (section V: "swing the leg and kick"), planned in joint space around the contact
    # pose: the free ankle ``contact_forward`` ahead of where it stands and ``contact_lift`` higher,
    # the sole level.  The backswing bends hip pitch and knee ``swing_amplitude`` back from the
    # contact pose and the ankle ``ankle_share`` times that the other way; the strike drives all
    # three ``overshoot`` beyond the contact pose, so the motors (all with the same top speed) are
    # still at full speed when the toe meets the ball: hip swing, knee extension and ankle add up.
    # With ankle_share 1.5 (measured best) the toe points a little down in the backswing, clear of
    # the carpet, and a little up (about 0.15 rad) at contact.
    contact_forward: float = 0.050
    contact_lift: float = 0.006
    swing_amplitude: float = 0.30
    ankle_share: float = 1.5
    overshoot: float = 0.30
    backswing_time: float = 0.30
    backswing_speed: float = 0.40  # fraction of the motors' top speed: a slow backswing does not rock the robot
    strike_time: float = 0.20
    recover_time: float = 0.40  # the leg returns to its stance at half speed: the swing is over
    foot_restitution: float = 1.0  # a rigid foot: the bounce is the ball's (its restitution is set by the scene)
    # Torsional friction of the soles (m): without it the one-legged robot slowly spins on its foot.
    foot_spinning_friction: float = 0.02
    # Kick variation (section VI: the same leg position scores often but not always), identified
    # from the paper's measurements of its kick inside the ranges a 2009 Nao allows
    # (rldt_course/identification.py, `python -m rldt_course calibrate --identify`).
    swing_speed_spread: float = 0.05  # each kick's motor speed is scaled by 1 - U(0, this)
    strike_timing_spread: float = 0.01  # seconds of uniform jitter of the backswing's end
    # Standard deviation (m) of where the swing puts the foot sideways, like the play of a real
    # Nao's hip and ankle roll gears (normal, cut at 2.5 standard deviations).
    swing_lateral_spread: float = 0.002
    # Standard deviation (rad) of the HipYawPitch motor's angle during the swing: the gears' play
    # and the position error of a loaded Nao joint, 1.5 degrees.  The one motor turns both hips
    # (RHipYawPitch mimics it), so the free foot yaws and the robot turns a little on its stance
    # foot (normal, cut at 2.5 standard deviations).
    swing_yaw_spread: float = 0.026


@dataclass(frozen=True)
class KickVariation:
    """One kick's physical variation (section VI: the same leg position scores often but not always).

    Attributes
    ----------
    speed : float
        Fraction of the motors' top speed in the strike (1 - U(0, ``swing_speed_spread``)).
    backswing_offset : float
        Seconds added to the backswing (U(-``strike_timing_spread``, +``strike_timing_spread``)).
    lateral : float
        Where the swing puts the foot sideways, m, out for positive (hip play).
    hip_yaw : float
        The HipYawPitch motor's angle during the swing, rad (foot yaw).
    """

    speed: float = 1.0
    backswing_offset: float = 0.0
    lateral: float = 0.0
    hip_yaw: float = 0.0

    @classmethod
    def draw(cls, rng: np.random.Generator, parameters: "KickParameters") -> "KickVariation":
        """A kick's variation drawn from ``rng`` with the spreads of ``parameters``."""
        return cls(speed=1.0 - float(rng.uniform(0.0, parameters.swing_speed_spread)),
                   backswing_offset=float(rng.uniform(-parameters.strike_timing_spread,
                                                      parameters.strike_timing_spread)),
                   lateral=parameters.swing_lateral_spread * float(np.clip(rng.standard_normal(), -2.5, 2.5)),
                   hip_yaw=parameters.swing_yaw_spread * float(np.clip(rng.standard_normal(), -2.5, 2.5)))


class KickEngine:
    """The section V kick engine for one PyBullet Nao: stance, MOVE-OUT / MOVE-IN, KICK, and falls.

    Parameters
    ----------
    client_id : int
        The PyBullet client the robot lives in.
    body_id : int
        The loaded Nao (``robots/nao_urdf/nao.urdf``), free base.
    parameters : KickParameters, optional
        The engine's settings.
    time_step : float
        The simulator's step, seconds (the engine counts time in steps of this length).
    """

    def __init__(self, client_id: int, body_id: int, parameters: KickParameters | None = None,
                 time_step: float = 1.0 / 240.0):
        self.client_id = client_id
        self.body_id = body_id
        self.parameters = parameters if parameters is not None else KickParameters()
        self.time_step = float(time_step)
        self.joints = nao_urdf.joint_indices(client_id, body_id)
        self.links = nao_urdf.link_indices(client_id, body_id)
        missing = [name for name in (*nao_urdf.ACTUATED_JOINTS, *nao_urdf.MIMIC_JOINTS) if name not in self.joints]
        if missing:
            raise ValueError(f"the loaded robot lacks the Nao joints {missing}: load robots/nao_urdf/nao.urdf")
        self.motors = {}
        for name in (*nao_urdf.ACTUATED_JOINTS, *nao_urdf.MIMIC_JOINTS):
            info = p.getJointInfo(body_id, self.joints[name], physicsClientId=client_id)
            self.motors[name] = (info[8], info[9], info[10], info[11])  # lower, upper, effort, velocity
        # The feet: rigid and grippy (the carpet's friction and the ball's bounce are the scene's).
        for name in ("LFoot", "RFoot"):
            p.changeDynamics(body_id, self.links[name], restitution=self.parameters.foot_restitution,
                             lateralFriction=1.0, spinningFriction=self.parameters.foot_spinning_friction,
                             physicsClientId=client_id)
        self.masses = {link: p.getDynamicsInfo(body_id, link, physicsClientId=client_id)[0]
                       for link in self.links.values()}
        # Where the stance ankle sits under the stance hip (x, y), found by solve_balance().
        self.stance_ankle_xy = np.zeros(2)
        self.foot_shift_target = self.parameters.start_foot_shift
        self.targets: dict[str, float] = {}
        self._gains = {name: self.parameters.free_leg_position_gain for name in nao_urdf.LEFT_LEG_JOINTS}
        self.speed_scale = 1.0
        self.steps = 0
        self._limits: tuple[float, float] | None = None
        self.left_workspace = False  # a MOVE tried to take the foot past foot_shift_limits()

    # ------------------------------------------------------------------------------- geometry
    def _torso_rotation(self) -> np.ndarray:
        # Positive roll about x lowers the right (stance) side.
        return _rot_x(self.parameters.torso_roll)

    def stance_joint_angles(self, foot_shift: float | None = None, free_ankle_offset=(0.0, 0.0)) -> dict[str, float]:
        """Joint angles of the one-legged stance with the free foot ``foot_shift`` out from the stance hip.

        Positions are worked out in a frame at the stance hip with world axes: the stance ankle is
        ``stance_leg_length`` below it (shifted by the balance solution), the free ankle
        ``foot_shift`` to its left at the height that lifts the free sole ``foot_lift`` off the
        carpet, plus ``free_ankle_offset`` (forward, up) during a kick.  Each is turned into the
        leaning torso's frame and handed to :func:`leg_inverse_kinematics` with the foot roll
        that keeps the sole level in the world.
        """
        prm = self.parameters
        shift = self.foot_shift_target if foot_shift is None else float(foot_shift)
        rotation = self._torso_rotation()
        to_torso = rotation.T
        stance_ankle = np.array([self.stance_ankle_xy[0], self.stance_ankle_xy[1], -prm.stance_leg_length])
        free_hip = rotation @ np.array([0.0, 2 * HIP_OFFSET_Y, 0.0])
        free_ankle = np.array([self.stance_ankle_xy[0] + free_ankle_offset[0], shift,
                               -prm.stance_leg_length + prm.foot_lift + free_ankle_offset[1]])
        angles = {"HeadYaw": 0.0, "HeadPitch": prm.head_pitch, "LHipYawPitch": 0.0, "RHipYawPitch": 0.0}
        angles.update(prm.arms)
        level = -prm.torso_roll  # foot roll relative to the torso that makes the sole level in the world
        for side, ankle in (("R", to_torso @ stance_ankle), ("L", to_torso @ (free_ankle - free_hip))):
            for suffix, angle in leg_inverse_kinematics(ankle, foot_roll=level).items():
                angles[side + suffix] = angle
        return angles

    def _reset_pose(self, angles: dict[str, float], stance_sole_xy) -> None:
        """Teleport the robot into a pose, the stance sole flat on the carpet at ``stance_sole_xy``."""
        cid, body = self.client_id, self.body_id
        orientation = p.getQuaternionFromEuler((self.parameters.torso_roll, 0.0, 0.0))
        p.resetBasePositionAndOrientation(body, (0.0, 0.0, 1.0), orientation, physicsClientId=cid)
        for name, angle in angles.items():
            p.resetJointState(body, self.joints[name], angle, 0.0, physicsClientId=cid)
        sole = np.asarray(p.getLinkState(body, self.links[nao_urdf.RIGHT_SOLE_LINK], computeForwardKinematics=True,
                                         physicsClientId=cid)[4])
        base, _ = p.getBasePositionAndOrientation(body, physicsClientId=cid)
        position = np.asarray(base) + np.array([stance_sole_xy[0] - sole[0], stance_sole_xy[1] - sole[1],
                                                 0.0005 - sole[2]])
        p.resetBasePositionAndOrientation(body, position.tolist(), orientation, physicsClientId=cid)
        p.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0), physicsClientId=cid)

    def centre_of_mass(self) -> np.ndarray:
        """The robot's centre of mass in the world (3,), from every link's mass and position."""
        cid, body = self.client_id, self.body_id
        total = np.zeros(3)
        mass_sum = 0.0
        for link, mass in self.masses.items():
            if link == -1:
                position = p.getBasePositionAndOrientation(body, physicsClientId=cid)[0]
            else:
                position = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=cid)[0]
            total += mass * np.asarray(position)
            mass_sum += mass
        return total / mass_sum

    def link_position(self, name: str) -> np.ndarray:
        """World position (3,) of a link frame (e.g. ``LSole_frame``)."""
        link = self.links[name]
        if link == -1:
            return np.asarray(p.getBasePositionAndOrientation(self.body_id, physicsClientId=self.client_id)[0])
        return np.asarray(p.getLinkState(self.body_id, link, computeForwardKinematics=True,
                                         physicsClientId=self.client_id)[4])

    def joint_position(self, name: str) -> np.ndarray:
        """World position (3,) of a joint's axis point (the child link's frame origin)."""
        return np.asarray(p.getLinkState(self.body_id, self.joints[name], computeForwardKinematics=True,
                                         physicsClientId=self.client_id)[4])

    def solve_balance(self, iterations: int = 6) -> np.ndarray:
        """Place the stance ankle under the hip so the centre of mass is over the middle of the stance foot.

        Teleports the robot (so call it before an episode starts).  The robot's centre of mass
        moves with everything above the stance foot; a few fixed-point steps move the stance
        ankle by the remaining horizontal error until it is below a tenth of a millimetre.

        Returns
        -------
        numpy.ndarray
            The stance ankle's (x, y) relative to the stance hip, also kept in ``stance_ankle_xy``.
        """
        for _ in range(iterations):
            self._reset_pose(self.stance_joint_angles(self.parameters.start_foot_shift), (0.0, 0.0))
            error = (self.centre_of_mass() - self.link_position(nao_urdf.RIGHT_SOLE_LINK))[:2]
            if np.max(np.abs(error)) < 1e-4:
                break
            # Moving the ankle by d under the hip moves the sole by +d relative to the mass above it.
            self.stance_ankle_xy = self.stance_ankle_xy + error
        return self.stance_ankle_xy.copy()

    # ------------------------------------------------------------------------------- motors
    def command(self, angles: dict[str, float], speed_scale: float = 1.0) -> None:
        """Drive joints to angles with PyBullet motors at the URDF's effort and velocity limits.

        Targets are clipped to the joint limits; the mimic joint RHipYawPitch gets the target of
        the one motor it shares with LHipYawPitch.
        """
        cid, body = self.client_id, self.body_id
        angles = dict(angles)
        for mimic, (motor, multiplier) in nao_urdf.MIMIC_JOINTS.items():
            if motor in angles:
                angles[mimic] = multiplier * angles[motor]
        for name, angle in angles.items():
            lower, upper, effort, velocity = self.motors[name]
            target = min(max(angle, lower), upper)
            self.targets[name] = target
            p.setJointMotorControl2(body, self.joints[name], p.POSITION_CONTROL, targetPosition=target,
                                    force=effort, maxVelocity=velocity * speed_scale,
                                    positionGain=self._gains.get(name, self.parameters.position_gain),
                                    velocityGain=1.0, physicsClientId=cid)

    def step(self, seconds: float, until=None, every: int = 4) -> bool:
        """Advance the simulation ``seconds``; stop early when ``until()`` is true (checked every few steps).

        Returns True when ``until`` stopped it.
        """
        n = max(1, int(round(seconds / self.time_step)))
        for i in range(n):
            p.stepSimulation(physicsClientId=self.client_id)
            self.steps += 1
            if until is not None and (i + 1) % every == 0 and until():
                return True
        return False

    # ------------------------------------------------------------------------------- episode
    def stand(self, stance_sole_xy) -> None:
        """Start an episode: teleport into the stance (free foot at ``start_foot_shift``) and let it settle."""
        self.foot_shift_target = self.parameters.start_foot_shift
        self.left_workspace = False
        angles = self.stance_joint_angles()
        self._reset_pose(angles, stance_sole_xy)
        self.command(angles)
        self.step(self.parameters.settle_time)

    def shift_foot(self, direction: int) -> None:
        """MOVE-OUT (+1) or MOVE-IN (-1): move the free foot 4 mm sideways and wait until the robot is still.

        The engine only moves the foot's target; the robot stands or falls by itself.  A MOVE whose
        target lies outside :meth:`foot_shift_limits` is not carried out: it is a fall (section V,
        "shifting its leg too far in either direction"), as the real robot's driver reports it.
        """
        prm = self.parameters
        target = self.foot_shift_target + direction * FOOT_SHIFT_STEP_MM / 1000.0
        inner, outer = self.foot_shift_limits()
        if not inner - 1e-9 <= target <= outer + 1e-9:
            self.left_workspace = True
            return
        self.foot_shift_target = target
        self.command(self.stance_joint_angles())
        self.step(prm.move_time, until=self.has_fallen)
        elapsed = prm.move_time
        while elapsed < prm.move_max_time and not self.has_fallen() and not self._still():
            self.step(0.05, until=self.has_fallen)
            elapsed += 0.05

    def foot_shift_limits(self) -> tuple[float, float]:
        """The foot's workspace: the closest and farthest free-foot targets from the stance hip (m).

        Both lie on the 4 mm grid of targets reachable from ``start_foot_shift``:

        * inward, the last target whose sole stays clear of the stance foot (inner edges apart:
          ankles more than ``2 * FOOT_INNER_Y`` apart sideways);
        * outward, the last target at which the free ankle roll, inside its joint limit, keeps
          the sole level (the stance's inverse kinematics).
        """
        if self._limits is None:
            step = FOOT_SHIFT_STEP_MM / 1000.0
            start = self.parameters.start_foot_shift
            touching = float(self.stance_ankle_xy[1]) + 2 * FOOT_INNER_Y
            moves_in = max(0, math.ceil((start - touching) / step - 1e-9) - 1)
            lower = self.motors["LAnkleRoll"][0]
            moves_out = 0
            while moves_out < 200 and self.stance_joint_angles(start + (moves_out + 1) * step)["LAnkleRoll"] >= lower:
                moves_out += 1
            self._limits = (start - moves_in * step, start + moves_out * step)
        return self._limits

    def _still(self) -> bool:
        _, angular = p.getBaseVelocity(self.body_id, physicsClientId=self.client_id)
        return float(np.linalg.norm(angular)) < self.parameters.still_angular_speed

    def swing_poses(self, lateral: float = 0.0, hip_yaw: float = 0.0
                    ) -> tuple[dict[str, float], dict[str, float], dict[str, float]]:
        """The kick's (backswing, contact, strike-target) joint angles (see ``KickParameters``).

        ``lateral`` (m) moves the swing's foot sideways (out for positive) from the foot's target;
        ``hip_yaw`` (rad) is the HipYawPitch motor's angle during the swing (0 in the stance).
        """
        prm = self.parameters
        contact = self.stance_joint_angles(self.foot_shift_target + lateral,
                                           free_ankle_offset=(prm.contact_forward, prm.contact_lift))
        contact["LHipYawPitch"] = contact["RHipYawPitch"] = float(hip_yaw)
        backswing, strike = dict(contact), dict(contact)
        for joint, sign in (("LHipPitch", 1.0), ("LKneePitch", 1.0), ("LAnklePitch", -prm.ankle_share)):
            backswing[joint] = contact[joint] + sign * prm.swing_amplitude
            strike[joint] = contact[joint] - sign * prm.overshoot
        return backswing, contact, strike

    def kick(self, rng: np.random.Generator | None = None, decided=None, on_step=None, every: int = 4,
             variation: KickVariation | None = None) -> bool:
        """Swing the free leg through the ball: backswing, strike, recover.

        Parameters
        ----------
        rng : numpy.random.Generator, optional
            Draws the kick's variation (strike speed, the backswing's duration, where the
            foot swings sideways and the hip's yaw: ``swing_speed_spread``,
            ``strike_timing_spread``, ``swing_lateral_spread``, ``swing_yaw_spread``).
        decided : callable(kick_over: bool) -> bool, optional
            Asked every few steps; the kick stops as soon as it returns True (the referee has
            decided).  During the recovery it is asked with ``kick_over=True``.
        on_step : callable, optional
            Called every few steps (e.g. to record the ball's path).
        every : int
            How many simulation steps between calls of ``on_step`` and ``decided``.
        variation : KickVariation, optional
            The kick's variation given directly (for the identification's measurements); by
            default drawn from ``rng`` (none without one).

        Returns
        -------
        bool
            True if ``decided`` (or a fall) ended the kick early, False if the swing ran to its end.
        """
        prm = self.parameters
        if variation is None:
            variation = KickVariation.draw(rng, prm) if rng is not None else KickVariation()
        speed, lateral, hip_yaw = variation.speed, variation.lateral, variation.hip_yaw
        backswing_time = prm.backswing_time + variation.backswing_offset

        def check(kick_over=False):
            if on_step is not None:
                on_step()
            return self.has_fallen() or (decided is not None and decided(kick_over))

        backswing, _, strike = self.swing_poses(lateral, hip_yaw)
        phases = ((backswing, backswing_time, prm.backswing_speed, False),  # 1. backswing, slowly
                  (strike, prm.strike_time, speed, False),  # 2. strike through the ball
                  (self.stance_joint_angles(), prm.recover_time, 0.5, True))  # 3. recover: the swing is over
        for angles, duration, speed_scale, kick_over in phases:
            self.command(angles, speed_scale=speed_scale)
            if self.step(duration, until=lambda: check(kick_over), every=every):
                return True
        return False

    # ------------------------------------------------------------------------------- sensing
    def torso_tilt(self) -> float:
        """Angle between the torso's z axis and the vertical, radians."""
        _, orientation = p.getBasePositionAndOrientation(self.body_id, physicsClientId=self.client_id)
        z_axis_z = p.getMatrixFromQuaternion(orientation)[8]
        return math.acos(max(-1.0, min(1.0, z_axis_z)))

    def torso_height(self) -> float:
        """Height of the torso's origin above the carpet, metres."""
        return float(self.link_position(nao_urdf.TORSO_LINK)[2])

    def has_fallen(self) -> bool:
        """Fallen: the torso tilted beyond ``FALL_TILT_RAD`` or lower than ``FALL_TORSO_HEIGHT_M``, or a MOVE left the workspace."""
        return (self.left_workspace or self.torso_tilt() > FALL_TILT_RAD
                or self.torso_height() < FALL_TORSO_HEIGHT_M)

    def commanded_foot_shift_mm(self) -> float:
        """The free foot's commanded distance from the stance hip, mm: the start plus 4 mm per MOVE-OUT, minus per MOVE-IN."""
        return 1000.0 * self.foot_shift_target

    def measured_foot_shift_mm(self) -> float:
        """Measured lateral distance (mm) of the free foot's centre from the stance hip joint.

        Taken along the left-right axis of the stance sole (``RSole_frame``), which lies flat on
        the carpet: from the simulated positions of ``LSole_frame`` (the middle of the left foot)
        and the ``RHipRoll`` joint.  Measuring in the sole's frame rather than the world's keeps
        the torso's small sway on its one foot out of the number (a 0.01 rad roll would otherwise
        move it by 2 mm, half a bin).
        """
        state = p.getLinkState(self.body_id, self.links[nao_urdf.RIGHT_SOLE_LINK], computeForwardKinematics=True,
                               physicsClientId=self.client_id)
        lateral = np.asarray(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)[:, 1]
        offset = self.link_position(nao_urdf.LEFT_SOLE_LINK) - self.joint_position("RHipRoll")
        return float(1000.0 * offset @ lateral)
