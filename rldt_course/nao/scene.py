"""The penalty-kick scene of section V: field patch, goal, crouched keeper, orange ball, and the referee.

World frame (shared by the whole package): the penalty mark is the origin, +x points at the goal,
+y to the kicking robot's left, z up.  The goal line is ``x = 1.8 m`` (the SPL penalty distance the
paper uses), the goal is centred on ``y = 0``.  The kicking robot (loaded by
``rldt_course.nao.robot``) stands at ``(-0.15, 0)`` facing +x; the ball lies at
``(0, ball_offset)`` plus a little seeded jitter.

Everything here is built from primitive shapes with ``createMultiBody``; no model files other than
the project's own Nao URDF (the keeper) are loaded.  The field lines are thin visual-only boxes,
so the camera sees the white penalty mark under the ball exactly as the real robot would.

The referee (:meth:`PenaltyKickScene.outcome`) is called by the physics robot's kick loop every few
simulation steps.  It gives a goal only once the whole ball is over the goal line between the
posts and under the bar, and calls a miss as soon as one is certain (a ball that will stop short
or pass wide), so little simulation time is spent rolling a ball that cannot score (see the
method for the rules).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as p

from rldt_course.nao.interface import GOAL, MISS, PENALTY_MARK_DISTANCE_M, ROBOT_BEHIND_MARK_M

# --- Field and goal (RoboCup SPL 2009 rules, NAO_FACTS.md) ---------------------------------------
GOAL_LINE_X_M = PENALTY_MARK_DISTANCE_M  # the goal line is 1.8 m in front of the penalty mark
GOAL_INNER_WIDTH_M = 1.4  # between the inner faces of the posts
CROSSBAR_HEIGHT_M = 0.8  # ground to the underside of the crossbar
GOALPOST_DIAMETER_M = 0.1
GOAL_DEPTH_M = 0.5  # from the goal line back to the net
FIELD_LINE_WIDTH_M = 0.05
FIELD_LENGTH_M = 6.0  # SPL 2009: 6 m x 4 m, so the halfway line is 3 m behind the goal line
FIELD_WIDTH_M = 4.0
PENALTY_AREA_DEPTH_M = 0.6
PENALTY_AREA_WIDTH_M = 2.2
PENALTY_MARK_SIZE_M = 0.1  # the white cross the ball is placed on

# --- Players -------------------------------------------------------------------------------------
ROBOT_START_XY = (-ROBOT_BEHIND_MARK_M, 0.0)  # centre of the kicker's feet, 15 cm behind the mark
KEEPER_XY = (GOAL_LINE_X_M, 0.0)  # the keeper crouches on the goal line, in the middle of the goal

# --- Ball: an orange street-hockey ball (NAO_FACTS.md) ------------------------------------------
BALL_RADIUS_M = 0.0325
BALL_MASS_KG = 0.055
# A hollow plastic ball: thin-shell moment of inertia 2/3 m r^2 (a solid sphere would be 2/5 m r^2).
BALL_INERTIA_KG_M2 = 2.0 / 3.0 * BALL_MASS_KG * BALL_RADIUS_M**2
BALL_COLOR = (1.0, 0.42, 0.0, 1.0)
# Rolling resistance of a light plastic ball on short-pile carpet.  Bullet's rolling friction is a
# lever arm (metres), combined per contact as ball rolling friction x carpet lateral friction; the
# resisting torque is that times the normal force, so a rolling shell decelerates at
#     a = 0.6 * BALL_ROLLING_FRICTION * CARPET_FRICTION * g / r = 0.41 m/s^2,
# a rolling-resistance coefficient of about 0.04, typical of carpet: a ball rolling at 1.5 m/s goes
# 2.8 m, at 1.2 m/s it just reaches the goal line.  (A kicked ball first slides; friction brings it
# to rolling at 0.6 of its sliding speed.)  BALL_ROLLING_DECELERATION is the value measured in the
# simulator at 1-3 m/s (constant to 0.1 %; slower than 0.6 m/s it is up to 5 % higher;
# tests/test_scene.py checks it).
BALL_ROLLING_FRICTION = 0.0028
CARPET_FRICTION = 0.8
BALL_ROLLING_DECELERATION = 0.406  # m/s^2, measured
BALL_LATERAL_FRICTION = 0.6
BALL_SPINNING_FRICTION = 0.001
BALL_RESTITUTION = 0.6  # a street-hockey ball bounces moderately; Bullet multiplies both bodies' values
# Placement noise of each episode (the robot never lines up exactly the same way), drawn from the
# env's generator: standard deviation per axis, truncated at 3 standard deviations.
BALL_JITTER_STD_MM = 1.5

# --- Referee ------------------------------------------------------------------------------------
# Early misses are called only once the ball has left the kicking foot's reach (or the swing is
# over), only while it rolls freely on the ground, and with safety margins on the deceleration so a
# prediction never disagrees with letting the ball roll (tests/test_scene.py checks this).
EARLY_DECISION_DISTANCE_M = 0.20
DECISION_MARGIN_M = 0.03
DECELERATION_SAFETY = 0.35  # a ball is called short only if it stops short at (1 - this) x BALL_ROLLING_DECELERATION
BALL_AT_REST_SPEED = 0.01  # m/s

CARPET_COLOR = (0.16, 0.52, 0.20, 1.0)
LINE_COLOR = (0.95, 0.95, 0.95, 1.0)
GOAL_COLOR = (1.0, 0.85, 0.1, 1.0)  # SPL 2009 goals were yellow or sky-blue
NET_COLOR = (0.82, 0.82, 0.85, 1.0)

# Crouched keeper: joint angles (rad) of the project's Nao URDF; unlisted joints stay at zero.
# Knees bent, arms spread a little: a goalkeeper's ready stance, about 0.35 m wide.
KEEPER_CROUCH = {
    "LHipPitch": -0.95, "RHipPitch": -0.95,
    "LKneePitch": 2.0, "RKneePitch": 2.0,
    "LAnklePitch": -1.05, "RAnklePitch": -1.05,
    "LHipRoll": 0.12, "RHipRoll": -0.12,
    "LAnkleRoll": -0.12, "RAnkleRoll": 0.12,
    "LShoulderPitch": 1.2, "RShoulderPitch": 1.2,
    "LShoulderRoll": 0.6, "RShoulderRoll": -0.6,
    "LElbowRoll": -0.3, "RElbowRoll": 0.3,
    "HeadPitch": 0.3,
}


@dataclass
class GoalGeometry:
    """Where the goal is, in the world frame (metres)."""

    line_x: float = GOAL_LINE_X_M
    inner_half_width: float = GOAL_INNER_WIDTH_M / 2
    crossbar_height: float = CROSSBAR_HEIGHT_M
    post_radius: float = GOALPOST_DIAMETER_M / 2
    depth: float = GOAL_DEPTH_M

    @property
    def post_centres_y(self) -> tuple[float, float]:
        offset = self.inner_half_width + self.post_radius
        return (-offset, offset)


@dataclass
class PenaltyKickScene:
    """The section V scene in one PyBullet client: body ids, goal geometry and the referee's memory.

    Build it with :func:`build_scene`.  ``place_ball`` starts an episode's ball; ``outcome`` is the
    referee.
    """

    client_id: int
    ground_id: int
    field_id: int
    goal_ids: list[int]
    keeper_ids: list[int]  # the statue keeper's bodies (one per URDF link); empty without a keeper
    ball_id: int
    goal: GoalGeometry = field(default_factory=GoalGeometry)
    # Obstacles a ball rolling on the ground can hit, as inflated (xmin, xmax, ymin, ymax) boxes.
    obstacles_xy: list[tuple[float, float, float, float]] = field(default_factory=list)
    ball_start: tuple[float, float, float] = (0.0, 0.0, BALL_RADIUS_M)
    _decision: str | None = None

    # ----------------------------------------------------------------------------------- ball
    def place_ball(self, ball_offset_mm: float, rng: np.random.Generator,
                   jitter_std_mm: float = BALL_JITTER_STD_MM) -> tuple[float, float]:
        """Put the ball at rest ``ball_offset_mm`` left of the penalty mark, plus seeded jitter.

        Parameters
        ----------
        ball_offset_mm : float
            Lateral offset (mm, + is to the robot's left), as in section VI.
        rng : numpy.random.Generator
            The episode's generator (the env's ``np_random``); the jitter is drawn from it.
        jitter_std_mm : float
            Standard deviation of the placement noise along x and y (truncated at 3 sigma).

        Returns
        -------
        (x, y) : tuple of float
            Where the ball was placed, metres.
        """
        ball_offset_mm = float(ball_offset_mm)
        if not math.isfinite(ball_offset_mm) or abs(ball_offset_mm) > 2000.0:
            raise ValueError(
                f"ball offset {ball_offset_mm} mm is off the field: pass a finite offset within "
                "+-2000 mm of the penalty mark"
            )
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        jitter = np.clip(rng.standard_normal(2), -3.0, 3.0) * (jitter_std_mm / 1000.0)
        x = float(jitter[0])
        y = ball_offset_mm / 1000.0 + float(jitter[1])
        self.ball_start = (x, y, BALL_RADIUS_M)
        p.resetBasePositionAndOrientation(self.ball_id, self.ball_start, (0, 0, 0, 1),
                                          physicsClientId=self.client_id)
        p.resetBaseVelocity(self.ball_id, (0, 0, 0), (0, 0, 0), physicsClientId=self.client_id)
        self._decision = None
        return x, y

    def ball_position(self) -> np.ndarray:
        """The ball centre's world position (3,), metres (for the referee and pictures, never the state)."""
        pos, _ = p.getBasePositionAndOrientation(self.ball_id, physicsClientId=self.client_id)
        return np.asarray(pos)

    # -------------------------------------------------------------------------------- referee
    def outcome(self, client_id: int | None = None, kick_over: bool = False) -> str | None:
        """The referee: ``"goal"``, ``"miss"``, or ``None`` while the kick is still undecided.

        Call it every few simulation steps during a kick; stop simulating as soon as it returns a
        string (the decision is remembered until the next :meth:`place_ball`).

        Rules
        -----
        * Goal: the whole ball crosses the goal line between the posts and under the bar (its
          centre a ball radius past the line, inside the posts, its top below the crossbar).
          A goal is never predicted: the ball is simulated until it is in.
        * Miss: the ball crosses the goal line anywhere else; or, rolling freely on the ground
          (no contact but the carpet, not sliding, not in the air) it moves away from the goal,
          will stop short of the line even with little friction, or will pass wide of the goal
          posts; or it is at rest.
        Early misses (all but the line crossing) wait until the ball is
        ``EARLY_DECISION_DISTANCE_M`` from where it was placed, or until ``kick_over`` is True (the
        swing has finished, so the foot cannot touch the ball again); a ball that was never touched
        is a miss once ``kick_over`` is True.

        Parameters
        ----------
        client_id : int, optional
            The PyBullet client (defaults to the scene's own).
        kick_over : bool
            True once the kicking leg has finished its swing.
        """
        if self._decision is not None:
            return self._decision
        cid = self.client_id if client_id is None else client_id
        position, _ = p.getBasePositionAndOrientation(self.ball_id, physicsClientId=cid)
        velocity, angular = p.getBaseVelocity(self.ball_id, physicsClientId=cid)
        decision = self._judge(cid, position, velocity, angular, kick_over)
        self._decision = decision
        return decision

    def _judge(self, cid, position, velocity, angular, kick_over) -> str | None:
        x, y, z = position
        vx, vy, vz = velocity
        goal = self.goal
        # 1. The whole ball is over the goal line: in the goal, or past the line outside it.
        if x >= goal.line_x + BALL_RADIUS_M:
            scored = abs(y) < goal.inner_half_width and z + BALL_RADIUS_M <= goal.crossbar_height
            return GOAL if scored else MISS
        if x >= goal.line_x and abs(y) >= goal.inner_half_width + 2 * goal.post_radius:
            return MISS  # on the line beside the goal
        moved = math.hypot(x - self.ball_start[0], y - self.ball_start[1])
        if not (kick_over or moved >= EARLY_DECISION_DISTANCE_M):
            return None
        speed = math.hypot(vx, vy)
        if speed < BALL_AT_REST_SPEED and abs(vz) < BALL_AT_REST_SPEED and z < BALL_RADIUS_M + 0.005:
            return MISS  # at rest in front of the line
        # 2. Predictions only for a ball rolling freely on the carpet.
        on_ground = abs(z - BALL_RADIUS_M) < 0.004 and abs(vz) < 0.05
        if not on_ground or self._touching_anything_but_ground(cid):
            return None
        # Rolling without slipping: the contact point is at rest, v = omega x (r z).
        slip = math.hypot(vx - BALL_RADIUS_M * angular[1], vy + BALL_RADIUS_M * angular[0])
        if slip > 0.05 + 0.05 * speed:
            return None
        if vx <= 0.02 * speed or vx <= 0.005:
            return MISS  # rolling away from the goal or along it: nothing on the field sends it back
        # Straight-line path to the goal line.
        ux, uy = vx / speed, vy / speed
        path_to_line = (goal.line_x - x) / ux
        y_at_line = y + uy * path_to_line
        longest = speed**2 / (2 * BALL_ROLLING_DECELERATION * (1 - DECELERATION_SAFETY))
        if longest < path_to_line + BALL_RADIUS_M / ux - DECISION_MARGIN_M:
            return MISS  # stops before the whole ball is over the line
        outer = goal.inner_half_width + 2 * goal.post_radius + BALL_RADIUS_M + DECISION_MARGIN_M
        if abs(y_at_line) > outer and not self._path_hits_obstacle(x, y, ux, uy, path_to_line):
            return MISS  # passes wide of the posts
        return None  # still on its way: a goal is only given once the ball is in

    def _touching_anything_but_ground(self, cid) -> bool:
        for contact in p.getContactPoints(bodyA=self.ball_id, physicsClientId=cid):
            if contact[2] != self.ground_id:
                return True
        return False

    def _path_hits_obstacle(self, x, y, ux, uy, length) -> bool:
        """Does the straight path from (x, y) along (ux, uy) of this length cross an obstacle box?"""
        for xmin, xmax, ymin, ymax in self.obstacles_xy:
            # Slab test of the segment against the axis-aligned box.
            t0, t1 = 0.0, length
            for origin, direction, lo, hi in ((x, ux, xmin, xmax), (y, uy, ymin, ymax)):
                if abs(direction) < 1e-12:
                    if origin < lo or origin > hi:
                        t0, t1 = 1.0, 0.0
                        break
                    continue
                ta, tb = (lo - origin) / direction, (hi - origin) / direction
                if ta > tb:
                    ta, tb = tb, ta
                t0, t1 = max(t0, ta), min(t1, tb)
                if t0 > t1:
                    break
            if t0 <= t1:
                return True
        return False


