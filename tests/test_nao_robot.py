"""The PyBullet Nao at the penalty mark: kick engine geometry, stance, foot shifts, falls, kicks, determinism."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rldt_course.nao import kick_engine
from rldt_course.nao.interface import FOOT_SHIFT_STEP_MM, KICK_OUTCOMES, ROBOT_BEHIND_MARK_M, KickResult, NaoRobot
from rldt_course.nao.kick_engine import KickParameters, leg_forward_kinematics, leg_inverse_kinematics

GOAL_LINE_X = 1.8


# ----------------------------------------------------------------------------- geometry (fast)
@pytest.mark.parametrize("ankle", [(0.0, 0.0, -0.19), (0.05, 0.03, -0.17), (-0.06, -0.02, -0.15),
                                   (0.03, 0.06, -0.18), (0.0, 0.0, -0.12)])
def test_leg_inverse_kinematics_reaches_the_ankle_and_keeps_the_foot_level(ankle):
    angles = leg_inverse_kinematics(np.array(ankle), foot_roll=0.1)
    assert leg_forward_kinematics(angles) == pytest.approx(ankle, abs=1e-9)
    # Level foot: the pitch joints cancel, the ankle roll undoes the hip roll (plus the asked roll).
    assert angles["HipPitch"] + angles["KneePitch"] + angles["AnklePitch"] == pytest.approx(0.0, abs=1e-12)
    assert angles["HipRoll"] + angles["AnkleRoll"] == pytest.approx(0.1, abs=1e-12)
    assert angles["KneePitch"] >= 0  # the knee only bends forward


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-0.08, 0.08), y=st.floats(-0.08, 0.08), z=st.floats(-0.195, -0.11),
       roll=st.floats(-0.3, 0.3))
def test_leg_inverse_kinematics_round_trips_anywhere_in_reach(x, y, z, roll):
    ankle = np.array([x, y, z])
    assume(np.linalg.norm(ankle) < kick_engine.THIGH_LENGTH + kick_engine.TIBIA_LENGTH - 1e-4)
    angles = leg_inverse_kinematics(ankle, foot_roll=roll)
    assert leg_forward_kinematics(angles) == pytest.approx(ankle, abs=1e-9)
    assert angles["HipRoll"] + angles["AnkleRoll"] == pytest.approx(roll, abs=1e-12)


def test_out_of_reach_ankle_is_pulled_back_onto_the_reachable_sphere():
    angles = leg_inverse_kinematics(np.array([0.0, 0.0, -0.5]))
    assert angles["KneePitch"] == pytest.approx(0.0, abs=1e-2)
    reach = np.linalg.norm(leg_forward_kinematics(angles))
    assert reach == pytest.approx(kick_engine.THIGH_LENGTH + kick_engine.TIBIA_LENGTH, abs=1e-5)


# ----------------------------------------------------------------------------- physics
@pytest.fixture(scope="module")
def robot():
    from rldt_course.nao.robot import PyBulletNao

    nao = PyBulletNao()
    yield nao
    nao.close()


def _episode(robot, seed, offset=30.0, moves=()):
    robot.reset(offset, np.random.default_rng(seed))
    for direction in moves:
        robot.shift_foot(direction)
    image = robot.camera_image()
    result = robot.kick()
    return result, image


@pytest.mark.physics
def test_implements_the_robot_protocol(robot):
    assert isinstance(robot, NaoRobot)


@pytest.mark.physics
def test_stands_on_the_right_leg_for_two_seconds(robot):
    robot.reset(30.0, np.random.default_rng(0))
    engine = robot.engine
    tilts = []
    for _ in range(20):
        engine.step(0.1)
        tilts.append(engine.torso_tilt())
        assert not robot.has_fallen()
    on_ground = {c[3] for c in p.getContactPoints(bodyA=robot.body_id, bodyB=robot.scene.ground_id,
                                                 physicsClientId=robot.client_id)}
    assert on_ground == {engine.links["RFoot"]}  # one leg: only the right foot touches the carpet
    assert max(tilts) - min(tilts) < 0.03  # it stands still, leaning over its stance foot
    free_sole = engine.link_position("LSole_frame")[2]
    assert 0.005 < free_sole < 0.03  # the free foot is lifted slightly
    head_top = p.getAABB(robot.body_id, engine.links["Head"], physicsClientId=robot.client_id)[1][2]
    assert 0.52 < head_top < 0.59  # 0.58 m when standing straight; the stance knee is bent a little


@pytest.mark.physics
def test_the_ball_is_in_the_bottom_camera_image(robot):
    from rldt_course.nao.vision import find_ball

    robot.reset(30.0, np.random.default_rng(0))
    image = robot.camera_image()
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    detection = find_ball(image)
    assert detection is not None
    assert detection.x < 80  # the ball lies left of the mark: left half of the image
    spectator = robot.render_third_person(96, 72)
    assert spectator.shape == (72, 96, 3) and spectator.dtype == np.uint8


@pytest.mark.physics
def test_move_out_and_in_shift_the_foot_by_four_mm(robot):
    """The commanded shift moves exactly 4 mm per MOVE; the simulated foot follows it."""
    robot.reset(30.0, np.random.default_rng(0))
    start, measured_start = robot.foot_shift_mm(), robot.measured_foot_shift_mm()
    shifts, measured = [], []
    for _ in range(3):
        robot.shift_foot(+1)
        shifts.append(robot.foot_shift_mm())
        measured.append(robot.measured_foot_shift_mm())
    assert np.diff([start, *shifts]) == pytest.approx([FOOT_SHIFT_STEP_MM] * 3, abs=1e-9)
    steps = np.diff([measured_start, *measured])
    assert np.mean(steps) == pytest.approx(FOOT_SHIFT_STEP_MM, abs=0.8)
    assert np.all(np.abs(steps - FOOT_SHIFT_STEP_MM) < 2.0)
    robot.shift_foot(-1)
    assert robot.foot_shift_mm() - shifts[-1] == pytest.approx(-FOOT_SHIFT_STEP_MM, abs=1e-9)
    assert robot.measured_foot_shift_mm() - measured[-1] == pytest.approx(-FOOT_SHIFT_STEP_MM, abs=2.0)
    assert not robot.has_fallen()


@pytest.mark.physics
def test_the_workspace_ends_before_the_feet_touch_and_where_the_ankle_cannot_level_the_foot(robot):
    """Section V's falls "by shifting its leg too far in either direction", from stated limits."""
    robot.reset(30.0, np.random.default_rng(0))
    engine = robot.engine
    inner, outer = engine.foot_shift_limits()
    step = FOOT_SHIFT_STEP_MM / 1000
    # Inward: the last target keeps the soles' inner edges apart, the next would drive them together.
    touching = engine.stance_ankle_xy[1] + 2 * kick_engine.FOOT_INNER_Y
    assert inner > touching and inner - step <= touching
    # Outward: the free ankle roll can still level the sole at the last target, not at the next.
    lower = engine.motors["LAnkleRoll"][0]
    assert engine.stance_joint_angles(outer)["LAnkleRoll"] >= lower > engine.stance_joint_angles(outer + step)["LAnkleRoll"]
    assert robot.foot_shift_range_mm == pytest.approx((1000 * inner, 1000 * outer))
    # Walking the foot in to the limit: it stands, its sole clear of the stance foot ...
    while robot.foot_shift_mm() > 1000 * inner + 1e-6:
        robot.shift_foot(-1)
        assert not robot.has_fallen()
    contacts = p.getContactPoints(bodyA=robot.body_id, bodyB=robot.body_id, physicsClientId=robot.client_id)
    assert not any({c[3], c[4]} == {engine.links["LFoot"], engine.links["RFoot"]} for c in contacts)
    # ... one MOVE-IN more is a fall, and the foot is not driven into the other.
    robot.shift_foot(-1)
    assert robot.has_fallen() and engine.left_workspace
    assert robot.foot_shift_mm() == pytest.approx(1000 * inner)
    # Outward the same: it stands at the limit, and one MOVE-OUT more is a fall.
    robot.reset(30.0, np.random.default_rng(0))
    while robot.foot_shift_mm() < 1000 * outer - 1e-6:
        robot.shift_foot(+1)
        assert not robot.has_fallen()
    robot.shift_foot(+1)
    assert robot.has_fallen() and robot.foot_shift_mm() == pytest.approx(1000 * outer)


