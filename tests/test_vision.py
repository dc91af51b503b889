"""Ball vision: the orange ball found in rendered camera images, from the pixels alone."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from rldt_course.nao import camera, scene as S, urdf, vision


@pytest.fixture(scope="module")
def world():
    cid = p.connect(p.DIRECT)
    scene = S.build_scene(cid)
    yield cid, scene
    p.disconnect(cid)


def looking_down(cid, eye=(-0.13, 0.0, 0.47), pitch_deg=63.0, width=160, height=120):
    """A camera where the Nao's bottom camera is when it looks down at the ball."""
    pitch = math.radians(pitch_deg)
    eye = np.asarray(eye)
    forward = np.array([math.cos(pitch), 0.0, -math.sin(pitch)])
    up = np.array([math.sin(pitch), 0.0, math.cos(pitch)])
    view = p.computeViewMatrix(eye.tolist(), (eye + forward).tolist(), up.tolist(), physicsClientId=cid)
    projection = p.computeProjectionMatrixFOV(camera.VERTICAL_FOV_DEG, width / height, camera.NEAR_M, camera.FAR_M)
    return camera.CameraView(tuple(view), tuple(projection), width, height)


@pytest.mark.parametrize("width, height", [(160, 120), (320, 240)])
def test_rendered_ball_is_found_where_it_projects(world, width, height):
    cid, scene = world
    view = looking_down(cid, width=width, height=height)
    for offset in (-0.10, -0.03, 0.0, 0.03, 0.08, 0.13):
        for x in (0.0, 0.1):
            p.resetBasePositionAndOrientation(scene.ball_id, (x, offset, S.BALL_RADIUS_M), (0, 0, 0, 1),
                                              physicsClientId=cid)
            detection = vision.find_ball(camera.render(cid, view))
            column, row = view.project(scene.ball_position())
            assert detection is not None and not detection.touches_border
            assert abs(detection.x - column) < 1.0, (offset, x, detection, column)
            assert abs(detection.y - row) < 1.5
    # The ball's left (+y) is the image's left.
    p.resetBasePositionAndOrientation(scene.ball_id, (0.0, 0.1, S.BALL_RADIUS_M), (0, 0, 0, 1), physicsClientId=cid)
    left = vision.find_ball(camera.render(cid, view)).x
    p.resetBasePositionAndOrientation(scene.ball_id, (0.0, -0.1, S.BALL_RADIUS_M), (0, 0, 0, 1), physicsClientId=cid)
    assert left < vision.find_ball(camera.render(cid, view)).x


def test_no_ball_in_view(world):
    cid, scene = world
    view = looking_down(cid)
    p.resetBasePositionAndOrientation(scene.ball_id, (-1.5, 0.0, S.BALL_RADIUS_M), (0, 0, 0, 1), physicsClientId=cid)
    image = camera.render(cid, view)
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    assert vision.find_ball(image) is None  # green carpet and white lines only
    # Neither the goal (yellow), the keeper (white, grey, blue) nor the lines are taken for the ball.
    goal_view = camera.third_person_view(320, 240, eye=(0.6, 0.0, 0.4), target=(1.8, 0.0, 0.3))
    assert vision.find_ball(camera.render(cid, goal_view)) is None


def test_head_camera_of_the_nao_model_sees_the_ball(world):
    cid, scene = world
    scene.place_ball(30.0, np.random.default_rng(0), jitter_std_mm=0.0)
    robot = p.loadURDF(str(urdf.urdf_path()), (-0.15, 0.0, 0.33), useFixedBase=True, physicsClientId=cid)
    try:
        joints, links = urdf.joint_indices(cid, robot), urdf.link_indices(cid, robot)
        p.resetJointState(robot, joints["HeadPitch"], 0.5, physicsClientId=cid)
        view = camera.head_camera_view(cid, robot, links[urdf.CAMERA_BOTTOM_LINK])
        image = camera.head_camera_image(cid, robot, links[urdf.CAMERA_BOTTOM_LINK])
        detection = vision.find_ball(image)
        column, row = view.project(scene.ball_position())
        assert detection is not None
        assert abs(detection.x - column) < 1.0 and abs(detection.y - row) < 1.5
        np.testing.assert_array_equal(image, camera.render(cid, view))  # rendering is repeatable
    finally:
        p.removeBody(robot, physicsClientId=cid)


def test_colour_thresholds_are_shading_invariant():
    orange = np.array([230, 96, 0])
    dark_green = (30, 100, 38)
    for brightness in (0.3, 0.6, 1.0):  # the ball in shadow and in light
        image = np.zeros((20, 20, 3), dtype=np.uint8)
        image[:] = dark_green
        image[5:9, 5:9] = (orange * brightness).astype(np.uint8)
        detection = vision.find_ball(image)
        assert detection is not None and detection.pixels == 16
        assert (detection.x, detection.y) == (6.5, 6.5)
    for colour in ((255, 217, 25), (235, 235, 235), (38, 125, 48), (51, 89, 191), (40, 17, 0)):
        image = np.zeros((20, 20, 3), dtype=np.uint8)
        image[:] = colour  # yellow goal, white line, carpet, blue chest, too dark to tell
        assert vision.find_ball(image) is None, colour


def test_largest_blob_wins():
    image = np.zeros((40, 60, 3), dtype=np.uint8)
    image[30:32, 50:52] = (230, 96, 0)  # a stray orange speck
    image[5:15, 10:20] = (200, 84, 0)  # the ball
    detection = vision.find_ball(image)
    assert (detection.x, detection.y, detection.pixels) == (14.5, 9.5, 100)
    assert detection.radius == pytest.approx(math.sqrt(100 / math.pi))
    image[:] = 0
    image[0:4, 0:4] = (230, 96, 0)
    assert vision.find_ball(image).touches_border
    image[:] = 0
    image[10, 10] = (230, 96, 0)  # one pixel is not a ball
    assert vision.find_ball(image) is None


def test_mark_ball_draws_a_cross_hair():
    image = np.zeros((40, 60, 3), dtype=np.uint8)
    image[10:20, 20:30] = (200, 84, 0)
    detection = vision.find_ball(image)
    marked = vision.mark_ball(image, detection)
    assert marked.shape == image.shape and (marked != image).any()
    np.testing.assert_array_equal(vision.mark_ball(image, None), image)


def test_bad_images():
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        vision.find_ball(np.zeros((10, 10), dtype=np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        vision.find_ball(np.zeros((10, 10, 3), dtype=float))
    rgba = np.zeros((10, 10, 4), dtype=np.uint8)
    assert vision.find_ball(rgba) is None  # an alpha channel is ignored
    with pytest.raises(ValueError, match="pixels"):
        camera.third_person_view(width=0)