# ------------------------------------------------------------------------------------ building
def _field_lines() -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
    """White lines as (half extents, centre) boxes lying on the carpet."""
    w = FIELD_LINE_WIDTH_M / 2
    h = 0.0005
    z = h
    half_len = FIELD_LENGTH_M / 2
    half_wid = FIELD_WIDTH_M / 2
    halfway_x = GOAL_LINE_X_M - half_len
    area_x = GOAL_LINE_X_M - PENALTY_AREA_DEPTH_M
    lines = [
        ((w, half_wid + w, h), (GOAL_LINE_X_M, 0.0, z)),  # goal line
        ((w, half_wid + w, h), (halfway_x, 0.0, z)),  # halfway line
        ((half_len / 2 + w, w, h), ((GOAL_LINE_X_M + halfway_x) / 2, half_wid, z)),  # side lines
        ((half_len / 2 + w, w, h), ((GOAL_LINE_X_M + halfway_x) / 2, -half_wid, z)),
        ((w, PENALTY_AREA_WIDTH_M / 2 + w, h), (area_x, 0.0, z)),  # penalty area front
        ((PENALTY_AREA_DEPTH_M / 2, w, h), (area_x + PENALTY_AREA_DEPTH_M / 2, PENALTY_AREA_WIDTH_M / 2, z)),
        ((PENALTY_AREA_DEPTH_M / 2, w, h), (area_x + PENALTY_AREA_DEPTH_M / 2, -PENALTY_AREA_WIDTH_M / 2, z)),
        ((PENALTY_MARK_SIZE_M / 2, w, h), (0.0, 0.0, z)),  # penalty mark: a cross
        ((w, PENALTY_MARK_SIZE_M / 2, h), (0.0, 0.0, z)),
    ]
    # Centre circle (radius 0.6 m) as short chords.
    radius, n = 0.6, 24
    for k in range(n):
        angle = 2 * math.pi * (k + 0.5) / n
        chord = 2 * radius * math.sin(math.pi / n)
        cx, cy = halfway_x + radius * math.cos(angle), radius * math.sin(angle)
        # A box along the tangent: rotated boxes need an orientation, so store it in the centre tuple.
        lines.append(((chord / 2 + 0.005, w, h), (cx, cy, z, angle + math.pi / 2)))
    return lines