@pytest.mark.physics
def test_the_kick_moves_the_ball_only_by_contact_and_reaches_the_goal_line(robot):
    robot.reset(30.0, np.random.default_rng(1))
    scene, engine = robot.scene, robot.engine
    start = robot.ball_position()
    engine.step(0.5)  # standing still: the ball does not move by itself
    assert robot.ball_position() == pytest.approx(start, abs=1e-5)
    robot.shift_foot(+1)
    robot.shift_foot(+1)
    robot.shift_foot(+1)
    assert robot.ball_position() == pytest.approx(start, abs=1e-5)
    # Kick by hand to watch the contact: the ball starts moving only while the left foot touches it.
    first_contact, first_motion = None, None
    steps = 0

    def watch():
        nonlocal first_contact, first_motion, steps
        steps += 1
        touching = p.getContactPoints(bodyA=robot.body_id, bodyB=scene.ball_id, linkIndexA=engine.links["LFoot"],
                                      physicsClientId=robot.client_id)
        if touching and first_contact is None:
            first_contact = steps
        speed = np.linalg.norm(p.getBaseVelocity(scene.ball_id, physicsClientId=robot.client_id)[0])
        if speed > 0.05 and first_motion is None:
            first_motion = steps

    engine.kick(None, on_step=watch, every=1)
    assert first_contact is not None and first_motion is not None and first_contact <= first_motion
    speed = np.linalg.norm(p.getBaseVelocity(scene.ball_id, physicsClientId=robot.client_id)[0][:2])
    assert speed > 1.0  # m/s
    for _ in range(40):  # let it roll: it reaches the goal line (1.8 m)
        engine.step(0.1)
        if robot.ball_position()[0] > GOAL_LINE_X:
            break
    assert robot.ball_position()[0] > GOAL_LINE_X


