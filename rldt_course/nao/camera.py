"""The Nao's head camera, rendered off-screen, and a spectator's view of the penalty kick.

Section V: the robot stands "looking down at the ball"; the first state feature is the ball's x
coordinate in its camera image.  The V3 Nao has two cameras; the bottom one points 40 degrees down
and is the one that sees a ball at the robot's feet.  Both sit in the head, so we read the camera
link's world pose from PyBullet and render what it sees with the software TinyRenderer (the
machine has no display; NAO_FACTS.md: about 5 ms a frame at 160x120).

Camera frame convention (Aldebaran's, used by robots/nao_urdf/nao.urdf): the camera looks along
its link's +x axis, +z is "up" in the image and +y is the image's left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

# OV7670 on the Nao V3 (NAO_FACTS.md): 58 deg diagonal = 47.8 deg horizontal x 36.8 deg vertical.
HORIZONTAL_FOV_DEG = 47.8
VERTICAL_FOV_DEG = 36.8
DEFAULT_WIDTH = 160  # Webots' Nao default, and what RoboCup code of the time used
DEFAULT_HEIGHT = 120
NEAR_M = 0.01
FAR_M = 8.0
# The eye sits this far in front of the camera link origin along the optical axis, so it is never
# inside the head's collision sphere (TinyRenderer can hang when the eye is on geometry).
EYE_OFFSET_M = 0.002
LIGHT_DIRECTION = (0.4, 0.3, 1.0)  # light from above, a little from the kicker's side


@dataclass(frozen=True)
class CameraView:
    """One rendered camera pose: PyBullet's view and projection matrices and the image size."""

    view_matrix: tuple[float, ...]
    projection_matrix: tuple[float, ...]
    width: int
    height: int

    def project(self, point) -> tuple[float, float] | None:
        """Pixel coordinates (column, row) of a world point, in the same units as image indices.

        The convention is TinyRenderer's, measured: it samples pixel column ``c`` at ``c`` in window
        coordinates and flips rows from OpenGL's bottom-up order, so the centroid of the pixels
        showing a small object lands on the value returned here.  ``None`` when the point is
        behind the camera.
        """
        view = np.asarray(self.view_matrix, dtype=float).reshape(4, 4).T  # PyBullet is column-major
        projection = np.asarray(self.projection_matrix, dtype=float).reshape(4, 4).T
        clip = projection @ view @ np.array([*np.asarray(point, dtype=float)[:3], 1.0])
        if clip[3] <= 0:
            return None
        x_ndc, y_ndc = clip[0] / clip[3], clip[1] / clip[3]
        column = (x_ndc + 1.0) / 2.0 * self.width
        row = (1.0 - y_ndc) / 2.0 * self.height - 1.0
        return float(column), float(row)


def _check_size(width: int, height: int) -> None:
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 8 <= value <= 1280:
            raise ValueError(f"camera {name} {value!r} must be an integer number of pixels in 8..1280")


def head_camera_view(client_id: int, body_id: int, link_index: int, width: int = DEFAULT_WIDTH,
                     height: int = DEFAULT_HEIGHT, vertical_fov_deg: float = VERTICAL_FOV_DEG) -> CameraView:
    """The view of a camera link of a robot, from the link's current world pose.

    Parameters
    ----------
    client_id, body_id, link_index : int
        PyBullet client, the robot's body id and the camera link (e.g. ``CameraBottom_frame``).
    width, height : int
        Image size in pixels (the Nao's 4:3; the horizontal field of view follows from the aspect).
    vertical_fov_deg : float
        Vertical field of view (NAO_FACTS.md: 36.8 deg).
    """
    _check_size(width, height)
    state = p.getLinkState(body_id, link_index, computeForwardKinematics=True, physicsClientId=client_id)
    position, orientation = np.asarray(state[4]), state[5]  # the URDF link frame
    rotation = np.asarray(p.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    forward, up = rotation[:, 0], rotation[:, 2]
    eye = position + EYE_OFFSET_M * forward
    view = p.computeViewMatrix(eye.tolist(), (eye + forward).tolist(), up.tolist(), physicsClientId=client_id)
    projection = p.computeProjectionMatrixFOV(vertical_fov_deg, width / height, NEAR_M, FAR_M,
                                              physicsClientId=client_id)
    return CameraView(tuple(view), tuple(projection), int(width), int(height))


def render(client_id: int, view: CameraView) -> np.ndarray:
    """Render a view with TinyRenderer: an (H, W, 3) uint8 RGB image."""
    _, _, rgba, _, _ = p.getCameraImage(
        view.width, view.height, view.view_matrix, view.projection_matrix,
        renderer=p.ER_TINY_RENDERER, flags=p.ER_NO_SEGMENTATION_MASK,
        lightDirection=LIGHT_DIRECTION, shadow=0, physicsClientId=client_id,
    )
    image = np.asarray(rgba, dtype=np.uint8).reshape(view.height, view.width, 4)
    return np.ascontiguousarray(image[:, :, :3])


def head_camera_image(client_id: int, body_id: int, link_index: int, width: int = DEFAULT_WIDTH,
                      height: int = DEFAULT_HEIGHT, vertical_fov_deg: float = VERTICAL_FOV_DEG) -> np.ndarray:
    """What the robot's camera sees now: an (H, W, 3) uint8 RGB image (see :func:`head_camera_view`)."""
    return render(client_id, head_camera_view(client_id, body_id, link_index, width, height, vertical_fov_deg))


# A spectator at the kicker's left, a little behind it, looking past the ball at the goal (like the
# paper's Fig. 3): robot, ball, keeper and goal in one picture.
SPECTATOR_EYE = (-0.55, 0.9, 0.6)
SPECTATOR_TARGET = (0.7, -0.12, 0.14)


def third_person_view(width: int = 320, height: int = 240, eye=SPECTATOR_EYE, target=SPECTATOR_TARGET,
                      vertical_fov_deg: float = 50.0) -> CameraView:
    """A fixed spectator camera for ``render_mode="rgb_array"`` and the notebooks' pictures."""
    _check_size(width, height)
    view = p.computeViewMatrix(list(eye), list(target), [0.0, 0.0, 1.0])
    projection = p.computeProjectionMatrixFOV(vertical_fov_deg, width / height, 0.05, 20.0)
    return CameraView(tuple(view), tuple(projection), int(width), int(height))


def third_person_image(client_id: int, width: int = 320, height: int = 240, eye=SPECTATOR_EYE,
                       target=SPECTATOR_TARGET) -> np.ndarray:
    """The spectator's picture of the scene: an (H, W, 3) uint8 RGB image."""
    return render(client_id, third_person_view(width, height, eye, target))


def horizontal_fov_deg(width: int, height: int, vertical_fov_deg: float = VERTICAL_FOV_DEG) -> float:
    """The horizontal field of view that a vertical FOV and an image aspect imply (47.8 deg at 4:3)."""
    half = math.atan(math.tan(math.radians(vertical_fov_deg) / 2) * width / height)
    return math.degrees(2 * half)