def _create_field(cid: int) -> tuple[int, int]:
    """The carpet (an infinite collision plane, a green visual patch) and the white lines."""
    half_len = FIELD_LENGTH_M / 2 + 0.7  # carpet runs 0.7 m beyond the lines
    half_wid = FIELD_WIDTH_M / 2 + 0.7
    centre_x = GOAL_LINE_X_M - FIELD_LENGTH_M / 2
    # The ground collides as an infinite plane and looks like the carpet patch (a body without a
    # visual shape would be drawn from its collision shape: a checkerboard plane).
    plane_collision = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
    carpet = p.createVisualShape(p.GEOM_BOX, halfExtents=(half_len, half_wid, 0.005),
                                 visualFramePosition=(centre_x, 0.0, -0.005), rgbaColor=CARPET_COLOR,
                                 specularColor=(0, 0, 0), physicsClientId=cid)
    ground = p.createMultiBody(0.0, plane_collision, carpet, (0, 0, 0), physicsClientId=cid)
    p.changeDynamics(ground, -1, lateralFriction=CARPET_FRICTION, restitution=0.1, rollingFriction=0.0,
                     spinningFriction=0.0, physicsClientId=cid)

    shapes, positions, orientations, extents, colors = [], [], [], [], []
    for half, centre in _field_lines():
        shapes.append(p.GEOM_BOX)
        extents.append(half)
        positions.append(centre[:3])
        yaw = centre[3] if len(centre) > 3 else 0.0
        orientations.append(p.getQuaternionFromEuler((0, 0, yaw)))
        colors.append(LINE_COLOR)
    # PyBullet 3.2.7 crashes on a visual shape array of more than 16 shapes, or when any per-shape
    # array is left out: build the carpet and lines as several bodies of at most 16 boxes.
    field_ids = []
    for first in range(0, len(shapes), 16):
        chunk = slice(first, first + 16)
        n = len(shapes[chunk])
        visual = p.createVisualShapeArray(
            shapeTypes=shapes[chunk], halfExtents=extents[chunk], visualFramePositions=positions[chunk],
            visualFrameOrientations=orientations[chunk], rgbaColors=colors[chunk],
            radii=[0.0] * n, lengths=[0.0] * n, fileNames=[""] * n, meshScales=[(1.0, 1.0, 1.0)] * n,
            physicsClientId=cid,
        )
        field_ids.append(p.createMultiBody(0.0, -1, visual, (0, 0, 0), physicsClientId=cid))
    field_id = field_ids[0]
    return ground, field_id


