"""The Nao V3.3 URDF (robots/nao_urdf/nao.urdf): it loads, and its numbers are NAO_FACTS.md's."""

from __future__ import annotations

import math
import shutil
import xml.etree.ElementTree as ET

import numpy as np
import pybullet as p
import pytest

from rldt_course.nao import urdf as nao_urdf

# NAO_FACTS.md, leg joint limits (rad), as published for the V3.2-V5 URDFs.
LEG_LIMITS = {
    "HipYawPitch": (-1.14529, 0.740718),
    "LHipRoll": (-0.379435, 0.79046), "RHipRoll": (-0.79046, 0.379435),
    "HipPitch": (-1.53589, 0.48398),
    "KneePitch": (-0.0923279, 2.11255),
    "LAnklePitch": (-1.18944, 0.922581), "RAnklePitch": (-1.1863, 0.932006),
    "LAnkleRoll": (-0.397761, 0.768992), "RAnkleRoll": (-0.768992, 0.397761),
}
ROLL_MOTOR = (3.348, 4.16174)  # HipYawPitch, HipRoll, AnkleRoll: effort N m, velocity rad/s
PITCH_MOTOR = (3.023, 6.40239)  # HipPitch, KneePitch, AnklePitch
TOTAL_MASS_KG = 4.996  # Aldebaran, V3.3 (the V3.3 URDF sums to 5.006)
MASS_TOLERANCE_KG = 0.02


@pytest.fixture(scope="module")
def loaded():
    cid = p.connect(p.DIRECT)
    body = p.loadURDF(str(nao_urdf.urdf_path()), (0, 0, 1), physicsClientId=cid)
    yield cid, body
    p.disconnect(cid)


def test_urdf_validates_and_loads(loaded):
    assert nao_urdf.validate_urdf() == nao_urdf.urdf_path()
    cid, body = loaded
    assert body >= 0
    assert p.getBodyInfo(body, physicsClientId=cid)[0].decode() == nao_urdf.TORSO_LINK


def test_21_actuated_joints_by_name(loaded):
    cid, body = loaded
    revolute = {name for name, j in nao_urdf.joint_indices(cid, body).items()
                if p.getJointInfo(body, j, physicsClientId=cid)[2] == p.JOINT_REVOLUTE}
    assert len(nao_urdf.ACTUATED_JOINTS) == 21
    assert len(set(nao_urdf.ACTUATED_JOINTS)) == 21
    # The 21 motors plus RHipYawPitch, which the one LHipYawPitch motor drives as well.
    assert revolute == set(nao_urdf.ACTUATED_JOINTS) | {"RHipYawPitch"}
    mimic = ET.parse(nao_urdf.urdf_path()).getroot().find("joint[@name='RHipYawPitch']/mimic")
    assert mimic is not None and mimic.get("joint") == "LHipYawPitch" and float(mimic.get("multiplier")) == 1.0


def test_masses_add_up_and_every_link_has_its_own(loaded):
    cid, body = loaded
    masses = [p.getDynamicsInfo(body, link, physicsClientId=cid)[0]
              for link in range(-1, p.getNumJoints(body, physicsClientId=cid))]
    assert abs(sum(masses) - TOTAL_MASS_KG) < MASS_TOLERANCE_KG
    assert abs(nao_urdf.total_mass() - sum(masses)) < 1e-9
    # No link was given PyBullet's silent 1 kg default: the heaviest is the torso, 1.04 kg.
    assert max(masses) == pytest.approx(1.03948)
    assert min(masses) > 0


def test_joint_limits_efforts_and_velocities_are_nao_facts():
    limits = nao_urdf.joint_limits()
    for side in "LR":
        for joint, (lower, upper) in LEG_LIMITS.items():
            name = joint if joint[0] in "LR" and joint[1].isupper() else side + joint
            if name[0] != side:
                continue
            assert limits[name][:2] == pytest.approx((lower, upper), abs=1e-6), name
        for joint in ("HipYawPitch", "HipRoll", "AnkleRoll"):
            assert limits[side + joint][2:] == pytest.approx(ROLL_MOTOR, abs=1e-6)
        for joint in ("HipPitch", "KneePitch", "AnklePitch"):
            assert limits[side + joint][2:] == pytest.approx(PITCH_MOTOR, abs=1e-6)
    assert limits["HeadPitch"][:2] == pytest.approx((-0.6720, 0.5149))


