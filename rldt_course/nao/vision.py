"""Finding the orange ball in the head camera's image, from the pixels alone (section V's first state feature).

The state the paper's agent sees is "the x coordinate of the ball in the robot's camera image".
On the real robot that number came from the team's colour-segmentation vision; here it comes from
the same idea applied to the rendered image, never from the simulator's ball position:

1. **Colour segmentation in chromaticity space.**  Shading (the ball's lit and shadowed sides, a
   dimmer lamp) scales a pixel's R, G and B together, so the chromaticity
   ``(r, g, b) = (R, G, B) / (R + G + B)`` of a surface stays put while its brightness changes.
   Measured in this scene: the orange ball is ``r = 0.70, g = 0.30, b = 0.00`` from its darkest
   rendered pixel (153, 64, 0) to its brightest (249, 104, 0); the nearest other colours are the
   yellow goal (about 0.51, 0.44, 0.05), the green carpet (0.18, 0.59, 0.23), white lines, the
   white and grey keeper and the sky (all about 0.33 each).  The thresholds sit between the ball
   and its nearest neighbour in each coordinate: ``r >= 0.55``, ``g <= 0.40``, ``b <= 0.15``.  Very dark
   pixels (``R + G + B < 60``) are left out: with 8-bit values their chromaticity is mostly
   quantisation noise.
2. **The largest blob.**  Orange pixels are grouped into 8-connected components
   (``scipy.ndimage.label``); the largest one of at least ``min_pixels`` pixels is the ball, so a
   stray orange pixel elsewhere cannot move the estimate.  Its centroid is the ball's image
   position.

No ball in view (or one too small to trust) is ``None``: a defined state of the MDP, not an error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

# Chromaticity thresholds of "orange" (see the module docstring for the measurements behind them).
MIN_RED_CHROMATICITY = 0.55
MAX_GREEN_CHROMATICITY = 0.40
MAX_BLUE_CHROMATICITY = 0.15
MIN_BRIGHTNESS = 60  # R + G + B
MIN_BALL_PIXELS = 2
_EIGHT_CONNECTED = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class BallDetection:
    """Where the ball is in the image.

    Attributes
    ----------
    x, y : float
        Centroid column and row in pixels (pixel ``(c, r)`` covers ``c +- 0.5``, ``r +- 0.5``).
    pixels : int
        Number of pixels of the blob (its apparent size).
    radius : float
        Radius in pixels of a disc of that area.
    touches_border : bool
        True when the blob reaches the image edge (the ball is partly out of view and the centroid
        is pulled toward the inside).
    """

    x: float
    y: float
    pixels: int
    radius: float
    touches_border: bool


def _check_image(image) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] not in (3, 4) or image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"expected an (H, W, 3) RGB image, got an array of shape {image.shape}")
    if image.dtype != np.uint8:
        raise ValueError(f"expected a uint8 RGB image (0-255), got dtype {image.dtype}: convert it first")
    return image[:, :, :3]


def orange_mask(image) -> np.ndarray:
    """Boolean (H, W) mask of the pixels whose chromaticity is the ball's orange."""
    rgb = _check_image(image).astype(np.int32)
    red, green, blue = rgb[:, :, 0], rgb[:, :, 1], rgb[:, :, 2]
    total = red + green + blue
    # Compare r >= t * total instead of dividing, so no floats or divisions by zero are needed.
    return (
        (total >= MIN_BRIGHTNESS)
        & (100 * red >= int(100 * MIN_RED_CHROMATICITY) * total)
        & (100 * green <= int(100 * MAX_GREEN_CHROMATICITY) * total)
        & (100 * blue <= int(100 * MAX_BLUE_CHROMATICITY) * total)
    )


def find_ball(image, min_pixels: int = MIN_BALL_PIXELS) -> BallDetection | None:
    """Find the orange ball in an RGB image, or ``None`` when no ball is in view.

    Parameters
    ----------
    image : array_like, (H, W, 3) uint8
        An RGB camera image (an alpha channel, if present, is ignored).
    min_pixels : int
        Smallest blob accepted as the ball.

    Returns
    -------
    BallDetection or None
    """
    mask = orange_mask(image)
    if not mask.any():
        return None
    labels, n_blobs = ndimage.label(mask, structure=_EIGHT_CONNECTED)
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0  # background
    biggest = int(np.argmax(sizes))
    pixels = int(sizes[biggest])
    if pixels < min_pixels:
        return None
    rows, columns = np.nonzero(labels == biggest)
    height, width = mask.shape
    touches = bool(rows.min() == 0 or columns.min() == 0 or rows.max() == height - 1 or columns.max() == width - 1)
    return BallDetection(
        x=float(columns.mean()), y=float(rows.mean()), pixels=pixels,
        radius=float(np.sqrt(pixels / np.pi)), touches_border=touches,
    )


def ball_image_x(image) -> float | None:
    """The paper's first state feature before binning: the ball's image column, or ``None``."""
    detection = find_ball(image)
    return None if detection is None else detection.x


def mark_ball(image, detection: BallDetection | None, color=(255, 0, 255)) -> np.ndarray:
    """A copy of the image with a cross-hair drawn at the detected ball (for pictures)."""
    marked = np.array(_check_image(image), dtype=np.uint8, copy=True)
    if detection is None:
        return marked
    height, width = marked.shape[:2]
    cx, cy = int(round(detection.x)), int(round(detection.y))
    reach = max(3, int(round(detection.radius)) + 3)
    for d in range(-reach, reach + 1):
        if 0 <= cy < height and 0 <= cx + d < width and abs(d) > detection.radius:
            marked[cy, cx + d] = color
        if 0 <= cx < width and 0 <= cy + d < height and abs(d) > detection.radius:
            marked[cy + d, cx] = color
    return marked