def _create_goal(cid: int, goal: GoalGeometry) -> list[int]:
    """Posts, crossbar (collision and visual cylinders) and a net that stops the ball."""
    r = goal.post_radius
    bar_z = goal.crossbar_height + r
    post_height = bar_z + r
    bodies = []
    horizontal = p.getQuaternionFromEuler((math.pi / 2, 0, 0))  # cylinder axis along y
    parts = [(r, post_height, (goal.line_x, y, post_height / 2), (0, 0, 0, 1)) for y in goal.post_centres_y]
    parts.append((r, 2 * (goal.inner_half_width + 2 * r), (goal.line_x, 0.0, bar_z), horizontal))
    for radius, length, position, orientation in parts:
        col = p.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=length, physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_CYLINDER, radius=radius, length=length, rgbaColor=GOAL_COLOR,
                                  physicsClientId=cid)
        body = p.createMultiBody(0.0, col, vis, position, orientation, physicsClientId=cid)
        p.changeDynamics(body, -1, restitution=0.5, lateralFriction=0.5, physicsClientId=cid)
        bodies.append(body)
    # The net: back wall, two side walls and a roof, soft and grippy so a ball in the goal stops.
    t = 0.01
    back_x = goal.line_x + goal.depth
    half_y = goal.inner_half_width + 2 * r
    net = [
        ((t, half_y, bar_z / 2), (back_x, 0.0, bar_z / 2)),
        ((goal.depth / 2, t, bar_z / 2), (goal.line_x + goal.depth / 2, half_y, bar_z / 2)),
        ((goal.depth / 2, t, bar_z / 2), (goal.line_x + goal.depth / 2, -half_y, bar_z / 2)),
        ((goal.depth / 2, half_y, t), (goal.line_x + goal.depth / 2, 0.0, bar_z + r)),
    ]
    for half, position in net:
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=NET_COLOR, physicsClientId=cid)
        body = p.createMultiBody(0.0, col, vis, position, physicsClientId=cid)
        p.changeDynamics(body, -1, restitution=0.0, lateralFriction=1.0, physicsClientId=cid)
        bodies.append(body)
    return bodies


