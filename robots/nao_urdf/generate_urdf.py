"""Write ``nao.urdf``: the 21-DOF RoboCup Nao V3.3 built from primitive shapes.

Every number below is a published fact (see README.md in this folder) or a shape chosen to
match one.  Run ``python robots/nao_urdf/generate_urdf.py`` after changing a number; the
generated ``nao.urdf`` is committed next to this script so nothing has to run before use.
"""

from __future__ import annotations

import math
from pathlib import Path

# --- Link lengths, metres (Aldebaran "Links" page, V3.3) -----------------------------------
NECK_OFFSET_Z = 0.1265
SHOULDER_OFFSET_Y = 0.098
SHOULDER_OFFSET_Z = 0.100
UPPER_ARM_LENGTH = 0.105
ELBOW_OFFSET_Y = 0.015
LOWER_ARM_LENGTH = 0.05595
HAND_OFFSET_X = 0.05775
HAND_OFFSET_Z = 0.01231
HIP_OFFSET_Z = 0.085
HIP_OFFSET_Y = 0.050
THIGH_LENGTH = 0.100
TIBIA_LENGTH = 0.1029
FOOT_HEIGHT = 0.04519

# --- Foot: the Nao's footprint as published (README.md, "foot") ------------------------------
# The sole's outline relative to the ankle, left foot (+y outward; the right foot mirrors it):
# 110 mm ahead of the ankle to 47 mm behind it, 50 mm outward and 38 mm inward, so 157 x 88 mm
# with the foot's middle 6 mm outboard of the ankle.  The front is rounded across the whole width.
FOOT_TOE_X = 0.110  # toe tip ahead of the ankle
FOOT_HEEL_X = -0.047  # heel behind the ankle
FOOT_OUTER_Y = 0.050  # outer edge from the ankle
FOOT_INNER_Y = 0.038  # inner edge from the ankle
FOOT_HALF_WIDTH = (FOOT_OUTER_Y + FOOT_INNER_Y) / 2
FOOT_CENTRE_Y = (FOOT_OUTER_Y - FOOT_INNER_Y) / 2  # the footprint's middle, outboard of the ankle
FOOT_PLATE_HEIGHT = 0.030  # sole plate whose rounded front face meets the ball
# The toe's plan outline: the published footprint's front edge with both front corners rounded
# (vertical cylinders meeting the front and the sides tangentially).  The rounding is not
# published: it lies between a square corner and a half-disc across the whole width (radius = the
# foot's half width, 44 mm); `python -m rldt_course calibrate --identify` measures it from the
# paper's kicks (README.md, "The toe").  Loaded with URDF_USE_IMPLICIT_CYLINDER the corners are
# smooth cylinders; without that flag PyBullet would facet them into 32-sided prisms.
FOOT_TOE_CORNER_RADIUS = 0.010
TOE_CORNER_RADIUS_RANGE = (0.010, FOOT_HALF_WIDTH)

# --- Cameras relative to HeadPitch (V3.x) ---------------------------------------------------
CAMERA_TOP_XYZ = (0.0539, 0.0, 0.0679)
CAMERA_BOTTOM_XYZ = (0.0488, 0.0, 0.02381)
CAMERA_BOTTOM_PITCH = 0.6981  # 40 degrees down

# --- Head shape: a sphere whose surface stays inside both camera origins ------------------
HEAD_RADIUS = 0.058
HEAD_CENTRE = (-0.010, 0.0, 0.062)  # top of the head 0.120 m above HeadPitch

# --- Masses, kg (V3.3 URDF; limbs per side) -------------------------------------------------
MASS = {
    "torso": 1.03948, "Neck": 0.0593, "Head": 0.52065,
    "Pelvis": 0.07117, "Hip": 0.1353, "Thigh": 0.39798, "Tibia": 0.29159,
    "AnklePitch": 0.13892, "foot": 0.16175,
    "Shoulder": 0.06996, "Bicep": 0.12309, "Elbow": 0.05971, "ForeArm": 0.07724, "Hand": 0.16653,
}
FRAME_MASS = 1e-4  # camera / sole frames: explicit and negligible (a link without one gets 1 kg)