@pytest.mark.physics
def test_kick_reports_the_outcome_with_the_ball_path(robot):
    result, _ = _episode(robot, 2)
    assert isinstance(result, KickResult)
    assert result.outcome in KICK_OUTCOMES
    path = result.ball_path
    assert path.ndim == 2 and path.shape[1] == 3 and len(path) > 5
    assert np.linalg.norm(path[-1, :2] - path[0, :2]) > 0.15  # it was kicked
    with pytest.raises(RuntimeError, match="reset"):
        robot.kick()  # one kick per episode


@pytest.mark.physics
def test_seeded_episodes_are_bit_identical_whatever_came_before(robot):
    from rldt_course.nao.robot import PyBulletNao

    first, first_image = _episode(robot, 7, moves=(1, 1))
    _episode(robot, 8, offset=50.0, moves=(1, 1, 1, 1))  # a different episode in between
    again, again_image = _episode(robot, 7, moves=(1, 1))
    assert np.array_equal(first.ball_path, again.ball_path)
    assert np.array_equal(first_image, again_image)
    fresh = PyBulletNao()
    try:
        new, new_image = _episode(fresh, 7, moves=(1, 1))
    finally:
        fresh.close()
    assert np.array_equal(first.ball_path, new.ball_path) and np.array_equal(first_image, new_image)
    other, _ = _episode(robot, 9, moves=(1, 1))
    assert not np.array_equal(first.ball_path, other.ball_path)  # the generator's draws matter


@pytest.mark.physics
def test_default_placement_is_the_identified_one_15_cm_behind_the_mark(robot):
    from rldt_course.nao.robot import FEET_CENTRE_Y_M

    robot.reset(30.0, np.random.default_rng(0))
    engine = robot.engine
    # The soles' middles: each is as far outboard of its ankle, so their midpoint is the ankles' too.
    free, stance = engine.link_position("LSole_frame"), engine.link_position("RSole_frame")
    assert (free[0] + stance[0]) / 2 == pytest.approx(-ROBOT_BEHIND_MARK_M, abs=0.005)  # 15 cm behind the mark
    assert (free[1] + stance[1]) / 2 == pytest.approx(FEET_CENTRE_Y_M, abs=0.002)
    assert robot.feet_centre_xy == (-ROBOT_BEHIND_MARK_M, FEET_CENTRE_Y_M)


@pytest.mark.physics
def test_without_its_noise_inputs_every_seed_kicks_the_same():
    """The randomness is physical inputs only (ball placement, motor targets), never a drawn outcome."""
    from rldt_course.nao.robot import PyBulletNao

    quiet = KickParameters(swing_speed_spread=0.0, strike_timing_spread=0.0, swing_lateral_spread=0.0,
                           swing_yaw_spread=0.0)
    nao = PyBulletNao(keeper=False, kick_parameters=quiet, ball_jitter_std_mm=0.0)
    try:
        paths = [_episode(nao, seed, moves=(1,))[0].ball_path for seed in (1, 2)]
    finally:
        nao.close()
    assert np.array_equal(paths[0], paths[1])


@pytest.mark.physics
def test_bad_input_is_a_clear_error(robot):
    with pytest.raises(TypeError, match="Generator"):
        robot.reset(30.0, 42)
    with pytest.raises(ValueError, match="off the field"):
        robot.reset(5000.0, np.random.default_rng(0))
    robot.reset(30.0, np.random.default_rng(0))
    for direction in (0, 2, True, "out"):
        with pytest.raises(ValueError, match="direction"):
            robot.shift_foot(direction)
    from rldt_course.nao.robot import PyBulletNao

    with pytest.raises(ValueError, match="camera width"):
        PyBulletNao(camera_width=0)
    with pytest.raises(ValueError, match="camera_link"):
        PyBulletNao(camera_link="Eye")
    with pytest.raises(ValueError, match="feet_centre_xy"):
        PyBulletNao(feet_centre_xy=(5.0, 0.0))
    with pytest.raises(ValueError, match="solver_iterations"):
        PyBulletNao(solver_iterations=0)
    with pytest.raises(ValueError, match="ball_jitter_std_mm"):
        PyBulletNao(ball_jitter_std_mm=-1.0)


@pytest.mark.physics
def test_closed_robot_refuses_politely():
    from rldt_course.nao.robot import PyBulletNao

    nao = PyBulletNao(keeper=False)
    with pytest.raises(RuntimeError, match="reset"):
        nao.shift_foot(1)
    nao.close()
    nao.close()
    with pytest.raises(RuntimeError, match="closed"):
        nao.reset(30.0, np.random.default_rng(0))
    assert math.isfinite(kick_engine.FALL_TILT_RAD)