def create_ball(cid: int, position=(0.0, 0.0, BALL_RADIUS_M)) -> int:
    """The orange 65 mm, 55 g ball with deliberately chosen dynamics (see the BALL_* constants)."""
    col = p.createCollisionShape(p.GEOM_SPHERE, radius=BALL_RADIUS_M, physicsClientId=cid)
    vis = p.createVisualShape(p.GEOM_SPHERE, radius=BALL_RADIUS_M, rgbaColor=BALL_COLOR,
                              specularColor=(0.1, 0.1, 0.1), physicsClientId=cid)
    ball = p.createMultiBody(BALL_MASS_KG, col, vis, position, physicsClientId=cid)
    p.changeDynamics(
        ball, -1,
        mass=BALL_MASS_KG,
        localInertiaDiagonal=(BALL_INERTIA_KG_M2,) * 3,
        lateralFriction=BALL_LATERAL_FRICTION,
        rollingFriction=BALL_ROLLING_FRICTION,
        spinningFriction=BALL_SPINNING_FRICTION,
        restitution=BALL_RESTITUTION,
        linearDamping=0.0,  # all slowing down comes from rolling friction, not air drag
        angularDamping=0.0,
        physicsClientId=cid,
    )
    return ball


def default_keeper_urdf() -> Path:
    """The project's Nao URDF (robots/nao_urdf/nao.urdf, or ``$RLDT_NAO_URDF``), via ``rldt_course.nao.urdf``."""
    from rldt_course.nao.urdf import urdf_path

    return urdf_path()