# --- Joint limits (rad), efforts (N m), velocities (rad/s) ---------------------------------
LEG_ROLL_MOTOR = (3.348, 4.16174)  # HipYawPitch, HipRoll, AnkleRoll
LEG_PITCH_MOTOR = (3.023, 6.40239)  # HipPitch, KneePitch, AnklePitch
LIMITS = {
    "HeadYaw": (-2.0857, 2.0857), "HeadPitch": (-0.6720, 0.5149),
    "LShoulderPitch": (-2.0857, 2.0857), "RShoulderPitch": (-2.0857, 2.0857),
    "LShoulderRoll": (-0.3142, 1.3265), "RShoulderRoll": (-1.3265, 0.3142),
    "LElbowYaw": (-2.0857, 2.0857), "RElbowYaw": (-2.0857, 2.0857),
    "LElbowRoll": (-1.5446, -0.0349), "RElbowRoll": (0.0349, 1.5446),
    "LHipYawPitch": (-1.14529, 0.740718), "RHipYawPitch": (-1.14529, 0.740718),
    "LHipRoll": (-0.379435, 0.79046), "RHipRoll": (-0.79046, 0.379435),
    "LHipPitch": (-1.53589, 0.48398), "RHipPitch": (-1.53589, 0.48398),
    "LKneePitch": (-0.0923279, 2.11255), "RKneePitch": (-0.0923279, 2.11255),
    "LAnklePitch": (-1.18944, 0.922581), "RAnklePitch": (-1.1863, 0.932006),
    "LAnkleRoll": (-0.397761, 0.768992), "RAnkleRoll": (-0.768992, 0.397761),
}
# Head and arm motors: effort and velocity of Aldebaran's published V3 motor table
# (approximate; see README).
HEAD_ARM_MOTOR = {
    "HeadYaw": (1.547, 8.26797), "HeadPitch": (1.532, 7.19407),
    "ShoulderPitch": (1.329, 8.26797), "ShoulderRoll": (1.7835, 7.19407),
    "ElbowYaw": (1.547, 8.26797), "ElbowRoll": (1.532, 7.19407),
}

COLOURS = {
    "white": (0.92, 0.92, 0.90, 1.0), "grey": (0.45, 0.47, 0.52, 1.0),
    "dark": (0.18, 0.18, 0.22, 1.0), "blue": (0.20, 0.35, 0.75, 1.0),
}


def _fmt(values) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _box_inertia(mass, size):
    x, y, z = size
    return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)


def _cylinder_inertia(mass, radius, length, axis):
    across = mass * (3 * radius * radius + length * length) / 12
    along = mass * radius * radius / 2
    return tuple(along if a == axis else across for a in "xyz")


def _sphere_inertia(mass, radius):
    i = 0.4 * mass * radius * radius
    return (i, i, i)


# Rotations that turn a URDF cylinder (axis z) to lie along x or y.
_CYLINDER_RPY = {"x": (0.0, math.pi / 2, 0.0), "y": (math.pi / 2, 0.0, 0.0), "z": (0.0, 0.0, 0.0)}


def _geometry(shape) -> str:
    kind = shape["kind"]
    if kind == "box":
        return f'<box size="{_fmt(shape["size"])}"/>'
    if kind == "cylinder":
        return f'<cylinder radius="{shape["radius"]:.6g}" length="{shape["length"]:.6g}"/>'
    return f'<sphere radius="{shape["radius"]:.6g}"/>'


def _link(name, mass, com, inertia, shapes=(), colour="white") -> str:
    lines = [f'  <link name="{name}">',
             "    <inertial>",
             f'      <origin xyz="{_fmt(com)}" rpy="0 0 0"/>',
             f'      <mass value="{mass:.6g}"/>',
             f'      <inertia ixx="{inertia[0]:.6g}" ixy="0" ixz="0" iyy="{inertia[1]:.6g}" iyz="0" izz="{inertia[2]:.6g}"/>',
             "    </inertial>"]
    for shape in shapes:
        rpy = _CYLINDER_RPY[shape.get("axis", "z")] if shape["kind"] == "cylinder" else (0, 0, 0)
        origin = f'<origin xyz="{_fmt(shape["xyz"])}" rpy="{_fmt(rpy)}"/>'
        rgba = COLOURS[shape.get("colour", colour)]
        lines += ["    <visual>", f"      {origin}", f"      <geometry>{_geometry(shape)}</geometry>",
                  f'      <material name="{shape.get("colour", colour)}"><color rgba="{_fmt(rgba)}"/></material>',
                  "    </visual>"]
        if shape.get("collide", True):
            lines += ["    <collision>", f"      {origin}", f"      <geometry>{_geometry(shape)}</geometry>",
                      "    </collision>"]
    lines.append("  </link>")
    return "\n".join(lines)


