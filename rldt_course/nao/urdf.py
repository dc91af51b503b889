"""Where the project's Nao V3.3 URDF lives, which joints it has, and a check that it is sound.

The model itself is ``robots/nao_urdf/nao.urdf`` (written by ``robots/nao_urdf/generate_urdf.py``
from the numbers in NAO_FACTS.md; its README says where each number comes from).  The RoboCup
Nao has 21 motors: ``LHipYawPitch`` is one motor that drives both hip yaw-pitch joints, so the
URDF's ``RHipYawPitch`` is a mimic joint that the kick engine keeps equal to the left one.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

# The 21 motors of the RoboCup Nao V3.3 (Aldebaran's names).
HEAD_JOINTS = ("HeadYaw", "HeadPitch")
ARM_JOINTS = tuple(f"{side}{name}" for side in "LR" for name in ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll"))
LEFT_LEG_JOINTS = ("LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll")
RIGHT_LEG_JOINTS = ("RHipRoll", "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll")
ACTUATED_JOINTS = HEAD_JOINTS + ARM_JOINTS + LEFT_LEG_JOINTS + RIGHT_LEG_JOINTS
# Joints without a motor of their own: name -> (the motor's joint, multiplier).
MIMIC_JOINTS = {"RHipYawPitch": ("LHipYawPitch", 1.0)}

# Frames the rest of the package looks up by name.
CAMERA_BOTTOM_LINK = "CameraBottom_frame"
CAMERA_TOP_LINK = "CameraTop_frame"
TORSO_LINK = "torso"
LEFT_SOLE_LINK = "LSole_frame"
RIGHT_SOLE_LINK = "RSole_frame"
REQUIRED_LINKS = (TORSO_LINK, "Head", CAMERA_BOTTOM_LINK, CAMERA_TOP_LINK, LEFT_SOLE_LINK, RIGHT_SOLE_LINK,
                  "LFoot", "RFoot")

# Environment variable that points at another URDF (e.g. a modified copy for an experiment).
URDF_ENV_VARIABLE = "RLDT_NAO_URDF"
# robots/nao_urdf/ of a checkout is the source, used whenever it is there; an installed wheel has no
# robots/ folder and carries a copy as package data instead (copied by setup.py when the wheel is
# built, never committed, so it cannot drift from the source).
CHECKOUT_URDF = Path(__file__).resolve().parents[2] / "robots" / "nao_urdf" / "nao.urdf"
PACKAGED_URDF = Path(__file__).resolve().parents[1] / "data" / "nao_urdf" / "nao.urdf"
_DEFAULT_URDF = CHECKOUT_URDF if CHECKOUT_URDF.is_file() else PACKAGED_URDF


def urdf_path(path: str | os.PathLike | None = None) -> Path:
    """The Nao URDF to load: ``path`` if given, else ``$RLDT_NAO_URDF``, else ``robots/nao_urdf/nao.urdf``
    (in an installed wheel: its copy ``rldt_course/data/nao_urdf/nao.urdf``).

    Raises
    ------
    FileNotFoundError
        If the file does not exist (the message says how to point at the right one).
    """
    if path is None:
        path = os.environ.get(URDF_ENV_VARIABLE) or _DEFAULT_URDF
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"Nao URDF {path} does not exist: pass urdf_path= the robots/nao_urdf/nao.urdf of a rldt-course "
            f"checkout, set ${URDF_ENV_VARIABLE}, or regenerate it with `python robots/nao_urdf/generate_urdf.py`"
        )
    return path


def validate_urdf(path: str | os.PathLike | None = None) -> Path:
    """Check that a URDF is the Nao this package drives, before PyBullet sees it.

    Checks that it parses as XML, has a ``<robot>`` root, every link has an explicit
    ``<inertial>`` with a positive mass (PyBullet silently gives a link without one 1 kg), the
    21 motors and the mimic joint are revolute with limits, efforts and velocities, and the
    camera, torso and sole frames exist.

    Returns
    -------
    pathlib.Path
        The checked file.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    ValueError
        The file is not a usable Nao URDF (the message names the first problem found).
    """
    path = urdf_path(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as error:
        raise ValueError(f"Nao URDF {path} is not valid XML ({error}): regenerate it with "
                         "`python robots/nao_urdf/generate_urdf.py`") from error
    if root.tag != "robot":
        raise ValueError(f"Nao URDF {path} has root <{root.tag}>, expected <robot>")
    links = {}
    for link in root.findall("link"):
        name = link.get("name")
        mass = link.find("inertial/mass")
        if link.find("inertial/inertia") is None or mass is None:
            raise ValueError(f"link {name!r} in {path} has no <inertial> with mass and inertia: PyBullet would "
                             "give it 1 kg; add an explicit inertial")
        try:
            value = float(mass.get("value"))
        except (TypeError, ValueError):
            raise ValueError(f"link {name!r} in {path} has mass {mass.get('value')!r}, not a number") from None
        if not value > 0:
            raise ValueError(f"link {name!r} in {path} has mass {value}; every link needs a positive mass")
        links[name] = value
    missing_links = [name for name in REQUIRED_LINKS if name not in links]
    if missing_links:
        raise ValueError(f"Nao URDF {path} lacks the links {missing_links}")
    joints = {joint.get("name"): joint for joint in root.findall("joint")}
    for name in (*ACTUATED_JOINTS, *MIMIC_JOINTS):
        joint = joints.get(name)
        if joint is None:
            raise ValueError(f"Nao URDF {path} lacks the joint {name!r} (the 21-DOF RoboCup Nao has it)")
        if joint.get("type") != "revolute":
            raise ValueError(f"joint {name!r} in {path} is {joint.get('type')!r}, expected revolute")
        limit = joint.find("limit")
        if limit is None or any(limit.get(key) is None for key in ("lower", "upper", "effort", "velocity")):
            raise ValueError(f"joint {name!r} in {path} needs <limit lower upper effort velocity>: the motors "
                             "are driven within them")
    return path


def total_mass(path: str | os.PathLike | None = None) -> float:
    """The sum of the URDF's link masses, kg."""
    root = ET.parse(urdf_path(path)).getroot()
    return sum(float(link.find("inertial/mass").get("value")) for link in root.findall("link"))


def joint_limits(path: str | os.PathLike | None = None) -> dict[str, tuple[float, float, float, float]]:
    """``{joint: (lower, upper, effort, velocity)}`` of every revolute joint, as written in the URDF."""
    root = ET.parse(urdf_path(path)).getroot()
    limits = {}
    for joint in root.findall("joint"):
        if joint.get("type") == "revolute":
            limit = joint.find("limit")
            limits[joint.get("name")] = tuple(float(limit.get(key)) for key in ("lower", "upper", "effort", "velocity"))
    return limits


def joint_indices(client_id: int, body_id: int) -> dict[str, int]:
    """``{joint name: PyBullet joint index}`` of a loaded body."""
    import pybullet as p

    return {p.getJointInfo(body_id, j, physicsClientId=client_id)[1].decode(): j
            for j in range(p.getNumJoints(body_id, physicsClientId=client_id))}


def link_indices(client_id: int, body_id: int) -> dict[str, int]:
    """``{link name: PyBullet link index}`` of a loaded body (the base link is -1)."""
    import pybullet as p

    links = {p.getBodyInfo(body_id, physicsClientId=client_id)[0].decode(): -1}
    for j in range(p.getNumJoints(body_id, physicsClientId=client_id)):
        links[p.getJointInfo(body_id, j, physicsClientId=client_id)[12].decode()] = j
    return links