def _urdf_shapes(urdf_file: Path) -> tuple[dict[str, list[dict]], dict[str, tuple[float, ...]]]:
    """Primitive visual and collision shapes of each link of a URDF, in the link's frame."""
    try:
        root = ET.parse(urdf_file).getroot()
    except ET.ParseError as error:
        raise ValueError(f"keeper URDF {urdf_file} is not valid XML ({error}): regenerate or fix it") from error
    colors = {m.get("name"): tuple(float(v) for v in m.find("color").get("rgba").split())
              for m in root.findall("material") if m.find("color") is not None}
    shapes: dict[str, list[dict]] = {}
    for link in root.findall("link"):
        entries = []
        for kind in ("visual", "collision"):
            for element in link.findall(kind):
                geometry = element.find("geometry")
                if geometry is None or len(geometry) == 0:
                    continue
                shape = geometry[0]
                origin = element.find("origin")
                xyz = tuple(float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split())
                rpy = tuple(float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split())
                color = (0.8, 0.8, 0.8, 1.0)
                material = element.find("material")
                if material is not None:
                    rgba = material.find("color")
                    color = tuple(float(v) for v in rgba.get("rgba").split()) if rgba is not None \
                        else colors.get(material.get("name"), color)
                if shape.tag == "box":
                    half = tuple(float(v) / 2 for v in shape.get("size").split())
                    entry = dict(type=p.GEOM_BOX, halfExtents=half, radius=0.0, length=0.0)
                elif shape.tag == "sphere":
                    entry = dict(type=p.GEOM_SPHERE, halfExtents=(0, 0, 0), radius=float(shape.get("radius")), length=0.0)
                elif shape.tag in ("cylinder", "capsule"):
                    entry = dict(type=p.GEOM_CYLINDER if shape.tag == "cylinder" else p.GEOM_CAPSULE,
                                 halfExtents=(0, 0, 0), radius=float(shape.get("radius")),
                                 length=float(shape.get("length")))
                else:
                    raise ValueError(f"keeper URDF {urdf_file}: link {link.get('name')} has a {shape.tag} "
                                     "shape; the statue keeper supports box, sphere, cylinder and capsule")
                entry.update(kind=kind, position=xyz, orientation=p.getQuaternionFromEuler(rpy), color=color)
                entries.append(entry)
        shapes[link.get("name")] = entries
    return shapes, colors