def _frame_link(name) -> str:
    return _link(name, FRAME_MASS, (0, 0, 0), (1e-9, 1e-9, 1e-9))


def _revolute(name, parent, child, xyz, axis, effort, velocity, mimic=None) -> str:
    lower, upper = LIMITS[name]
    mimic_tag = [f'    <mimic joint="{mimic}" multiplier="1" offset="0"/>'] if mimic else []
    return "\n".join([
        f'  <joint name="{name}" type="revolute">',
        f'    <parent link="{parent}"/>', f'    <child link="{child}"/>',
        f'    <origin xyz="{_fmt(xyz)}" rpy="0 0 0"/>', f'    <axis xyz="{_fmt(axis)}"/>',
        f'    <limit lower="{lower:.6g}" upper="{upper:.6g}" effort="{effort:.6g}" velocity="{velocity:.6g}"/>',
        *mimic_tag, "  </joint>"])


def _fixed(name, parent, child, xyz, rpy=(0, 0, 0)) -> str:
    return "\n".join([
        f'  <joint name="{name}" type="fixed">',
        f'    <parent link="{parent}"/>', f'    <child link="{child}"/>',
        f'    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>', "  </joint>"])


def _shaped_link(name, mass, shape, extra_shapes=(), colour="white") -> str:
    """A link whose inertia is that of its main primitive, centred on it."""
    if shape["kind"] == "box":
        inertia = _box_inertia(mass, shape["size"])
    elif shape["kind"] == "cylinder":
        inertia = _cylinder_inertia(mass, shape["radius"], shape["length"], shape.get("axis", "z"))
    else:
        inertia = _sphere_inertia(mass, shape["radius"])
    return _link(name, mass, shape["xyz"], inertia, (shape, *extra_shapes), colour)


def _head() -> list[str]:
    parts = []
    neck = {"kind": "cylinder", "radius": 0.02, "length": 0.02, "xyz": (0, 0, -0.006), "colour": "grey"}
    parts.append(_shaped_link("Neck", MASS["Neck"], neck))
    head = {"kind": "sphere", "radius": HEAD_RADIUS, "xyz": HEAD_CENTRE}
    eyes = {"kind": "box", "size": (0.01, 0.07, 0.018), "xyz": (0.041, 0, 0.083), "colour": "dark",
            "collide": False}
    parts.append(_shaped_link("Head", MASS["Head"], head, (eyes,)))
    parts.append(_revolute("HeadYaw", "torso", "Neck", (0, 0, NECK_OFFSET_Z), (0, 0, 1),
                           *HEAD_ARM_MOTOR["HeadYaw"]))
    parts.append(_revolute("HeadPitch", "Neck", "Head", (0, 0, 0), (0, 1, 0), *HEAD_ARM_MOTOR["HeadPitch"]))
    parts.append(_frame_link("CameraTop_frame"))
    parts.append(_fixed("CameraTop_sensor", "Head", "CameraTop_frame", CAMERA_TOP_XYZ))
    parts.append(_frame_link("CameraBottom_frame"))
    parts.append(_fixed("CameraBottom_sensor", "Head", "CameraBottom_frame", CAMERA_BOTTOM_XYZ,
                        (0, CAMERA_BOTTOM_PITCH, 0)))
    return parts


