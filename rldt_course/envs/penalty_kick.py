"""The penalty kick of section V as a Gymnasium environment, seen through the robot's head camera.

The MDP (section V):

* **State** ``<ball x in the camera image, foot shift>`` as ``MultiDiscrete([n_ball_bins + 1, n_leg_bins])``.
  The ball's image column comes from rendering the robot's bottom camera and finding the orange
  ball in the pixels (``rldt_course.nao.vision``), "discretized into bins of two pixels each"; the
  extra last value means "no ball in view" (a defined state, not an error).  The foot shift is
  "the distance the free foot was shifted out from the robot's hip": the commanded distance of
  the free foot from the stance hip, in 4 mm bins over ``FOOT_SHIFT_RANGE_MM``, the foot's
  workspace (a MOVE past either end is a fall).
* **Actions** ``Discrete(3)``: 0 MOVE-OUT and 1 MOVE-IN shift the free left foot 4 mm out from / in
  toward the hip; 2 KICK swings the leg.
* **Rewards** exactly as the paper: -1 for each MOVE, -20 if the robot falls (the episode ends;
  a fall replaces the step's -1), +20 for a goal, -2 for a kick that does not score (both end the
  episode).  A fall during a kick is a fall (-20).
* **Terminal observation.**  After a KICK the observation is the state the kick was taken from
  (the robot reports the outcome, nothing the agent steers has changed); after a MOVE that ends in
  a fall the leg feature is read once more.  The camera is not rendered for terminal steps (the
  ball is gone), which the table env (``kick_table``) reproduces exactly.

The robot is any object implementing ``rldt_course.nao.interface.NaoRobot``: by default the
PyBullet Nao (``rldt_course.nao.robot.PyBulletNao``), created on the first ``reset``; a hardware
driver or a test double can be passed instead.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rldt_course.nao.interface import FALL, FOOT_SHIFT_STEP_MM, GOAL, KICK_OUTCOMES, MISS, NaoRobot
from rldt_course.nao.vision import find_ball
from rldt_course.spaces import check_action

MOVE_OUT, MOVE_IN, KICK = 0, 1, 2
ACTION_NAMES = ("MOVE-OUT", "MOVE-IN", "KICK")

# Section V rewards.
MOVE_REWARD = -1.0
FALL_REWARD = -20.0
GOAL_REWARD = 20.0
MISS_REWARD = -2.0

BALL_BIN_PIXELS = 2  # "the ball's image coordinate was discretized into bins of two pixels each"
# The foot-shift feature: the free foot's commanded distance from the stance hip, mm, in 4 mm bins
# centred on the positions the robot can take.  The commanded shift is what the robot knows (the
# start plus 4 mm per MOVE-OUT, minus per MOVE-IN), so the feature is Markov and the same in the
# physics env, the hardware driver, the kick table and its calibration; the measured foot lags
# and was pushed back by the stance foot, which aliased positions.  The range is the foot's
# workspace (``PyBulletNao.foot_shift_range_mm``, ``KickEngine.foot_shift_limits``): the free foot
# starts 146 mm from the stance hip (the paper's 96 mm from the middle of the hips: 112 mm after
# four MOVE-OUTs); one MOVE-IN brings its sole next to the stance foot's, eight MOVE-OUTs bring its
# ankle roll to its joint limit.  A MOVE past either end is a fall (section V: "shifting its leg
# too far in either direction"), in every env alike (tests/test_penalty_kick_env.py checks the
# physics robot's workspace against this range).
FOOT_SHIFT_RANGE_MM = (142.0, 178.0)

# Ball offsets (mm left of the penalty mark) a kick can score from, measured in this package's
# physics with `python -m rldt_course calibrate` (an offset counts if some leg position scores at
# least SCOREABLE_RATE of its kicks; rldt_course/data/kick_table.json, 0-140 mm every 10 mm, 8 kicks
# per cell, the ball placed by hand).  Measured: every offset from 0 to 140 mm.  The paper's Webots
# ranges were 0-34 mm and 74-130 mm, with an unscoreable band between.  This robot has the band's
# shape but not its emptiness: at 60-80 mm the ball lies in front of the toe's straight front from
# every position of the workspace and goes straight on, and the best position scores only 25-38 %
# (balls glancing past the keeper's edge), against 62-100 % at 10-50 and 90-140 mm.
# `ball_offset_mm=None` draws offsets uniformly from these ranges.
SCOREABLE_RATE = 0.25
SCOREABLE_BALL_OFFSETS_MM = ((0.0, 140.0),)
MAX_BALL_OFFSET_MM = 2000.0  # the field is 4 m wide: anything farther is off it

DEFAULT_MAX_STEPS = 100  # not in the paper: a safety net for agents that never kick


def check_ball_offset(ball_offset_mm) -> float | None:
    """The offset as a float (or None for a random one); a ValueError/TypeError if it is off the field."""
    if ball_offset_mm is None:
        return None
    if isinstance(ball_offset_mm, (bool, np.bool_)) or not isinstance(ball_offset_mm, (int, float, np.integer, np.floating)):
        raise TypeError(f"ball_offset_mm must be a number of millimetres or None, got {ball_offset_mm!r}")
    value = float(ball_offset_mm)
    if not math.isfinite(value) or abs(value) > MAX_BALL_OFFSET_MM:
        raise ValueError(
            f"ball offset {ball_offset_mm!r} mm is off the field: pass a finite offset within "
            f"+-{MAX_BALL_OFFSET_MM:.0f} mm of the penalty mark (or None for a random scoreable one)"
        )
    return value


def draw_ball_offset(rng: np.random.Generator, ranges=SCOREABLE_BALL_OFFSETS_MM) -> float:
    """An offset drawn uniformly from the union of ``ranges`` (mm), as in the paper's second experiment."""
    lengths = [high - low for low, high in ranges]
    u = float(rng.random()) * sum(lengths)
    for (low, high), length in zip(ranges, lengths):
        if u <= length:
            return low + u
        u -= length
    return float(ranges[-1][1])