def _create_keeper(cid: int, urdf_file: Path) -> list[int]:
    """A Nao crouched on the goal line, facing the kicker: a statue of the project's URDF.

    The paper's keeper does not move, so instead of simulating a 21-joint robot holding its pose
    (which made every simulation step 30 times slower), the URDF is posed once in the crouch and
    each link's shapes are copied, at that pose, into a static body.  Returns the bodies' ids.
    """
    urdf_file = Path(urdf_file)
    if not urdf_file.is_file():
        raise FileNotFoundError(
            f"keeper URDF {urdf_file} does not exist: pass keeper_urdf= the path of the Nao URDF "
            "(robots/nao_urdf/nao.urdf) or keeper=False"
        )
    shapes, _ = _urdf_shapes(urdf_file)
    facing_kicker = p.getQuaternionFromEuler((0, 0, math.pi))
    model = p.loadURDF(str(urdf_file), (KEEPER_XY[0], KEEPER_XY[1], 1.0), facing_kicker,
                       useFixedBase=True, physicsClientId=cid)
    try:
        joints = {}
        links = {p.getBodyInfo(model, physicsClientId=cid)[0].decode(): -1}
        for j in range(p.getNumJoints(model, physicsClientId=cid)):
            info = p.getJointInfo(model, j, physicsClientId=cid)
            joints[info[1].decode()] = j
            links[info[12].decode()] = j
        for name, angle in KEEPER_CROUCH.items():
            if name in joints:
                p.resetJointState(model, joints[name], angle, physicsClientId=cid)
        # Every link's URDF frame in the world.
        frames = {}
        for name, index in links.items():
            if index == -1:
                com_pos, com_orn = p.getBasePositionAndOrientation(model, physicsClientId=cid)
                inertial_pos, inertial_orn = p.getDynamicsInfo(model, -1, physicsClientId=cid)[3:5]
                frames[name] = p.multiplyTransforms(com_pos, com_orn, *p.invertTransform(inertial_pos, inertial_orn))
            else:
                state = p.getLinkState(model, index, computeForwardKinematics=True, physicsClientId=cid)
                frames[name] = (state[4], state[5])
        lowest = min(p.getAABB(model, index, physicsClientId=cid)[0][2] for index in links.values())
        feet = [(p.getAABB(model, links[n], physicsClientId=cid)) for n in ("LFoot", "RFoot") if n in links]
    finally:
        p.removeBody(model, physicsClientId=cid)
    # Soles on the carpet, feet centred on the goal line.
    dx = KEEPER_XY[0] - float(np.mean([(lo[0] + hi[0]) / 2 for lo, hi in feet])) if feet else 0.0
    shift = (dx, 0.0, 0.0005 - lowest)
    bodies = []
    for name, entries in shapes.items():
        if not entries or name not in frames:
            continue
        position, orientation = frames[name]
        position = tuple(a + b for a, b in zip(position, shift))
        visual = _shape_array(cid, [e for e in entries if e["kind"] == "visual"], visual=True)
        collision = _shape_array(cid, [e for e in entries if e["kind"] == "collision"], visual=False)
        if visual < 0 and collision < 0:
            continue
        body = p.createMultiBody(0.0, collision, visual, position, orientation, physicsClientId=cid)
        p.changeDynamics(body, -1, restitution=0.3, lateralFriction=0.6, physicsClientId=cid)
        bodies.append(body)
    # The articulated model's bounding boxes carry a collision margin; the statue's lowest point
    # is exact: set the soles down on the carpet.
    drop = min(p.getAABB(b, -1, physicsClientId=cid)[0][2] for b in bodies)
    for body in bodies:
        position, orientation = p.getBasePositionAndOrientation(body, physicsClientId=cid)
        p.resetBasePositionAndOrientation(body, (position[0], position[1], position[2] - drop + 0.0002),
                                          orientation, physicsClientId=cid)
    return bodies


