"""Exercise 8 (the ball's x in the camera image), graded against rldt_course.nao.vision and the kick env."""

import gymnasium as gym
import numpy as np
import pytest
from exercise_cases import graded
from hypothesis import given, strategies as st

from rldt_course.envs.penalty_kick import ball_bin
from rldt_course.grading import Exercise
from rldt_course.nao import vision

EXERCISE = Exercise(
    "ex08_ball_detection",
    may_import={"rldt_course.envs.penalty_kick": ["NaoPenaltyKickEnv"]},
    graded_reference=["rldt_course.nao.vision:orange_mask", "rldt_course.nao.vision:find_ball",
                      "rldt_course.nao.vision:ball_image_x", "rldt_course.envs.penalty_kick:ball_bin"],
)

# Colours of the scene (measured in the head camera: ball lit to shadowed, carpet, goal, lines, keeper)
# and a few near the thresholds.
PALETTE = np.array([
    (249, 104, 0), (230, 96, 0), (153, 64, 0), (90, 38, 0), (30, 12, 0), (38, 125, 48), (230, 230, 230),
    (200, 175, 20), (120, 120, 120), (0, 0, 0), (110, 80, 20), (140, 100, 0), (255, 0, 0), (160, 60, 40),
], dtype=np.uint8)


@st.composite
def scenes(draw, height=36, width=48):
    """A green field with up to three shaded orange discs and stray pixels of every palette colour."""
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    image = np.empty((height, width, 3), dtype=np.uint8)
    image[:] = (38, 125, 48)
    rows, cols = np.mgrid[:height, :width]
    for _ in range(draw(st.integers(0, 3))):
        cy, cx = rng.uniform(-3, height + 3), rng.uniform(-3, width + 3)
        radius = rng.uniform(0.6, 9.0)
        inside = (rows - cy) ** 2 + (cols - cx) ** 2 <= radius**2
        shade = np.clip(1.0 - 0.5 * (rows - cy + radius) / (2 * radius), 0.3, 1.0)[..., None]
        image[inside] = (np.array([249, 104, 0]) * shade)[inside].astype(np.uint8)
    n_stray = draw(st.integers(0, 30))
    image[rng.integers(height, size=n_stray), rng.integers(width, size=n_stray)] = PALETTE[rng.integers(len(PALETTE), size=n_stray)]
    return image


@pytest.mark.points(1)
@graded(30)
@given(image=scenes())
def test_chromaticity(ex, image):
    rgb = image.astype(float)
    total = rgb.sum(axis=2, keepdims=True)
    expected = np.where(total > 0, rgb / np.maximum(total, 1), 0.0)
    np.testing.assert_allclose(ex.chromaticity(image), expected, atol=1e-12)


@pytest.mark.points(2)
@graded(40)
@given(image=scenes())
def test_orange_mask_matches_the_reference(ex, image):
    np.testing.assert_array_equal(np.asarray(ex.orange_mask(image), dtype=bool), vision.orange_mask(image))


@pytest.mark.points(1)
def test_orange_mask_on_every_8bit_colour_class(ex):
    # A 64 x 64 image sweeping R and G (B = 0, 30) catches off-by-one thresholds.
    values = np.arange(0, 256, 4, dtype=np.uint8)
    for blue in (0, 30):
        image = np.stack(np.broadcast_arrays(values[:, None], values[None, :], np.uint8(blue)), axis=2).astype(np.uint8)
        np.testing.assert_array_equal(np.asarray(ex.orange_mask(image), dtype=bool), vision.orange_mask(image))


@pytest.mark.points(3)
@graded(60)
@given(image=scenes(), min_pixels=st.sampled_from([1, 2, 10]))
def test_ball_x_matches_the_reference(ex, image, min_pixels):
    detection = vision.find_ball(image, min_pixels=min_pixels)
    got = ex.ball_x(image, min_pixels=min_pixels)
    if detection is None:
        assert got is None, "no blob of min_pixels orange pixels here: ball_x must return None"
    else:
        assert got == pytest.approx(detection.x, abs=1e-9), f"the ball's centroid column is {detection.x:.3f}"


@pytest.mark.points(1)
@graded(60)
@given(pixel_x=st.none() | st.floats(-5, 170, allow_nan=False), n_ball_bins=st.sampled_from([40, 80]))
def test_ball_bin_matches_the_env(ex, pixel_x, n_ball_bins):
    assert ex.ball_bin(pixel_x, n_ball_bins) == ball_bin(pixel_x, n_ball_bins)


@pytest.fixture(scope="module")
def kick_env():
    env = gym.make("rldt_course/NaoPenaltyKick-v0")
    yield env
    env.close()


@pytest.mark.points(1)
@pytest.mark.physics
def test_ball_x_in_real_head_camera_images(ex, kick_env):
    for offset in (0.0, 30.0, 80.0, 125.0):
        _, info = kick_env.reset(seed=1, options={"ball_offset_mm": offset})
        image = kick_env.unwrapped.robot.camera_image()
        assert ex.ball_x(image) == pytest.approx(info["ball_pixel_x"], abs=1e-9), f"ball {offset} mm left of the mark"


@pytest.mark.points(1)
@pytest.mark.physics
def test_the_kick_env_sees_through_the_students_vision(ex, kick_env):
    episodes = ((0, [0, 0, 1]), (4, [1, 0]))
    mine = ex.run(student_vision_env_in_child, episodes)
    assert mine == [observation_trace(kick_env.unwrapped, seed, actions) for seed, actions in episodes]


def observation_trace(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    trace = [obs.tolist()]
    for action in actions:
        obs, *_ = env.step(action)
        trace.append(obs.tolist())
    return trace


def student_vision_env_in_child(student, episodes):
    env = student.StudentVisionKickEnv()
    try:
        return [observation_trace(env, seed, actions) for seed, actions in episodes]
    finally:
        env.close()
