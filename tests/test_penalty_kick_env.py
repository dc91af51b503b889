"""NaoPenaltyKickEnv: the section V MDP (spaces, rewards, terminations, errors) on a scripted robot and on PyBullet."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rldt_course  # noqa: F401  (registers the environments)
from rldt_course.envs.penalty_kick import (
    FOOT_SHIFT_RANGE_MM, KICK, MOVE_IN, MOVE_OUT, SCOREABLE_BALL_OFFSETS_MM, NaoPenaltyKickEnv, ball_bin,
    draw_ball_offset, foot_shift_bin, n_leg_bins,
)
from rldt_course.nao.interface import FALL, GOAL, MISS, KickResult, NaoRobot
from rldt_course.nao.vision import find_ball


class FakeNao:
    """A scripted NaoRobot for tests: no physics, the geometry of the task in a few lines.

    The free foot starts 146 mm from the stance hip (as the PyBullet Nao's) and moves 4 mm per
    MOVE; the robot falls outside (fall_in_mm, fall_out_mm), so by default it stands at 142..170
    mm and falls arriving at 174 mm (inside the leg feature's 142..178 mm) or 138 mm (past its
    end).  The camera shows an orange disc whose column moves 0.5 px per mm of ball offset (out
    of view past about 160 mm).  A kick scores when the foot shift, plus Gaussian noise of
    ``kick_noise_mm``, is within 4 mm of ``132 + offset`` (four MOVE-OUTs for the paper's 30 mm ball).
    """

    def __init__(self, width=160, height=120, fall_in_mm=138.0, fall_out_mm=174.0, kick_noise_mm=0.0):
        self.width, self.height = width, height
        self.fall_in_mm, self.fall_out_mm = fall_in_mm, fall_out_mm
        self.kick_noise_mm = kick_noise_mm
        self.shift, self.offset, self.jitter, self.fallen = 146.0, 0.0, 0.0, False
        self.rng = None
        self.closed = False

    def reset(self, ball_offset_mm, rng):
        self.rng = rng
        self.offset = float(ball_offset_mm)
        self.jitter = float(rng.normal(0.0, 0.5))
        self.shift, self.fallen = 146.0, False

    def shift_foot(self, direction):
        self.shift += 4.0 * direction
        self.fallen = not (self.fall_in_mm < self.shift < self.fall_out_mm)

    @property
    def foot_shift_range_mm(self):
        return FOOT_SHIFT_RANGE_MM

    def foot_shift_mm(self):
        return self.shift

    def has_fallen(self):
        return self.fallen

    def kick(self):
        noise = self.rng.normal(0.0, self.kick_noise_mm) if self.kick_noise_mm else 0.0
        scored = abs(self.shift + noise - (132.0 + self.offset)) <= 4.0
        return KickResult(GOAL if scored else MISS)

    def ball_column(self):
        return self.width / 2 - 0.5 * self.offset + self.jitter

    def camera_image(self):
        image = np.zeros((self.height, self.width, 3), dtype=np.uint8)
        image[:] = (40, 125, 50)
        column = self.ball_column()
        for row in range(84, 97):  # a disc of radius 6 px around (column, 90)
            half = np.sqrt(max(36.0 - (row - 90) ** 2, 0.0))
            lo, hi = max(int(np.ceil(column - half)), 0), min(int(np.floor(column + half)), self.width - 1)
            if lo <= hi:
                image[row, lo:hi + 1] = (230, 95, 0)
        return image

    def close(self):
        self.closed = True


def make_env(**kwargs):
    robot_kwargs = {k: kwargs.pop(k) for k in ("kick_noise_mm", "fall_in_mm", "fall_out_mm") if k in kwargs}
    return NaoPenaltyKickEnv(robot=FakeNao(**robot_kwargs), **kwargs)


def test_fake_is_a_nao_robot():
    assert isinstance(FakeNao(), NaoRobot)


def test_spaces_and_max_reward():
    env = make_env()
    assert env.observation_space == gym.spaces.MultiDiscrete([81, n_leg_bins()])
    assert env.action_space == gym.spaces.Discrete(3)
    assert env.max_reward == 20.0
    assert n_leg_bins() == int((FOOT_SHIFT_RANGE_MM[1] - FOOT_SHIFT_RANGE_MM[0]) / 4) + 1


def test_binning():
    assert [ball_bin(x, 80) for x in (0.0, 1.0, 1.49, 1.5, 2.0, 158.9, 159.0)] == [0, 0, 0, 1, 1, 79, 79]
    assert ball_bin(None, 80) == 80
    low = FOOT_SHIFT_RANGE_MM[0]
    assert foot_shift_bin(low) == 0 and foot_shift_bin(low + 4) == 1
    assert foot_shift_bin(low + 4 + 1.9) == 1 and foot_shift_bin(low + 4 - 1.9) == 1  # noise cannot flip a bin
    assert foot_shift_bin(low - 50) == 0 and foot_shift_bin(1e6) == n_leg_bins() - 1


def test_observation_is_ball_pixel_bin_and_leg_bin():
    env = make_env()
    observation, info = env.reset(seed=1)
    robot = env.robot
    detection = find_ball(robot.camera_image())
    assert abs(detection.x - robot.ball_column()) < 0.6
    assert observation[0] == ball_bin(detection.x, 80)
    assert observation[1] == foot_shift_bin(146.0) == 1
    assert info == {"outcome": None, "foot_shift_mm": 146.0, "ball_offset_mm": 30.0, "ball_pixel_x": detection.x}


def test_paper_rewards_goal_after_four_moves_out():
    env = make_env()
    observation, _ = env.reset(seed=0)
    leg = observation[1]
    for k in range(4):
        observation, reward, terminated, truncated, info = env.step(MOVE_OUT)
        assert (reward, terminated, truncated, info["outcome"]) == (-1.0, False, False, None)
        assert observation[1] == leg + k + 1
    assert info["foot_shift_mm"] == 162.0
    kicked_from = observation.copy()
    observation, reward, terminated, truncated, info = env.step(KICK)
    assert (reward, terminated, info["outcome"]) == (20.0, True, GOAL)
    np.testing.assert_array_equal(observation, kicked_from)  # the terminal observation is the kick's state


def test_paper_rewards_miss_and_fall():
    env = make_env()
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(KICK)
    assert (reward, terminated, info["outcome"]) == (-2.0, True, MISS)

    env.reset(seed=0)
    rewards = []
    for _ in range(20):
        _, reward, terminated, _, info = env.step(MOVE_OUT)
        rewards.append(reward)
        if terminated:
            break
    assert rewards == [-1.0] * 6 + [-20.0]  # 150 ... 170 stand, 174 falls
    assert info["outcome"] == FALL and info["foot_shift_mm"] == 174.0

    env.reset(seed=0)
    rewards = [env.step(MOVE_IN)[1] for _ in range(2)]
    assert rewards == [-1.0] * 1 + [-20.0]  # 142 stands, 138 falls


def test_no_ball_in_view_is_a_defined_state():
    env = make_env(ball_offset_mm=400.0)
    observation, info = env.reset(seed=0)
    assert observation[0] == env.n_ball_bins  # the last value: no ball
    assert info["ball_pixel_x"] is None
    assert observation in env.observation_space
    observation, reward, *_ = env.step(MOVE_OUT)
    assert observation[0] == env.n_ball_bins and reward == -1.0


@pytest.mark.parametrize("action", [3, -1, 1.5, "kick", None, True, np.array([0, 1])])
def test_bad_action(action):
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"Discrete\(3\)"):
        env.step(action)


def test_numpy_integer_actions_are_accepted():
    env = make_env()
    env.reset(seed=0)
    assert env.step(np.int64(MOVE_OUT))[1] == -1.0


@pytest.mark.parametrize("offset", [2500.0, -2001.0, math.nan, math.inf, -math.inf])
def test_ball_offset_off_the_field(offset):
    with pytest.raises(ValueError, match="off the field"):
        make_env(ball_offset_mm=offset)
    env = make_env()
    with pytest.raises(ValueError, match="off the field"):
        env.reset(seed=0, options={"ball_offset_mm": offset})


def test_other_bad_input():
    with pytest.raises(TypeError, match="ball_offset_mm"):
        make_env(ball_offset_mm="30")
    with pytest.raises(TypeError, match="NaoRobot"):
        NaoPenaltyKickEnv(robot=object())
    with pytest.raises(ValueError, match="render_mode"):
        make_env(render_mode="human")
    with pytest.raises(ValueError, match="max_steps"):
        make_env(max_steps=0)
    with pytest.raises(ValueError, match="ball_jitter_mm"):
        NaoPenaltyKickEnv(ball_jitter_mm=-1.0)
    with pytest.raises(ValueError, match="give it to your robot"):
        make_env(ball_jitter_mm=0.0)  # a robot of one's own sets its own placement noise
    env = make_env()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(MOVE_OUT)
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"ball_offset": 3})
    env.reset(seed=0)
    env.step(KICK)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(MOVE_OUT)


def test_truncation():
    env = make_env(max_steps=3)
    env.reset(seed=0)
    results = [env.step(a)[2:4] for a in (MOVE_OUT, MOVE_IN, MOVE_OUT)]
    assert results == [(False, False), (False, False), (False, True)]


def test_reset_option_overrides_offset_for_one_episode():
    env = make_env()
    _, info = env.reset(seed=0, options={"ball_offset_mm": 90.0})
    assert info["ball_offset_mm"] == 90.0
    assert env.robot.offset == 90.0
    _, info = env.reset(seed=0)
    assert info["ball_offset_mm"] == 30.0


def test_random_ball_offsets_come_from_the_scoreable_ranges_and_the_seed():
    env = make_env(ball_offset_mm=None)
    offsets = [env.reset(seed=s)[1]["ball_offset_mm"] for s in range(200)]
    assert all(any(low <= o <= high for low, high in SCOREABLE_BALL_OFFSETS_MM) for o in offsets)
    assert len(set(offsets)) == 200
    assert offsets == [env.reset(seed=s)[1]["ball_offset_mm"] for s in range(200)]
    # Uniform over the union: each range gets its share.
    lengths = [high - low for low, high in SCOREABLE_BALL_OFFSETS_MM]
    first = np.mean([o <= SCOREABLE_BALL_OFFSETS_MM[0][1] for o in offsets])
    assert abs(first - lengths[0] / sum(lengths)) < 0.12
    rng = np.random.default_rng(0)
    assert all(0 <= draw_ball_offset(rng, ((0.0, 1.0),)) <= 1 for _ in range(100))


def test_seeded_episodes_are_identical_and_randomness_comes_from_np_random():
    def episode(seed):
        env = make_env(kick_noise_mm=3.0, ball_offset_mm=None)
        trace = [env.reset(seed=seed)]
        for action in (MOVE_OUT, MOVE_OUT, MOVE_OUT, MOVE_OUT, KICK):
            trace.append(env.step(action))
        return repr(trace)

    assert episode(5) == episode(5)
    assert episode(5) != episode(6)


def test_the_robot_draws_its_noise_from_the_envs_generator():
    env = make_env()
    env.reset(seed=3)
    assert env.robot.rng is env.np_random


def test_check_env_with_fake_robot():
    check_env(make_env(kick_noise_mm=2.0).unwrapped, skip_render_check=False)


def test_render_and_camera_image():
    lazy = NaoPenaltyKickEnv(render_mode="rgb_array")  # the PyBullet robot is only built by reset()
    with pytest.raises(RuntimeError, match="reset"):
        lazy.camera_image()
    with pytest.raises(RuntimeError, match="reset"):
        lazy.render()
    env = make_env(render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    assert image.dtype == np.uint8 and image.shape == (120, 160, 3)
    assert env.camera_image().shape == (120, 160, 3)
    assert make_env().render() is None


def test_make_registered_env_with_robot():
    env = gym.make("rldt_course/NaoPenaltyKick-v0", robot=FakeNao())
    observation, _ = env.reset(seed=0)
    assert observation in env.observation_space
    env.close()


# --- the PyBullet robot ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def physics_env():
    pytest.importorskip("rldt_course.nao.robot")
    env = NaoPenaltyKickEnv()
    yield env
    env.close()


@pytest.mark.physics
def test_physics_check_env(physics_env):
    check_env(physics_env.unwrapped, skip_render_check=True)


@pytest.mark.physics
def test_physics_seeded_episodes_are_bit_identical(physics_env):
    def episode(seed):
        trace = [physics_env.reset(seed=seed)]
        image = physics_env.camera_image().copy()
        for action in (MOVE_OUT, MOVE_OUT, MOVE_IN, MOVE_OUT, KICK):
            trace.append(physics_env.step(action))
        return repr(trace), image

    first, image_first = episode(11)
    second, image_second = episode(11)
    assert first == second
    np.testing.assert_array_equal(image_first, image_second)


@pytest.mark.physics
def test_physics_camera_sees_the_ball_and_moves_with_the_offset(physics_env):
    columns = []
    for offset in (0.0, 60.0, 120.0):
        observation, info = physics_env.reset(seed=0, options={"ball_offset_mm": offset})
        assert info["ball_pixel_x"] is not None, f"no ball in the camera image at offset {offset} mm"
        assert observation[0] < physics_env.n_ball_bins
        columns.append(info["ball_pixel_x"])
    # +y (the robot's left) is the image's left: the ball's column falls as the offset grows.
    assert columns[0] > columns[1] > columns[2]


@pytest.mark.physics
def test_physics_exact_ball_placement_gives_every_episode_the_same_ball_pixel():
    """ball_jitter_mm=0: the paper's simulator set-up, the ball exactly where it was put; 3 mm: it varies."""
    pytest.importorskip("rldt_course.nao.robot")
    pixels = {}
    for jitter in (0.0, 3.0):
        env = NaoPenaltyKickEnv(ball_jitter_mm=jitter)
        try:
            pixels[jitter] = {env.reset(seed=seed)[1]["ball_pixel_x"] for seed in range(4)}
        finally:
            env.close()
    assert len(pixels[0.0]) == 1
    assert len(pixels[3.0]) > 1


@pytest.mark.physics
def test_physics_leg_feature_is_markov_monotone_and_spans_the_workspace(physics_env):
    """The leg feature is the commanded shift: one bin per MOVE, over exactly the robot's workspace, a fall beyond."""
    robot_range = physics_env.robot.foot_shift_range_mm if physics_env.robot else None
    for action, step in ((MOVE_IN, -1), (MOVE_OUT, +1)):
        observation, info = physics_env.reset(seed=5)
        legs, shifts = [int(observation[1])], [info["foot_shift_mm"]]
        for _ in range(n_leg_bins() + 1):
            observation, reward, terminated, truncated, info = physics_env.step(action)
            if terminated:
                break
            legs.append(int(observation[1]))
            shifts.append(info["foot_shift_mm"])
        assert np.all(np.diff(legs) == step), legs  # never stuck, never aliased
        assert np.diff(shifts) == pytest.approx([4.0 * step] * (len(shifts) - 1))
        assert legs[-1] == (0 if step < 0 else n_leg_bins() - 1)  # it walked the whole range upright ...
        assert (reward, info["outcome"]) == (-20.0, FALL)  # ... and one MOVE past its end is a fall
        assert observation[1] == legs[-1]
    assert physics_env.robot.foot_shift_range_mm == pytest.approx(FOOT_SHIFT_RANGE_MM)
    assert robot_range is None or robot_range == pytest.approx(FOOT_SHIFT_RANGE_MM)