def test_hip_yaw_pitch_axes_and_camera_frames(loaded):
    cid, body = loaded
    joints = nao_urdf.joint_indices(cid, body)
    left = p.getJointInfo(body, joints["LHipYawPitch"], physicsClientId=cid)[13]
    right = p.getJointInfo(body, joints["RHipYawPitch"], physicsClientId=cid)[13]
    assert left == pytest.approx((0, math.sqrt(0.5), -math.sqrt(0.5)), abs=1e-6)
    assert right == pytest.approx((0, math.sqrt(0.5), math.sqrt(0.5)), abs=1e-6)
    # Camera frames relative to HeadPitch (NAO_FACTS.md), with the bottom one tilted 40 degrees down.
    for joint in range(p.getNumJoints(body, physicsClientId=cid)):
        p.resetJointState(body, joint, 0.0, physicsClientId=cid)
    links = nao_urdf.link_indices(cid, body)
    head = p.getLinkState(body, links["Head"], computeForwardKinematics=True, physicsClientId=cid)
    for name, xyz, pitch in ((nao_urdf.CAMERA_TOP_LINK, (0.0539, 0, 0.0679), 0.0),
                             (nao_urdf.CAMERA_BOTTOM_LINK, (0.0488, 0, 0.02381), 0.6981)):
        state = p.getLinkState(body, links[name], computeForwardKinematics=True, physicsClientId=cid)
        relative = np.asarray(state[4]) - np.asarray(head[4])
        assert relative == pytest.approx(xyz, abs=1e-6)
        assert p.getEulerFromQuaternion(state[5])[1] == pytest.approx(pitch, abs=1e-4)
        assert p.getDynamicsInfo(body, links[name], physicsClientId=cid)[0] < 1e-3  # explicit, negligible


def test_standing_height_and_foot_size(loaded):
    cid, body = loaded
    for joint in range(p.getNumJoints(body, physicsClientId=cid)):
        p.resetJointState(body, joint, 0.0, physicsClientId=cid)
    p.resetBasePositionAndOrientation(body, (0, 0, 1), (0, 0, 0, 1), physicsClientId=cid)
    links = nao_urdf.link_indices(cid, body)
    sole = p.getLinkState(body, links[nao_urdf.LEFT_SOLE_LINK], computeForwardKinematics=True,
                          physicsClientId=cid)[4][2]
    head_top = p.getAABB(body, links["Head"], physicsClientId=cid)[1][2] - 0.002  # less the AABB margin
    assert head_top - sole == pytest.approx(0.58, abs=0.01)  # Nao V3.3 stands about 0.58 m tall
    low, high = p.getAABB(body, links["LFoot"], physicsClientId=cid)
    margin = 0.002  # Bullet pads each axis-aligned box by its collision margin on both sides
    assert high[0] - low[0] - 2 * margin == pytest.approx(0.157, abs=1e-3)  # the published footprint
    assert high[1] - low[1] - 2 * margin == pytest.approx(0.088, abs=3e-3)  # the toe cylinder pads a little more


def test_the_foot_is_the_published_footprint_with_rounded_toe_corners():
    """110 mm ahead of the ankle to 47 mm behind, 50 mm outward and 38 mm inward; corners rounded by cylinders."""
    root = ET.parse(nao_urdf.urdf_path()).getroot()
    for side, outward in (("L", 1.0), ("R", -1.0)):
        shapes = []
        for collision in root.findall(f"link[@name='{side}Foot']/collision"):
            xyz = np.array([float(v) for v in collision.find("origin").get("xyz").split()])
            shapes.append((collision.find("geometry")[0], xyz))
        xs, ys = [], []
        corners = []
        for geometry, xyz in shapes:
            if geometry.tag == "box":
                size = np.array([float(v) for v in geometry.get("size").split()])
                xs += [xyz[0] - size[0] / 2, xyz[0] + size[0] / 2]
                ys += [xyz[1] - size[1] / 2, xyz[1] + size[1] / 2]
            elif geometry.tag == "cylinder":
                radius = float(geometry.get("radius"))
                corners.append((xyz, radius))
                xs.append(xyz[0] + radius)
                ys += [xyz[1] - radius, xyz[1] + radius]
        assert max(xs) == pytest.approx(0.110) and min(xs) == pytest.approx(-0.047)
        assert outward * max(outward * y for y in ys) == pytest.approx(0.050 * outward)
        assert outward * min(outward * y for y in ys) == pytest.approx(-0.038 * outward)
        # Two corner cylinders, tangent to the straight front (x = 0.110) and to each side.
        assert len(corners) == 2
        for xyz, radius in corners:
            assert xyz[0] + radius == pytest.approx(0.110)
        outer = max(corners, key=lambda c: outward * c[0][1])
        assert outward * (outer[0][1] + outward * outer[1]) == pytest.approx(0.050)


