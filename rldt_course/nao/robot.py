"""The PyBullet Nao at the penalty mark: ``PyBulletNao`` implements ``NaoRobot`` (section V) in simulation.

One object owns one PyBullet client in DIRECT mode (no display) with the whole section V scene
(``rldt_course.nao.scene``: field, goal, crouched keeper, orange ball, referee), the kicking Nao
(``robots/nao_urdf/nao.urdf``, free base) and its kick engine (``rldt_course.nao.kick_engine``).
Its head camera is rendered off-screen (``rldt_course.nao.camera``); what the agent sees of the
ball comes from those pixels, never from the simulator's ball position.

Determinism.  ``reset(ball_offset_mm, rng)`` removes the robot and the ball and creates them
again in the standing scene (the field, the goal and the statue keeper never move), so no contact
cache or solver warm start survives from the episode before.  Measured here: episodes after any
history are bit-identical to the same seed's episode in a new simulator, while
``saveState``/``restoreState`` after another episode was not (NAO_FACTS.md warns of that too);
rebuilding everything with ``resetSimulation`` is also bit-identical but three times slower.  The
balance of the stance is solved once, at construction, and reused.  The only randomness is the ``rng`` handed
to ``reset`` (ball placement jitter, kick variation), so the same generator state gives a
bit-identical episode.
"""

from __future__ import annotations

import os

import numpy as np
import pybullet as p

from rldt_course.nao import camera
from rldt_course.nao import scene as penalty_scene
from rldt_course.nao import urdf as nao_urdf
from rldt_course.nao.interface import FALL, KickResult, ROBOT_BEHIND_MARK_M
from rldt_course.nao.kick_engine import SOLE_OUTBOARD_Y, KickEngine, KickParameters

TIME_STEP = 1.0 / 240.0  # PyBullet's default step: the one-legged stance is stable with it
SOLVER_ITERATIONS = 30  # enough for a stable stance and a clean foot-ball contact (bench_nao.py)
MAX_ROLL_TIME = 8.0  # seconds a kicked ball may roll before the kick counts as decided (a miss)

# Lateral placement (robots/nao_urdf/README.md, "Where the robot stands"): the feet's centre, 15 cm
# behind the mark as in section V, this far left of the mark's line (the paper: on it).  Identified
# from the paper's measurements of its kick (`python -m rldt_course calibrate --identify`,
# rldt_course/identification.py), inside the few centimetres a 2009 Nao's walk to the ball misses by.
FEET_CENTRE_Y_M = 0.008
# Where a person (or the robot's walk) puts the ball relative to the robot: standard deviation per
# axis, mm (normal, truncated at 3 standard deviations by the scene).  A ball is placed on a
# painted mark by hand and rolls a little as it settles on the carpet's pile: a few millimetres.
BALL_PLACEMENT_JITTER_MM = 3.0


