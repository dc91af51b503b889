# Generated from solutions/ex08_ball_detection.py by `python -m rldt_course.grading generate`:
# in the course repository regenerate it instead of editing it.  Students: this copy is yours;
# replace each `raise NotImplementedError(...)` with your code and grade it with
# `python -m pytest --impl=exercises`.  Hints, one at a time:
# `from rldt_course.grading import hint; hint("<module>.<function>")`.
"""Exercise 8: finding the ball's x coordinate in the robot's camera image (section V).

The penalty kick's first state feature is "the x coordinate of the ball in the robot's camera
image", "discretized into bins of two pixels each".  The simulator never tells the agent where
the ball is: like the robot's own vision, ``rldt_course.nao.vision`` finds the orange ball in
the pixels of the head camera.  You write the same steps:

1. **Chromaticity.**  A pixel's (r, g, b) = (R, G, B) / (R + G + B) stays put when shading
   makes it brighter or darker, so the orange ball's lit and shadowed sides look alike.
2. **Orange mask.**  A pixel is orange when R + G + B >= ``MIN_BRIGHTNESS`` (darker pixels'
   chromaticity is mostly 8-bit noise) and r >= 0.55, g <= 0.40, b <= 0.15 (thresholds measured
   in this scene between the ball and its nearest colours: the yellow goal, the green carpet).
3. **The largest blob.**  Orange pixels touching each other (8-connected: diagonals count) form
   blobs; the largest one with at least ``min_pixels`` pixels is the ball, so a stray orange
   pixel cannot move the estimate.  Its centroid column is the ball's x.
4. **The state bin.**  Pixel column c covers c - 0.5 .. c + 0.5, so bin k = floor((x + 0.5) / 2),
   kept in 0 .. n_ball_bins - 1; "no ball in view" is its own state, bin ``n_ball_bins``.

At the bottom, ``StudentVisionKickEnv`` (given) is the PyBullet penalty kick seeing the ball
with your ``ball_x``.  The tests compare your functions with ``rldt_course.nao.vision`` on
generated images and on real renderings of the head camera.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from rldt_course.envs.penalty_kick import NaoPenaltyKickEnv

MIN_RED_CHROMATICITY = 0.55
MAX_GREEN_CHROMATICITY = 0.40
MAX_BLUE_CHROMATICITY = 0.15
MIN_BRIGHTNESS = 60  # R + G + B
MIN_BALL_PIXELS = 2
BALL_BIN_PIXELS = 2  # section V: "bins of two pixels each"


def _rgb(image) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] not in (3, 4) or image.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 RGB image, got shape {image.shape} and dtype {image.dtype}")
    return image[:, :, :3]


def chromaticity(image) -> np.ndarray:
    """Each pixel's (r, g, b) = (R, G, B) / (R + G + B); black pixels (sum 0) get (0, 0, 0).

    Parameters
    ----------
    image : numpy.ndarray of shape (H, W, 3), uint8

    Returns
    -------
    numpy.ndarray of shape (H, W, 3), float
    """
    rgb = _rgb(image).astype(np.float64)
    # TODO: your code here (replace the raise below).  Stuck? hint('ex08_ball_detection.chromaticity') shows hint 1 of 2.
    raise NotImplementedError("chromaticity() is not written yet: see its docstring, or hint('ex08_ball_detection.chromaticity') shows hint 1 of 2")


def orange_mask(image) -> np.ndarray:
    """Boolean (H, W): the pixels bright enough and of the ball's orange chromaticity.

    Parameters
    ----------
    image : numpy.ndarray of shape (H, W, 3), uint8

    Returns
    -------
    numpy.ndarray of shape (H, W), bool
    """
    rgb = _rgb(image)
    # TODO: your code here (replace the raise below).  Stuck? hint('ex08_ball_detection.orange_mask') shows hint 1 of 1.
    raise NotImplementedError("orange_mask() is not written yet: see its docstring, or hint('ex08_ball_detection.orange_mask') shows hint 1 of 1")


def largest_blob(mask: np.ndarray, min_pixels: int = MIN_BALL_PIXELS) -> np.ndarray | None:
    """The largest 8-connected blob of the mask, or None when there is none of ``min_pixels`` pixels.

    Between blobs of equal size, the one whose first pixel comes first in row-major order wins
    (what ``scipy.ndimage.label``'s numbering with ``np.argmax`` of the sizes gives).

    Parameters
    ----------
    mask : numpy.ndarray of shape (H, W), bool
    min_pixels : int

    Returns
    -------
    numpy.ndarray of shape (H, W), bool, or None
    """
    mask = np.asarray(mask, dtype=bool)
    # TODO: your code here (replace the raise below).  Stuck? hint('ex08_ball_detection.largest_blob') shows hint 1 of 2.
    raise NotImplementedError("largest_blob() is not written yet: see its docstring, or hint('ex08_ball_detection.largest_blob') shows hint 1 of 2")


def ball_x(image, min_pixels: int = MIN_BALL_PIXELS) -> float | None:
    """The ball's x coordinate in the image: the mean column of the largest orange blob, or None.

    Parameters
    ----------
    image : numpy.ndarray of shape (H, W, 3), uint8
    min_pixels : int

    Returns
    -------
    float or None
        None when no ball is in view.
    """
    # TODO: your code here (replace the raise below).  Stuck? hint('ex08_ball_detection.ball_x') shows hint 1 of 1.
    raise NotImplementedError("ball_x() is not written yet: see its docstring, or hint('ex08_ball_detection.ball_x') shows hint 1 of 1")


def ball_bin(pixel_x: float | None, n_ball_bins: int) -> int:
    """The state feature: the 2-pixel bin of the ball's x, or ``n_ball_bins`` when there is no ball.

    Parameters
    ----------
    pixel_x : float or None
    n_ball_bins : int
        Number of bins across the image (image width / 2).

    Returns
    -------
    int
        floor((pixel_x + 0.5) / 2) clipped to 0 .. n_ball_bins - 1; ``n_ball_bins`` for None.
    """
    # TODO: your code here (replace the raise below).  Stuck? hint('ex08_ball_detection.ball_bin') shows hint 1 of 1.
    raise NotImplementedError("ball_bin() is not written yet: see its docstring, or hint('ex08_ball_detection.ball_bin') shows hint 1 of 1")


# --------------------------------------------------------------------------------------------
# Given: the penalty kick seeing through your vision (nothing to write below).
# --------------------------------------------------------------------------------------------
class StudentVisionKickEnv(NaoPenaltyKickEnv):
    """``rldt_course/NaoPenaltyKick-v0`` whose ball feature comes from your ``ball_x`` and ``ball_bin``."""

    def _look(self) -> None:
        self._ball_pixel_x = ball_x(self.robot.camera_image())

    def _observe(self, look: bool) -> np.ndarray:
        observation = super()._observe(look)
        observation[0] = ball_bin(self._ball_pixel_x, self.n_ball_bins)
        self._state = (int(observation[0]), int(observation[1]))
        return observation