CORNER_DEGREES = np.arange(-40.0, -4.0, 0.5)  # around the left toe's inner corner, from the front toward the side


def _corner_normals(flags):
    """Directions (deg) of the contact normal where a ball touches the left toe's inner corner at CORNER_DEGREES."""
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(nao_urdf.urdf_path()), (0, 0, 1), useFixedBase=True, flags=flags, physicsClientId=cid)
        foot = nao_urdf.link_indices(cid, body)["LFoot"]
        ball_shape = p.createCollisionShape(p.GEOM_SPHERE, radius=0.0325, physicsClientId=cid)
        ball = p.createMultiBody(0.0, ball_shape, -1, (1, 1, 1), physicsClientId=cid)
        position, orientation = p.getLinkState(body, foot, physicsClientId=cid)[4:6]
        # The inner corner's axis (the left foot's inner side is -y), in the world.
        centre, _ = p.multiplyTransforms(position, orientation, (0.100, -0.028, -0.030), (0, 0, 0, 1))
        angles = []
        for degrees in CORNER_DEGREES:
            a = np.radians(degrees)
            place = np.array(centre) + (0.010 + 0.0325 + 0.001) * np.array([np.cos(a), np.sin(a), 0.0])
            p.resetBasePositionAndOrientation(ball, place.tolist(), (0, 0, 0, 1), physicsClientId=cid)
            points = p.getClosestPoints(ball, body, 0.01, linkIndexB=foot, physicsClientId=cid)
            normal = min(points, key=lambda q: q[8])[7]  # contact normal on B, pointing from B to A
            angles.append(np.degrees(np.arctan2(normal[1], normal[0])))
        return np.asarray(angles)
    finally:
        p.disconnect(cid)


def test_the_toe_corners_collide_as_smooth_cylinders():
    """Loaded as the robot loads it (implicit cylinders) the normal points exactly away from the corner's axis.

    PyBullet's default turns a URDF cylinder into a prism, whose normal lags and leads the true
    one by more than a degree, facet by facet: the ball's heading would step with the leg.
    """
    smooth = _corner_normals(p.URDF_USE_IMPLICIT_CYLINDER)
    faceted = _corner_normals(0)
    assert np.max(np.abs(smooth - CORNER_DEGREES)) < 0.05
    assert np.max(np.abs(faceted - CORNER_DEGREES)) > 0.8


def test_generator_reproduces_the_committed_urdf():
    import importlib.util

    spec = importlib.util.spec_from_file_location("generate_urdf", nao_urdf.urdf_path().with_name("generate_urdf.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.build_urdf() == nao_urdf.urdf_path().read_text()


def test_missing_urdf_is_a_clear_file_not_found(tmp_path, monkeypatch):
    missing = tmp_path / "nowhere.urdf"
    with pytest.raises(FileNotFoundError, match="does not exist"):
        nao_urdf.validate_urdf(missing)
    monkeypatch.setenv(nao_urdf.URDF_ENV_VARIABLE, str(missing))
    with pytest.raises(FileNotFoundError, match="RLDT_NAO_URDF"):
        nao_urdf.urdf_path()
    from rldt_course.nao.robot import PyBulletNao

    with pytest.raises(FileNotFoundError):
        PyBulletNao(urdf_path=missing)


def _broken_copy(tmp_path, edit) -> str:
    path = tmp_path / "nao.urdf"
    shutil.copy(nao_urdf.urdf_path(), path)
    path.write_text(edit(path.read_text()))
    return path


@pytest.mark.parametrize("edit, message", [
    (lambda text: text[: len(text) // 2], "not valid XML"),
    (lambda text: text.replace('<mass value="0.16175"/>', "", 1), "no <inertial>"),
    (lambda text: text.replace('name="LKneePitch"', 'name="LKnee"'), "LKneePitch"),
    (lambda text: text.replace('<link name="CameraBottom_frame">', '<link name="Camera">'), "CameraBottom_frame"),
    (lambda text: text.replace('<mass value="0.39798"/>', '<mass value="-1"/>', 1), "positive mass"),
])
def test_broken_urdf_is_a_clear_value_error(tmp_path, edit, message):
    path = _broken_copy(tmp_path, edit)
    with pytest.raises(ValueError, match=message):
        nao_urdf.validate_urdf(path)
    from rldt_course.nao.robot import PyBulletNao

    with pytest.raises(ValueError):
        PyBulletNao(urdf_path=path)