class PyBulletNao:
    """The section V robot in PyBullet: stand on the right leg, shift the left foot, kick, look.

    Parameters
    ----------
    camera_width, camera_height : int
        Size of the head camera image (the Nao's 4:3; 160x120 as in Webots' Nao).
    urdf_path : path, optional
        The Nao URDF (default ``robots/nao_urdf/nao.urdf``, see ``rldt_course.nao.urdf``).
    keeper : bool
        Put the crouched keeper in the goal (the paper does).
    kick_parameters : KickParameters, optional
        Settings of the kick engine.
    time_step : float
        Simulation step, seconds.
    solver_iterations : int
        PyBullet constraint-solver iterations per step.
    camera_link : str
        ``"CameraBottom_frame"`` (looks down at the ball, the default) or ``"CameraTop_frame"``.
    feet_centre_xy : (float, float), optional
        Where the midpoint of the two ankles stands at the start of an episode, metres.  Default:
        15 cm behind the penalty mark (section V), ``FEET_CENTRE_Y_M`` left of the mark's line
        (see that constant).  ``(-0.15, 0.0)`` is the paper's placement.
    ball_jitter_std_mm : float
        Standard deviation of the ball's placement per axis, mm (``BALL_PLACEMENT_JITTER_MM``),
        drawn from the episode's generator.

    Raises
    ------
    FileNotFoundError, ValueError
        If the URDF is missing or is not a usable Nao model.
    """

    def __init__(self, camera_width: int = camera.DEFAULT_WIDTH, camera_height: int = camera.DEFAULT_HEIGHT,
                 urdf_path: str | os.PathLike | None = None, *, keeper: bool = True,
                 kick_parameters: KickParameters | None = None, time_step: float = TIME_STEP,
                 solver_iterations: int = SOLVER_ITERATIONS, camera_link: str = nao_urdf.CAMERA_BOTTOM_LINK,
                 feet_centre_xy: tuple[float, float] | None = None,
                 ball_jitter_std_mm: float = BALL_PLACEMENT_JITTER_MM):
        camera._check_size(camera_width, camera_height)
        if camera_link not in (nao_urdf.CAMERA_BOTTOM_LINK, nao_urdf.CAMERA_TOP_LINK):
            raise ValueError(f"camera_link {camera_link!r} must be {nao_urdf.CAMERA_BOTTOM_LINK!r} or "
                             f"{nao_urdf.CAMERA_TOP_LINK!r}")
        if not (isinstance(time_step, float) and 0 < time_step <= 0.01):
            raise ValueError(f"time_step {time_step!r} must be a float in (0, 0.01] seconds")
        if isinstance(solver_iterations, bool) or not isinstance(solver_iterations, int) or solver_iterations < 1:
            raise ValueError(f"solver_iterations {solver_iterations!r} must be a positive integer")
        if feet_centre_xy is not None:
            feet_centre_xy = tuple(float(v) for v in feet_centre_xy)
            if len(feet_centre_xy) != 2 or not all(abs(v) < 1.0 for v in feet_centre_xy):
                raise ValueError(f"feet_centre_xy {feet_centre_xy!r} must be (x, y) within 1 m of the penalty mark")
        if (isinstance(ball_jitter_std_mm, bool) or not isinstance(ball_jitter_std_mm, (int, float))
                or not 0.0 <= ball_jitter_std_mm <= 20.0):
            raise ValueError(f"ball_jitter_std_mm {ball_jitter_std_mm!r} must be a number of mm in [0, 20]")
        self.ball_jitter_std_mm = float(ball_jitter_std_mm)
        self.urdf_path = nao_urdf.validate_urdf(urdf_path)
        self.camera_width = int(camera_width)
        self.camera_height = int(camera_height)
        self.camera_link = camera_link
        self.keeper = bool(keeper)
        self.kick_parameters = kick_parameters if kick_parameters is not None else KickParameters()
        self.time_step = float(time_step)
        self.solver_iterations = int(solver_iterations)
        self.client_id = p.connect(p.DIRECT)
        self._stance_ankle_xy = None  # the balance solution, found once
        self._rng = None
        self._ball_path: list[np.ndarray] = []
        self._build()
        self._stance_ankle_xy = self.engine.solve_balance()
        if feet_centre_xy is None:
            feet_centre_xy = (-ROBOT_BEHIND_MARK_M, FEET_CENTRE_Y_M)
        self.feet_centre_xy = feet_centre_xy
        self._ready = False
        self._started = False

    # ---------------------------------------------------------------------------------- building
    def _build(self) -> None:
        """Everything from nothing: physics settings, the scene, the kicking robot and its engine."""
        cid = self.client_id
        p.resetSimulation(physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=self.time_step, numSolverIterations=self.solver_iterations,
                                    deterministicOverlappingPairs=1, physicsClientId=cid)
        self.scene = penalty_scene.build_scene(cid, keeper=self.keeper, keeper_urdf=self.urdf_path)
        self._load_robot()

    def _respawn(self) -> None:
        """A fresh ball and a fresh kicking robot in the standing scene.

        Everything that moves in an episode (the robot and the ball) is removed and created
        again, so no contact cache or solver warm start survives from the episode before; the
        field, goal and statue keeper never move.  Measured (tests/test_nao_robot.py): episodes
        after any history are bit-identical to the same seed's episode in a new simulator, and a
        reset costs a third of rebuilding the whole scene.
        """
        cid = self.client_id
        p.removeBody(self.body_id, physicsClientId=cid)
        p.removeBody(self.scene.ball_id, physicsClientId=cid)
        self.scene.ball_id = penalty_scene.create_ball(cid)
        self._load_robot()

    def _load_robot(self) -> None:
        cid = self.client_id
        # Self-collision between the legs (the free foot can run into the stance foot), not between
        # a link and its own ancestors; visual shapes are cached after the first load (halves the
        # load time, no effect on the physics).  Cylinders collide as smooth implicit cylinders:
        # by default PyBullet facets them into 32-sided prisms, and the toe's facets made the
        # ball's heading step from one leg position to the next.
        flags = (p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS
                 | p.URDF_ENABLE_CACHED_GRAPHICS_SHAPES | p.URDF_USE_IMPLICIT_CYLINDER)
        self.body_id = p.loadURDF(str(self.urdf_path), (-ROBOT_BEHIND_MARK_M, 0.0, 1.0), flags=flags,
                                  physicsClientId=cid)
        if self.body_id < 0:
            raise ValueError(f"PyBullet could not load the Nao URDF {self.urdf_path}: check the file")
        self.engine = KickEngine(cid, self.body_id, self.kick_parameters, time_step=self.time_step)
        if self._stance_ankle_xy is not None:
            self.engine.stance_ankle_xy = self._stance_ankle_xy.copy()
        self.camera_link_index = self.engine.links[self.camera_link]

    def _ankles_gap(self) -> float:
        """Lateral distance between the ankles at the start of an episode, metres."""
        # The free ankle stands start_foot_shift to the left of the stance hip, the stance ankle
        # stance_ankle_xy[1] to its left.
        return self.kick_parameters.start_foot_shift - float(self._stance_ankle_xy[1])

    def _stance_sole_xy(self) -> tuple[float, float]:
        """Where the stance sole goes so that the centre of both feet is at ``feet_centre_xy``.

        The feet's centre is the midpoint of the ankles (and of the soles' middles, each the same
        distance outboard of its ankle); the right sole's middle lies outboard (-y) of its ankle.
        """
        return (self.feet_centre_xy[0],
                self.feet_centre_xy[1] - self._ankles_gap() / 2.0 - SOLE_OUTBOARD_Y)

    # ---------------------------------------------------------------------------------- NaoRobot
    def reset(self, ball_offset_mm: float, rng: np.random.Generator) -> None:
        """A new robot and ball in the scene, the ball placed (offset plus jitter from ``rng``), standing on the right leg.

        Raises
        ------
        ValueError
            ``ball_offset_mm`` is not a finite number of millimetres on the field.
        TypeError
            ``rng`` is not a ``numpy.random.Generator``.
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator (e.g. the env's np_random), got {type(rng).__name__}")
        self._check_open()
        self._respawn()
        self.scene.place_ball(ball_offset_mm, rng, jitter_std_mm=self.ball_jitter_std_mm)
        self._rng = rng
        self._ball_path = []
        self.engine.stand(self._stance_sole_xy())
        self._ready = True
        self._started = True

    def shift_foot(self, direction: int) -> None:
        """MOVE-OUT (``+1``) or MOVE-IN (``-1``): the free foot's target moves 4 mm; the physics does the rest."""
        if isinstance(direction, bool) or direction not in (1, -1):
            raise ValueError(f"direction {direction!r} must be +1 (MOVE-OUT) or -1 (MOVE-IN)")
        self._check_ready()
        self.engine.shift_foot(int(direction))

    def foot_shift_mm(self) -> float:
        """The free foot's commanded distance from the stance hip, mm (the state's leg feature).

        What the robot knows: the start plus 4 mm per MOVE-OUT, minus 4 mm per MOVE-IN, within the
        foot's workspace.  The measured position lags it while the foot moves and would alias
        positions (``measured_foot_shift_mm``); the commanded one is the same in this robot, the
        hardware driver, the kick table and its calibration.
        """
        self._check_started()
        return self.engine.commanded_foot_shift_mm()

    def measured_foot_shift_mm(self) -> float:
        """The free foot's centre from the stance hip, mm, measured in the simulation (for pictures and checks)."""
        self._check_started()
        return self.engine.measured_foot_shift_mm()

    @property
    def foot_shift_range_mm(self) -> tuple[float, float]:
        """The foot's workspace, mm from the stance hip: a MOVE beyond either end is a fall."""
        inner, outer = self.engine.foot_shift_limits()
        return (1000.0 * inner, 1000.0 * outer)

    def has_fallen(self) -> bool:
        """True when the torso is tilted past the fall angle or too low, or a MOVE left the foot's workspace (``kick_engine.has_fallen``)."""
        self._check_started()
        return self.engine.has_fallen()

    def kick(self, variation=None) -> KickResult:
        """Swing the free leg; simulate until the referee decides (or the robot falls) and report it.

        The ball's path is recorded every few steps.  The episode's kick is its last action:
        afterwards only ``reset`` starts a new one.  ``variation`` (a ``KickVariation``) fixes
        the kick's noise instead of drawing it from the episode's generator (for measurements).
        """
        self._check_ready()
        self._ready = False  # one kick per episode
        scene, engine = self.scene, self.engine
        path = self._ball_path = [scene.ball_position()]
        decision = []

        def record():
            path.append(scene.ball_position())

        def decided(kick_over: bool) -> bool:
            outcome = scene.outcome(kick_over=kick_over)
            if outcome is not None:
                decision.append(outcome)
            return outcome is not None

        if not engine.has_fallen():
            engine.kick(self._rng, decided=decided, on_step=record, variation=variation)
            rolled = 0.0
            while not decision and not engine.has_fallen() and rolled < MAX_ROLL_TIME:
                engine.step(0.05, until=lambda: (record(), decided(True))[1] or engine.has_fallen())
                rolled += 0.05
        # The loops stop at the first of "decided" and "fallen", so without a decision a fallen robot fell first.
        if decision:
            outcome = decision[0]
        else:
            outcome = FALL if engine.has_fallen() else penalty_scene.MISS
        return KickResult(outcome, np.asarray(path))

    def camera_image(self) -> np.ndarray:
        """The head camera's image now, (camera_height, camera_width, 3) uint8 RGB (TinyRenderer)."""
        self._check_open()
        return camera.head_camera_image(self.client_id, self.body_id, self.camera_link_index,
                                        self.camera_width, self.camera_height)

    def render_third_person(self, width: int = 320, height: int = 240) -> np.ndarray:
        """A spectator's view of the penalty kick (behind the kicker's left shoulder), (H, W, 3) uint8."""
        self._check_open()
        return camera.third_person_image(self.client_id, width, height)

    # The env's render_mode="rgb_array" looks for this name.
    third_person_image = render_third_person

    def ball_position(self) -> np.ndarray:
        """The ball's world position (3,), metres: for pictures and tests, never for the agent's state."""
        self._check_open()
        return self.scene.ball_position()

    def close(self) -> None:
        """Disconnect the PyBullet client (safe to call twice)."""
        if self.client_id is not None:
            try:
                p.disconnect(physicsClientId=self.client_id)
            except p.error:
                pass
            self.client_id = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    # ---------------------------------------------------------------------------------- checks
    def _check_open(self) -> None:
        if self.client_id is None:
            raise RuntimeError("this PyBulletNao is closed: create a new one")

    def _check_started(self) -> None:
        self._check_open()
        if not self._started:
            raise RuntimeError("no episode yet: call reset(ball_offset_mm, rng) first")

    def _check_ready(self) -> None:
        self._check_open()
        if not self._ready:
            raise RuntimeError("no episode in progress: call reset(ball_offset_mm, rng) first "
                               "(an episode ends with its kick)")