def _arm(side: str) -> list[str]:
    s = 1.0 if side == "L" else -1.0
    parts = []
    shoulder = {"kind": "sphere", "radius": 0.028, "xyz": (0, 0, 0), "colour": "grey"}
    parts.append(_shaped_link(f"{side}Shoulder", MASS["Shoulder"], shoulder))
    bicep = {"kind": "cylinder", "axis": "x", "radius": 0.026, "length": UPPER_ARM_LENGTH - 0.03,
             "xyz": (UPPER_ARM_LENGTH / 2, s * ELBOW_OFFSET_Y / 2, 0)}
    parts.append(_shaped_link(f"{side}Bicep", MASS["Bicep"], bicep))
    elbow = {"kind": "sphere", "radius": 0.018, "xyz": (0, 0, 0), "colour": "grey"}
    parts.append(_shaped_link(f"{side}Elbow", MASS["Elbow"], elbow))
    forearm = {"kind": "cylinder", "axis": "x", "radius": 0.022, "length": LOWER_ARM_LENGTH - 0.015,
               "xyz": (LOWER_ARM_LENGTH / 2 + 0.005, 0, 0)}
    parts.append(_shaped_link(f"{side}ForeArm", MASS["ForeArm"], forearm))
    hand = {"kind": "box", "size": (HAND_OFFSET_X, 0.035, 0.03), "xyz": (HAND_OFFSET_X / 2, 0, HAND_OFFSET_Z / 2),
            "colour": "grey"}
    parts.append(_shaped_link(f"{side}Hand", MASS["Hand"], hand))
    parts.append(_revolute(f"{side}ShoulderPitch", "torso", f"{side}Shoulder",
                           (0, s * SHOULDER_OFFSET_Y, SHOULDER_OFFSET_Z), (0, 1, 0), *HEAD_ARM_MOTOR["ShoulderPitch"]))
    parts.append(_revolute(f"{side}ShoulderRoll", f"{side}Shoulder", f"{side}Bicep", (0, 0, 0), (0, 0, 1),
                           *HEAD_ARM_MOTOR["ShoulderRoll"]))
    parts.append(_revolute(f"{side}ElbowYaw", f"{side}Bicep", f"{side}Elbow",
                           (UPPER_ARM_LENGTH, s * ELBOW_OFFSET_Y, 0), (1, 0, 0), *HEAD_ARM_MOTOR["ElbowYaw"]))
    parts.append(_revolute(f"{side}ElbowRoll", f"{side}Elbow", f"{side}ForeArm", (0, 0, 0), (0, 0, 1),
                           *HEAD_ARM_MOTOR["ElbowRoll"]))
    parts.append(_fixed(f"{side}Wrist", f"{side}ForeArm", f"{side}Hand", (LOWER_ARM_LENGTH, 0, 0)))
    return parts


def _toe(centre_y: float, plate_z: float, corner: float) -> list[dict]:
    """The sole plate's shapes: a box from the heel to the corners' centres, a front box between the corners, the corners."""
    if not TOE_CORNER_RADIUS_RANGE[0] - 1e-12 <= corner <= TOE_CORNER_RADIUS_RANGE[1] + 1e-12:
        raise ValueError(f"toe corner radius {corner} m is outside {TOE_CORNER_RADIUS_RANGE} m")
    corner_x = FOOT_TOE_X - corner
    flat = FOOT_HALF_WIDTH - corner  # half width of the toe's straight front edge
    shapes = [{"kind": "box", "size": (corner_x - FOOT_HEEL_X, 2 * FOOT_HALF_WIDTH, FOOT_PLATE_HEIGHT),
               "xyz": ((corner_x + FOOT_HEEL_X) / 2, centre_y, plate_z), "colour": "white"}]
    if flat > 1e-6:
        shapes.append({"kind": "box", "size": (corner, 2 * flat, FOOT_PLATE_HEIGHT),
                       "xyz": (corner_x + corner / 2, centre_y, plate_z), "colour": "white"})
        sides = (centre_y - flat, centre_y + flat)
    else:
        sides = (centre_y,)  # a half-disc across the whole width
    shapes += [{"kind": "cylinder", "radius": corner, "length": FOOT_PLATE_HEIGHT, "xyz": (corner_x, y, plate_z),
                "colour": "white"} for y in sides]
    return shapes


