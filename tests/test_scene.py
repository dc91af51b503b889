"""The penalty-kick scene: geometry, the ball's dynamics, and the referee on scripted ball motions."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from rldt_course.nao import scene as S
from rldt_course.nao.interface import GOAL, MISS


@pytest.fixture(scope="module")
def world():
    cid = p.connect(p.DIRECT)
    scene = S.build_scene(cid)
    yield cid, scene
    p.disconnect(cid)


def aabb(cid, body, link=-1):
    lo, hi = p.getAABB(body, link, physicsClientId=cid)
    return np.asarray(lo), np.asarray(hi)


def test_goal_geometry(world):
    cid, scene = world
    left, right = (aabb(cid, b) for b in scene.goal_ids[:2])
    # Inner faces of the posts 1.4 m apart, centred on y = 0, on the goal line 1.8 m from the mark.
    inner = sorted([left[0][1], left[1][1], right[0][1], right[1][1]])[1:3]
    assert inner[1] - inner[0] == pytest.approx(1.4, abs=1e-3)
    assert sum(inner) == pytest.approx(0.0, abs=1e-6)
    for lo, hi in (left, right):
        assert (lo[0] + hi[0]) / 2 == pytest.approx(1.8, abs=1e-6)
        assert hi[0] - lo[0] == pytest.approx(0.1, abs=1e-3)  # 0.1 m posts
    bar_lo, bar_hi = aabb(cid, scene.goal_ids[2])
    assert bar_lo[2] == pytest.approx(0.8, abs=1e-3)  # underside of the crossbar
    assert scene.goal.post_centres_y == (-0.75, 0.75)


def test_keeper_crouches_on_the_goal_line_in_the_middle(world):
    cid, scene = world
    assert len(scene.keeper_ids) > 10  # one static body per link of the Nao URDF
    boxes = [aabb(cid, b) for b in scene.keeper_ids]
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    assert lo[2] == pytest.approx(0.0, abs=0.003)  # soles on the carpet
    assert 0.30 < hi[2] < 0.53  # crouched: lower than the 0.58 m standing Nao
    assert (lo[1] + hi[1]) / 2 == pytest.approx(0.0, abs=0.01)
    assert lo[0] < 1.8 < hi[0]
    assert hi[1] - lo[1] < 0.7  # it covers the middle, leaving room on both sides
    for body in scene.keeper_ids:  # a statue: static
        assert p.getDynamicsInfo(body, -1, physicsClientId=cid)[0] == 0.0


def test_ball_dynamics(world):
    cid, scene = world
    info = p.getDynamicsInfo(scene.ball_id, -1, physicsClientId=cid)
    assert info[0] == pytest.approx(0.055)
    assert info[2] == pytest.approx((2 / 3 * 0.055 * 0.0325**2,) * 3, rel=1e-6)
    assert info[6] == pytest.approx(S.BALL_ROLLING_FRICTION)
    shape = p.getCollisionShapeData(scene.ball_id, -1, physicsClientId=cid)[0]
    assert shape[3][0] == pytest.approx(0.0325)


def roll(cid, scene, position, velocity, rolling=True):
    """Put the ball at ``position`` with ``velocity`` (rolling without slipping, or sliding)."""
    p.resetBasePositionAndOrientation(scene.ball_id, position, (0, 0, 0, 1), physicsClientId=cid)
    omega = (-velocity[1] / S.BALL_RADIUS_M, velocity[0] / S.BALL_RADIUS_M, 0.0) if rolling else (0, 0, 0)
    p.resetBaseVelocity(scene.ball_id, velocity, omega, physicsClientId=cid)


def test_rolling_deceleration_is_the_documented_one(world):
    cid, scene = world
    for speed in (1.0, 1.5, 2.5):
        roll(cid, scene, (-3.5, 1.5, S.BALL_RADIUS_M), (speed, 0.0, 0.0))
        for _ in range(24):
            p.stepSimulation(physicsClientId=cid)
        start = p.getBaseVelocity(scene.ball_id, physicsClientId=cid)[0][0]
        for _ in range(240):
            p.stepSimulation(physicsClientId=cid)
        end = p.getBaseVelocity(scene.ball_id, physicsClientId=cid)[0][0]
        assert start - end == pytest.approx(S.BALL_ROLLING_DECELERATION, rel=0.02)  # per second
    # A ball on carpet: rolling at 1.5 m/s it goes about 2.8 m, so a decent kick reaches the goal.
    roll(cid, scene, (-3.5, 1.5, S.BALL_RADIUS_M), (1.5, 0.0, 0.0))
    while p.getBaseVelocity(scene.ball_id, physicsClientId=cid)[0][0] > 0.002:
        p.stepSimulation(physicsClientId=cid)
    assert 2.6 < scene.ball_position()[0] + 3.5 < 3.0


def test_place_ball_offset_and_seeded_jitter(world):
    cid, scene = world
    x, y = scene.place_ball(30.0, np.random.default_rng(7))
    assert abs(x) <= 3 * S.BALL_JITTER_STD_MM / 1000 and abs(y - 0.030) <= 3 * S.BALL_JITTER_STD_MM / 1000
    np.testing.assert_allclose(scene.ball_position(), (x, y, S.BALL_RADIUS_M))
    assert scene.place_ball(30.0, np.random.default_rng(7)) == (x, y)
    assert scene.place_ball(30.0, np.random.default_rng(8)) != (x, y)
    assert scene.place_ball(30.0, np.random.default_rng(7), jitter_std_mm=0.0) == (0.0, 0.030)
    p.stepSimulation(physicsClientId=cid)
    assert np.linalg.norm(p.getBaseVelocity(scene.ball_id, physicsClientId=cid)[0]) < 0.01  # at rest


def test_bad_input(world, tmp_path):
    cid, scene = world
    rng = np.random.default_rng(0)
    for offset in (math.nan, math.inf, 2500.0):
        with pytest.raises(ValueError, match="off the field"):
            scene.place_ball(offset, rng)
    with pytest.raises(TypeError, match="Generator"):
        scene.place_ball(30.0, 0)
    with pytest.raises(ValueError, match="not connected"):
        S.build_scene(12345)
    other = p.connect(p.DIRECT)
    try:
        with pytest.raises(FileNotFoundError, match="keeper URDF"):
            S.build_scene(other, keeper_urdf=tmp_path / "nope.urdf")
        broken = tmp_path / "broken.urdf"
        broken.write_text("<robot><link")
        with pytest.raises(ValueError, match="not valid XML"):
            S.build_scene(other, keeper_urdf=broken)
    finally:
        p.disconnect(other)


def referee(cid, scene, kick_over=True, seconds=12.0, every=4):
    """Step until the referee decides; returns (decision, steps)."""
    for step in range(int(seconds * 240)):
        p.stepSimulation(physicsClientId=cid)
        if step % every == every - 1:
            decision = scene.outcome(cid, kick_over=kick_over)
            if decision is not None:
                return decision, step
    return None, step


def rolled_out(cid, scene, seconds=12.0):
    """The ground truth: roll until the ball crosses the goal line or stops."""
    for step in range(int(seconds * 240)):
        p.stepSimulation(physicsClientId=cid)
        x, y, z = scene.ball_position()
        if x >= S.GOAL_LINE_X_M + S.BALL_RADIUS_M:  # the whole ball over the line
            return GOAL if abs(y) < 0.7 and z + S.BALL_RADIUS_M <= 0.8 else MISS
        if step > 10 and np.linalg.norm(p.getBaseVelocity(scene.ball_id, physicsClientId=cid)[0]) < 0.003:
            return MISS
    return MISS


def launch(cid, scene, offset_m, speed, angle_deg, rolling=True):
    scene.place_ball(offset_m * 1000, np.random.default_rng(0), jitter_std_mm=0.0)
    angle = math.radians(angle_deg)
    roll(cid, scene, (0.0, offset_m, S.BALL_RADIUS_M), (speed * math.cos(angle), speed * math.sin(angle), 0.0),
         rolling)


@pytest.mark.parametrize("offset, speed, angle, expected", [
    (0.03, 2.0, 10.0, GOAL),  # past the keeper's left into the net
    (0.03, 2.0, -12.0, GOAL),  # past its right
    (0.03, 2.0, 0.0, MISS),  # straight at the keeper
    (0.03, 0.8, 10.0, MISS),  # too slow: stops short
    (0.03, 2.5, 30.0, MISS),  # wide of the left post
    (0.03, 1.0, 180.0, MISS),  # backwards
])
def test_referee_on_scripted_kicks(world, offset, speed, angle, expected):
    cid, scene = world
    launch(cid, scene, offset, speed, angle)
    decision, steps = referee(cid, scene)
    assert decision == expected
    if expected == GOAL:
        # A goal is given only once the whole ball is over the line, never predicted.
        assert scene.ball_position()[0] >= S.GOAL_LINE_X_M + S.BALL_RADIUS_M


def test_a_ball_stopping_short_is_no_goal(world):
    """A ball rolling straight at the open goal but too slowly stops in front of it: a miss, however close."""
    cid, scene = world
    for speed in (1.05, 1.15, 1.18):  # on this carpet 1.2 m/s just reaches the line
        launch(cid, scene, 0.03, speed, 14.0)
        decision, _ = referee(cid, scene)
        assert decision == MISS, f"{speed} m/s"
        assert scene.ball_position()[0] < S.GOAL_LINE_X_M + S.BALL_RADIUS_M
    # A ball at rest with its centre over the line but not the whole ball is not in.
    scene.place_ball(0.0, np.random.default_rng(0))
    p.resetBasePositionAndOrientation(scene.ball_id, (S.GOAL_LINE_X_M + 0.01, 0.3, S.BALL_RADIUS_M), (0, 0, 0, 1),
                                      physicsClientId=cid)
    assert scene.outcome(cid, kick_over=True) == MISS


def test_referee_line_crossing(world):
    cid, scene = world
    past = S.GOAL_LINE_X_M + S.BALL_RADIUS_M + 0.005  # the whole ball over the line
    cases = [((past, 0.3, S.BALL_RADIUS_M), GOAL), ((past, 0.72, 0.3), MISS), ((past, 0.2, 0.85), MISS),
             ((past, -0.69, 0.4), GOAL), ((past, 0.2, 0.78), MISS)]  # the last touches the bar's height
    for position, expected in cases:
        scene.place_ball(0.0, np.random.default_rng(0))
        p.resetBasePositionAndOrientation(scene.ball_id, position, (0, 0, 0, 1), physicsClientId=cid)
        assert scene.outcome(cid) == expected


def test_referee_waits_for_the_kick_and_remembers(world):
    cid, scene = world
    scene.place_ball(30.0, np.random.default_rng(0))
    for _ in range(20):
        p.stepSimulation(physicsClientId=cid)
    assert scene.outcome(cid) is None  # not touched yet, the swing may still come
    assert scene.outcome(cid, kick_over=True) == MISS  # the swing is over and the ball never moved
    launch(cid, scene, 0.03, 2.0, 10.0)  # place_ball forgets the decision ...
    assert scene.outcome(cid) is None
    # ... and a decision stays made even if the ball is moved afterwards.
    referee(cid, scene)
    p.resetBasePositionAndOrientation(scene.ball_id, (0, 0, S.BALL_RADIUS_M), (0, 0, 0, 1), physicsClientId=cid)
    assert scene.outcome(cid) == GOAL


def test_early_decisions_agree_with_rolling_the_ball_out(world):
    """The referee's predictions never differ from what happens when the ball rolls on (sliding or rolling)."""
    cid, scene = world
    rng = np.random.default_rng(1)
    decided_early = 0
    for _ in range(40):
        speed, angle = rng.uniform(1.0, 2.6), rng.uniform(-25.0, 25.0)
        rolling = bool(rng.random() < 0.5)
        launch(cid, scene, 0.03, speed, angle, rolling)
        decision, _ = referee(cid, scene)
        early = scene.ball_position()[0] < S.GOAL_LINE_X_M
        assert not (early and decision == GOAL)  # goals are never predicted
        launch(cid, scene, 0.03, speed, angle, rolling)
        truth = rolled_out(cid, scene)
        assert decision == truth, f"speed {speed:.2f} m/s, angle {angle:.1f} deg, rolling {rolling}"
        decided_early += early
    assert decided_early >= 8  # misses (short, wide, at the keeper) are called before the line