def _shape_array(cid: int, entries: list[dict], visual: bool) -> int:
    """One PyBullet visual or collision shape array from parsed URDF shapes (-1 when there are none)."""
    if not entries:
        return -1
    entries = entries[:16]  # PyBullet's limit per array; a Nao link has at most a few shapes
    n = len(entries)
    common = dict(shapeTypes=[e["type"] for e in entries], radii=[e["radius"] for e in entries],
                  halfExtents=[e["halfExtents"] for e in entries], lengths=[e["length"] for e in entries],
                  fileNames=[""] * n, meshScales=[(1.0, 1.0, 1.0)] * n, physicsClientId=cid)
    if visual:
        return p.createVisualShapeArray(
            **common, visualFramePositions=[e["position"] for e in entries],
            visualFrameOrientations=[e["orientation"] for e in entries], rgbaColors=[e["color"] for e in entries],
        )
    return p.createCollisionShapeArray(
        **common, collisionFramePositions=[e["position"] for e in entries],
        collisionFrameOrientations=[e["orientation"] for e in entries],
        planeNormals=[(0.0, 0.0, 1.0)] * n, flags=[0] * n,
    )


def _obstacle_boxes(cid: int, bodies_links: list[tuple[int, int]]) -> list[tuple[float, float, float, float]]:
    """Ground-plane boxes of the parts a rolling ball can touch, inflated by the ball radius and a margin."""
    grow = BALL_RADIUS_M + DECISION_MARGIN_M
    boxes = []
    for body, link in bodies_links:
        lo, hi = p.getAABB(body, link, physicsClientId=cid)
        if lo[2] > 2 * BALL_RADIUS_M + DECISION_MARGIN_M:
            continue  # too high for a ball rolling on the carpet
        if hi[0] - lo[0] <= 0 and hi[1] - lo[1] <= 0:
            continue
        boxes.append((lo[0] - grow, hi[0] + grow, lo[1] - grow, hi[1] + grow))
    return boxes


def build_scene(client_id: int, *, keeper: bool = True, keeper_urdf: str | Path | None = None,
                gravity: float = -9.81) -> PenaltyKickScene:
    """Build the section V penalty-kick scene (all but the kicking robot) in a PyBullet client.

    Parameters
    ----------
    client_id : int
        A connected PyBullet client (``p.connect(p.DIRECT)``), usually right after
        ``resetSimulation``.
    keeper : bool
        Put the crouched keeper on the goal line (the paper does).
    keeper_urdf : path, optional
        The Nao URDF for the keeper; defaults to the project's robots/nao_urdf/ model.
    gravity : float
        Gravity along z, m/s^2.

    Returns
    -------
    PenaltyKickScene
        Body ids, goal geometry and the referee; the ball lies on the penalty mark.
    """
    if not isinstance(client_id, int) or not p.isConnected(physicsClientId=client_id):
        raise ValueError(f"PyBullet client {client_id!r} is not connected: pass the id p.connect() returned")
    p.setGravity(0, 0, gravity, physicsClientId=client_id)
    ground, field_id = _create_field(client_id)
    goal = GoalGeometry()
    goal_ids = _create_goal(client_id, goal)
    keeper_ids: list[int] = []
    if keeper:
        keeper_ids = _create_keeper(client_id, Path(keeper_urdf) if keeper_urdf else default_keeper_urdf())
    links = [(body, -1) for body in goal_ids[:2] + keeper_ids]  # the posts and the keeper
    ball = create_ball(client_id)
    scene = PenaltyKickScene(
        client_id=client_id, ground_id=ground, field_id=field_id, goal_ids=goal_ids,
        keeper_ids=keeper_ids, ball_id=ball, goal=goal,
        obstacles_xy=_obstacle_boxes(client_id, links),
    )
    return scene