def foot_shift_bin(foot_shift_mm: float, low: float = FOOT_SHIFT_RANGE_MM[0],
                   n_bins: int | None = None) -> int:
    """The 4 mm bin of a foot shift; bin k is centred on ``low + 4 k`` (so noise of +-2 mm cannot flip it)."""
    if n_bins is None:
        n_bins = n_leg_bins()
    k = int(math.floor((float(foot_shift_mm) - low) / FOOT_SHIFT_STEP_MM + 0.5))
    return min(max(k, 0), n_bins - 1)


def n_leg_bins(shift_range=FOOT_SHIFT_RANGE_MM) -> int:
    return int(round((shift_range[1] - shift_range[0]) / FOOT_SHIFT_STEP_MM)) + 1


def ball_bin(pixel_x: float | None, n_ball_bins: int) -> int:
    """The 2-pixel bin of the ball's image column; ``n_ball_bins`` (the last value) when no ball is seen."""
    if pixel_x is None:
        return n_ball_bins
    k = int(math.floor((float(pixel_x) + 0.5) / BALL_BIN_PIXELS))  # pixel c spans c - 0.5 .. c + 0.5
    return min(max(k, 0), n_ball_bins - 1)


class NaoPenaltyKickEnv(gym.Env):
    """The section V penalty kick: aim the kick past the keeper by shifting the free leg, then kick.

    Parameters
    ----------
    ball_offset_mm : float or None
        How far left of the penalty mark the ball lies (section VI's first experiment: 30 mm).
        ``None`` draws a new offset each episode from ``SCOREABLE_BALL_OFFSETS_MM`` (the second
        experiment).  ``reset(options={"ball_offset_mm": ...})`` overrides it for one episode.
    robot : NaoRobot, optional
        The robot to drive; default: the PyBullet Nao, built on the first ``reset``.
    camera_width, camera_height : int
        Head camera resolution (the ball feature has ``camera_width / 2`` bins).
    max_steps : int
        Episodes are truncated after this many steps (not in the paper).
    render_mode : {None, "rgb_array"}
        ``"rgb_array"``: ``render()`` returns a spectator's view (H, W, 3) uint8.
    ball_jitter_mm : float, optional
        Standard deviation of the default robot's ball placement per axis, mm.  Default: the
        robot's own (``BALL_PLACEMENT_JITTER_MM``, a ball put down by hand).  ``0`` is the
        paper's simulator, where "every episode began with this exact setup" (section VI's
        first experiment).  Only for the default PyBullet robot.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}
    max_reward = GOAL_REWARD  # the largest one-step reward (R-MAX's Rmax)

    def __init__(self, ball_offset_mm: float | None = 30.0, robot: NaoRobot | None = None,
                 camera_width: int = 160, camera_height: int = 120, max_steps: int = DEFAULT_MAX_STEPS,
                 render_mode: str | None = None, ball_jitter_mm: float | None = None):
        self.ball_offset_mm = check_ball_offset(ball_offset_mm)
        if ball_jitter_mm is not None:
            if robot is not None:
                raise ValueError("ball_jitter_mm sets up the default PyBullet robot: give it to your robot instead "
                                 "(e.g. PyBulletNao(ball_jitter_std_mm=...)), or leave robot=None")
            if (isinstance(ball_jitter_mm, bool) or not isinstance(ball_jitter_mm, (int, float, np.floating))
                    or not 0.0 <= float(ball_jitter_mm) <= 20.0):
                raise ValueError(f"ball_jitter_mm={ball_jitter_mm!r} must be a number of mm in [0, 20]")
            ball_jitter_mm = float(ball_jitter_mm)
        self.ball_jitter_mm = ball_jitter_mm
        if robot is not None and not isinstance(robot, NaoRobot):
            raise TypeError(
                f"robot {robot!r} does not implement rldt_course.nao.interface.NaoRobot (reset, shift_foot, "
                "foot_shift_mm, has_fallen, kick, camera_image, close)"
            )
        for name, value in (("camera_width", camera_width), ("camera_height", camera_height)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 8 <= value <= 1280:
                raise ValueError(f"{name}={value!r} must be an integer number of pixels in 8..1280")
        if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
            raise ValueError(f"max_steps={max_steps!r} must be a positive integer")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r} is not supported: use None or 'rgb_array'")
        self.robot = robot
        self._owns_robot = robot is None
        self.camera_width, self.camera_height = int(camera_width), int(camera_height)
        self.max_steps = int(max_steps)
        self.render_mode = render_mode
        self.n_ball_bins = -(-self.camera_width // BALL_BIN_PIXELS)
        self.n_leg_bins = n_leg_bins()
        self.observation_space = spaces.MultiDiscrete([self.n_ball_bins + 1, self.n_leg_bins])
        self.action_space = spaces.Discrete(3)
        self._episode_offset_mm: float | None = None
        self._ball_pixel_x: float | None = None
        self._state = (self.n_ball_bins, 0)
        self._steps = 0
        self._done = True

    # --- robot -----------------------------------------------------------------------------------
    def _make_robot(self) -> NaoRobot:
        from rldt_course.nao.robot import PyBulletNao  # PyBullet only when the simulator is used

        kwargs = {} if self.ball_jitter_mm is None else {"ball_jitter_std_mm": self.ball_jitter_mm}
        return PyBulletNao(camera_width=self.camera_width, camera_height=self.camera_height, **kwargs)

    def _look(self) -> None:
        """Render the head camera and find the ball: the first state feature (never the simulator's ball)."""
        image = self.robot.camera_image()
        detection = find_ball(image)
        self._ball_pixel_x = None if detection is None else detection.x

    def _observe(self, look: bool) -> np.ndarray:
        if look:
            self._look()
        self._state = (ball_bin(self._ball_pixel_x, self.n_ball_bins),
                       foot_shift_bin(self.robot.foot_shift_mm(), n_bins=self.n_leg_bins))
        return np.array(self._state, dtype=np.int64)

    def _info(self, outcome: str | None) -> dict:
        return {
            "outcome": outcome,
            "foot_shift_mm": float(self.robot.foot_shift_mm()),
            "ball_offset_mm": self._episode_offset_mm,
            "ball_pixel_x": self._ball_pixel_x,
        }

    # --- the MDP ---------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"ball_offset_mm"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}: the only option is 'ball_offset_mm'")
        offset = check_ball_offset(options.get("ball_offset_mm", self.ball_offset_mm))
        if offset is None:
            offset = draw_ball_offset(self.np_random)
        if self.robot is None:
            self.robot = self._make_robot()
        self._episode_offset_mm = offset
        self.robot.reset(offset, self.np_random)
        self._steps = 0
        self._done = False
        observation = self._observe(look=True)
        return observation, self._info(None)

    def step(self, action):
        action = check_action(action, 3)
        if self._done:
            raise RuntimeError("the episode is over (terminated or truncated): call reset() before step()")
        self._steps += 1
        outcome = None
        if action == KICK:
            result = self.robot.kick()
            outcome = result.outcome
            if outcome not in KICK_OUTCOMES:
                raise ValueError(f"robot.kick() reported outcome {outcome!r}; a NaoRobot reports one of {KICK_OUTCOMES}")
            reward = {GOAL: GOAL_REWARD, MISS: MISS_REWARD, FALL: FALL_REWARD}[outcome]
            terminated = True
            observation = np.array(self._state, dtype=np.int64)  # the state the kick was taken from
        else:
            self.robot.shift_foot(+1 if action == MOVE_OUT else -1)
            if self.robot.has_fallen():
                outcome, reward, terminated = FALL, FALL_REWARD, True
                observation = self._observe(look=False)
            else:
                reward, terminated = MOVE_REWARD, False
                observation = self._observe(look=True)
        truncated = not terminated and self._steps >= self.max_steps
        self._done = terminated or truncated
        return observation, reward, terminated, truncated, self._info(outcome)

    # --- pictures ----------------------------------------------------------------------------------
    def camera_image(self) -> np.ndarray:
        """What the robot's head camera sees now, (H, W, 3) uint8 (call ``reset`` first)."""
        if self.robot is None:
            raise RuntimeError("no robot yet: call reset() before camera_image()")
        return self.robot.camera_image()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self.robot is None:
            raise RuntimeError("no robot yet: call reset() before render()")
        third_person = getattr(self.robot, "third_person_image", None)
        if callable(third_person):
            return third_person()
        return self.robot.camera_image()  # a robot without a spectator camera (hardware): its own view

    # --- copies (issue 14): a copy would share the PyBullet client and its robot ----------------
    def _refuse_copy(self, *args):
        raise TypeError(
            "NaoPenaltyKickEnv cannot be pickled or copied: it drives a live PyBullet simulation, and a copy "
            "would move the same robot (and closing it would disconnect the original). Make another env "
            "instead, e.g. gymnasium.make('rldt_course/NaoPenaltyKick-v0', ...) with the same arguments and seed"
        )

    __getstate__ = __reduce_ex__ = __copy__ = __deepcopy__ = _refuse_copy

    def close(self):
        if self.robot is not None and self._owns_robot:
            self.robot.close()
            self.robot = None