def _leg(side: str, toe_corner_radius: float = FOOT_TOE_CORNER_RADIUS) -> list[str]:
    s = 1.0 if side == "L" else -1.0
    parts = []
    pelvis = {"kind": "sphere", "radius": 0.018, "xyz": (0, 0, 0.0), "colour": "grey", "collide": False}
    parts.append(_shaped_link(f"{side}Pelvis", MASS["Pelvis"], pelvis))
    hip = {"kind": "cylinder", "axis": "x", "radius": 0.022, "length": 0.05, "xyz": (0, 0, 0), "colour": "grey",
           "collide": False}
    parts.append(_shaped_link(f"{side}Hip", MASS["Hip"], hip))
    thigh = {"kind": "cylinder", "radius": 0.03, "length": THIGH_LENGTH - 0.03, "xyz": (0, 0, -THIGH_LENGTH / 2)}
    parts.append(_shaped_link(f"{side}Thigh", MASS["Thigh"], thigh))
    tibia = {"kind": "cylinder", "radius": 0.027, "length": TIBIA_LENGTH - 0.025, "xyz": (0, 0, -TIBIA_LENGTH / 2)}
    knee = {"kind": "sphere", "radius": 0.026, "xyz": (0, 0, 0), "colour": "grey", "collide": False}
    parts.append(_shaped_link(f"{side}Tibia", MASS["Tibia"], tibia, (knee,)))
    ankle = {"kind": "cylinder", "axis": "x", "radius": 0.02, "length": 0.04, "xyz": (0, 0, 0), "colour": "grey",
             "collide": False}
    parts.append(_shaped_link(f"{side}AnklePitch", MASS["AnklePitch"], ankle))
    # The foot: the sole plate with its rounded toe, and a block under the ankle.
    plate_z = -FOOT_HEIGHT + FOOT_PLATE_HEIGHT / 2
    centre_y = s * FOOT_CENTRE_Y  # outboard: +y on the left foot, -y on the right
    block_height = FOOT_HEIGHT - FOOT_PLATE_HEIGHT - 0.005
    block = {"kind": "box", "size": (0.07, 0.06, block_height),
             "xyz": (0.0, 0, -FOOT_HEIGHT + FOOT_PLATE_HEIGHT + block_height / 2), "colour": "grey"}
    foot_centre = ((FOOT_TOE_X + FOOT_HEEL_X) / 2, centre_y, -FOOT_HEIGHT + FOOT_PLATE_HEIGHT / 2)
    foot_size = (FOOT_TOE_X - FOOT_HEEL_X, 2 * FOOT_HALF_WIDTH, FOOT_HEIGHT)
    parts.append(_link(f"{side}Foot", MASS["foot"], foot_centre, _box_inertia(MASS["foot"], foot_size),
                       (*_toe(centre_y, plate_z, toe_corner_radius), block)))
    # The sole frame: centre of the foot on its sole (what the foot shift is measured from).
    parts.append(_frame_link(f"{side}Sole_frame"))
    hip_yaw_axis = (0, 0.7071068, -0.7071068) if side == "L" else (0, 0.7071068, 0.7071068)
    parts.append(_revolute(f"{side}HipYawPitch", "torso", f"{side}Pelvis", (0, s * HIP_OFFSET_Y, -HIP_OFFSET_Z),
                           hip_yaw_axis, *LEG_ROLL_MOTOR,
                           # One motor drives both hip yaw-pitch joints: the right one mirrors the left.
                           mimic="LHipYawPitch" if side == "R" else None))
    parts.append(_revolute(f"{side}HipRoll", f"{side}Pelvis", f"{side}Hip", (0, 0, 0), (1, 0, 0), *LEG_ROLL_MOTOR))
    parts.append(_revolute(f"{side}HipPitch", f"{side}Hip", f"{side}Thigh", (0, 0, 0), (0, 1, 0), *LEG_PITCH_MOTOR))
    parts.append(_revolute(f"{side}KneePitch", f"{side}Thigh", f"{side}Tibia", (0, 0, -THIGH_LENGTH), (0, 1, 0),
                           *LEG_PITCH_MOTOR))
    parts.append(_revolute(f"{side}AnklePitch", f"{side}Tibia", f"{side}AnklePitch", (0, 0, -TIBIA_LENGTH),
                           (0, 1, 0), *LEG_PITCH_MOTOR))
    parts.append(_revolute(f"{side}AnkleRoll", f"{side}AnklePitch", f"{side}Foot", (0, 0, 0), (1, 0, 0),
                           *LEG_ROLL_MOTOR))
    parts.append(_fixed(f"{side}Sole", f"{side}Foot", f"{side}Sole_frame",
                        ((FOOT_TOE_X + FOOT_HEEL_X) / 2, s * FOOT_CENTRE_Y, -FOOT_HEIGHT)))
    return parts


def build_urdf(toe_corner_radius: float = FOOT_TOE_CORNER_RADIUS) -> str:
    """The URDF text of the whole robot (``toe_corner_radius``: the rounding of the toe's front corners, m)."""
    torso_shape = {"kind": "box", "size": (0.085, 0.13, 0.17), "xyz": (-0.005, 0, 0.030)}
    chest = {"kind": "box", "size": (0.005, 0.06, 0.05), "xyz": (0.038, 0, 0.06), "colour": "blue", "collide": False}
    parts = ['<?xml version="1.0"?>',
             "<!-- Generated by generate_urdf.py: the 21-DOF RoboCup Nao V3.3 in primitive shapes. -->",
             '<robot name="nao_v33_primitive">',
             _shaped_link("torso", MASS["torso"], torso_shape, (chest,))]
    parts += _head()
    for side in ("L", "R"):
        parts += _arm(side)
    for side in ("L", "R"):
        parts += _leg(side, toe_corner_radius)
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


if __name__ == "__main__":
    path = Path(__file__).with_name("nao.urdf")
    path.write_text(build_urdf())
    print(f"wrote {path}")
