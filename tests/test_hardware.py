"""The real-Nao driver against a fake NAOqi session: commands, limits, falls, Ctrl-C, camera, operator, logs."""

from __future__ import annotations

import importlib.util
import io
import math
import subprocess
import sys
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rldt_course.hardware import (
    EPISODE_LOG_COLUMNS,
    FALL_FLAG_KEY,
    JOINT_LIMITS,
    TORSO_ANGLE_Y_KEY,
    CommandLog,
    EpisodeRecord,
    EpisodeRewards,
    JointLimitError,
    KickStance,
    NaoqiRobot,
    NaoqiUnavailableError,
    OperatorConsole,
    OperatorStop,
    RecordingRobot,
    RobotFallenError,
    check_joint_command,
    episode_log_frame,
    leg_fk,
    leg_ik,
    naoqi_image_to_rgb,
    read_command_log,
    read_episode_log,
    write_episode_log,
)
from rldt_course.hardware.driver import BGR_COLOR_SPACE, BOTTOM_CAMERA, RGB_COLOR_SPACE, YUV422_COLOR_SPACE
from rldt_course.hardware.kinematics import UnreachableError, centre_of_mass_mm
from rldt_course.nao.interface import FALL, FOOT_SHIFT_STEP_MM, GOAL, MISS, NaoRobot

REPO = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------------------------------------
# A fake NAOqi session: services that record every call and behave enough like the robot
# ---------------------------------------------------------------------------------------------


class FakeMotion:
    def __init__(self, calls: list):
        self.calls = calls
        self.angles = {name: 0.0 for name in JOINT_LIMITS}
        self.stiffness = 0.0
        self.interrupt_on_keyframes: int | None = None  # raise KeyboardInterrupt on a command with this many keyframes

    def setFallManagerEnabled(self, enabled):
        self.calls.append(("ALMotion", "setFallManagerEnabled", enabled))

    def stiffnessInterpolation(self, names, stiffness, duration):
        self.calls.append(("ALMotion", "stiffnessInterpolation", names, stiffness, duration))
        self.stiffness = stiffness

    def killAll(self):
        self.calls.append(("ALMotion", "killAll"))

    def getAngles(self, names, use_sensors):
        self.calls.append(("ALMotion", "getAngles", tuple(names)))
        return [self.angles[name] for name in names]

    def angleInterpolation(self, names, angles, times, absolute):
        self.calls.append(("ALMotion", "angleInterpolation", list(names), [list(a) for a in angles], [list(t) for t in times], absolute))
        if self.interrupt_on_keyframes is not None and len(angles[0]) == self.interrupt_on_keyframes:
            self.interrupt_on_keyframes = None
            # The robot got half way before the operator pressed Ctrl-C.
            for name, keys in zip(names, angles):
                self.angles[name] = float(keys[0])
            raise KeyboardInterrupt
        for name, keys in zip(names, angles):
            self.angles[name] = float(keys[-1])


class FakeMemory:
    def __init__(self, calls: list):
        self.calls = calls
        self.data = {
            "Device/SubDeviceList/InertialSensor/AngleX/Sensor/Value": 0.0,
            TORSO_ANGLE_Y_KEY: 0.0,
            FALL_FLAG_KEY: None,  # ALMotion declares the event at start-up; it holds no value until raised
        }

    def getData(self, key):
        self.calls.append(("ALMemory", "getData", key))
        if key not in self.data:
            raise RuntimeError(f"ALMemory::getData Data not found: {key}")
        return self.data[key]

    def insertData(self, key, value):
        self.calls.append(("ALMemory", "insertData", key, value))
        self.data[key] = value


class FakeVideo:
    """A bottom camera that sees a test pattern, or the field with an orange ball in it."""

    def __init__(self, calls: list):
        self.calls = calls
        self.subscribed: set[str] = set()
        self.show_ball_at: tuple[int, int] | None = None  # (column, row) of an orange ball

    def subscribeCamera(self, name, camera, resolution, colour_space, fps):
        self.calls.append(("ALVideoDevice", "subscribeCamera", name, camera, resolution, colour_space, fps))
        self.width, self.height = {0: (160, 120), 1: (320, 240), 2: (640, 480)}[resolution]
        handle = f"{name}_0"
        self.subscribed.add(handle)
        self.colour_space = colour_space
        return handle

    def picture(self) -> np.ndarray:
        rgb = np.zeros((self.height, self.width, 3), dtype=np.uint8)
        if self.show_ball_at is None:
            rgb[:, :, 0] = 200  # red channel
            rgb[:, :, 1] = np.arange(self.width, dtype=np.uint8)[None, :]  # green ramps left to right
            rgb[:, :, 2] = 7
            return rgb
        rgb[:] = (40, 120, 50)  # carpet
        rows, columns = np.mgrid[: self.height, : self.width]
        column, row = self.show_ball_at
        rgb[(columns - column) ** 2 + (rows - row) ** 2 <= 8**2] = (230, 95, 0)  # the orange ball
        return rgb

    def getImageRemote(self, handle):
        self.calls.append(("ALVideoDevice", "getImageRemote", handle))
        assert handle in self.subscribed
        assert self.colour_space == RGB_COLOR_SPACE
        return [self.width, self.height, 3, self.colour_space, 0, 0, bytearray(self.picture().tobytes()), 1]

    def unsubscribe(self, handle):
        self.calls.append(("ALVideoDevice", "unsubscribe", handle))
        self.subscribed.discard(handle)


class FakeSession:
    def __init__(self):
        self.calls: list = []
        self.motion = FakeMotion(self.calls)
        self.memory = FakeMemory(self.calls)
        self.video = FakeVideo(self.calls)
        self.closed = False

    def service(self, name):
        return {"ALMotion": self.motion, "ALMemory": self.memory, "ALVideoDevice": self.video}[name]

    def close(self):
        self.closed = True

    def interpolations(self):
        return [call for call in self.calls if call[:2] == ("ALMotion", "angleInterpolation")]


def scripted_operator(*answers: str, log: list | None = None, max_attempts: int | None = 3) -> OperatorConsole:
    queue = list(answers)

    def answer(prompt):
        if log is not None:
            log.append(("operator", prompt))
        if not queue:
            raise AssertionError(f"the test gave no answer for: {prompt}")
        return queue.pop(0)

    return OperatorConsole(answer, output=io.StringIO(), max_attempts=max_attempts)


def make_robot(*answers: str, session: FakeSession | None = None, **options) -> tuple[NaoqiRobot, FakeSession]:
    session = session or FakeSession()
    operator = scripted_operator(*answers, log=session.calls)
    robot = NaoqiRobot(session=session, operator=operator, sleep=lambda s: None, **options)
    return robot, session


def assert_within_limits(session: FakeSession) -> None:
    """Every angle the fake robot received lies inside its joint's range."""
    for _, _, names, angles, _, _ in session.interpolations():
        for name, keys in zip(names, angles):
            limit = JOINT_LIMITS[name]
            for angle in keys:
                assert limit.lower <= angle <= limit.upper, f"{name}={angle} outside [{limit.lower}, {limit.upper}]"


def ankle_separation_mm(angles: dict) -> float:
    """Lateral distance between the two ankles (torso frame) for the fake robot's joint angles."""
    left = leg_fk(angles["LHipRoll"], angles["LHipPitch"], angles["LKneePitch"])[1] + 50.0
    right = leg_fk(angles["RHipRoll"], angles["RHipPitch"], angles["RKneePitch"])[1] - 50.0
    return left - right


def kick_commands(session: FakeSession) -> list:
    stance = KickStance()
    return [call for call in session.interpolations() if len(call[3][0]) == len(stance.kick_keyframes)]


# ---------------------------------------------------------------------------------------------
# The interface, the commands and their order
# ---------------------------------------------------------------------------------------------


def test_driver_implements_the_shared_robot_interface():
    robot, _ = make_robot()
    assert isinstance(robot, NaoRobot)
    assert isinstance(RecordingRobot(robot), NaoRobot)


def test_an_episode_sends_its_commands_in_order():
    robot, session = make_robot("", "g")
    robot.reset(30.0, np.random.default_rng(0))
    robot.shift_foot(+1)
    robot.shift_foot(+1)
    result = robot.kick()
    assert result.outcome == GOAL and result.ball_path is None
    assert robot.foot_shift_mm() == KickStance().start_shift_mm + 2 * FOOT_SHIFT_STEP_MM

    kinds = [call[0] if call[0] == "operator" else call[1] for call in session.calls
             if call[0] == "operator" or call[1] in ("stiffnessInterpolation", "angleInterpolation", "insertData")]
    placement = next(i for i, call in enumerate(session.calls) if call[0] == "operator")
    # Stiffness before any motion; two feet down before the operator places the robot; the fall
    # flag cleared, then weight shift and lift, two MOVEs, the kick, the operator's verdict,
    # and both feet down again.
    assert kinds == [
        "stiffnessInterpolation", "angleInterpolation", "operator", "insertData",
        "angleInterpolation", "angleInterpolation",  # weight over the right foot, lift the left one
        "angleInterpolation", "angleInterpolation",  # MOVE-OUT twice
        "angleInterpolation",  # the kick
        "operator",
        "angleInterpolation", "angleInterpolation",  # left foot down, weight back to the middle
    ]
    stiffen = next(call for call in session.calls if call[1] == "stiffnessInterpolation")
    assert stiffen[2:4] == ("Body", 1.0)
    assert session.calls.index(stiffen) < placement
    assert ("ALMemory", "insertData", FALL_FLAG_KEY, 0) in session.calls
    # The kick is one keyframed trajectory of the left leg, starting with the backswing.
    (kick,) = kick_commands(session)
    names, angles, times = kick[2], kick[3], kick[4]
    assert set(names) <= {"LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll"}
    assert times[0] == [t for _, _, t in KickStance().kick_keyframes]
    pitch = angles[names.index("LHipPitch")]
    assert pitch[0] > pitch[1]  # back, then swung forward (negative HipPitch is forward)
    assert_within_limits(session)


def test_the_foot_moves_4_mm_per_move_measured_by_forward_kinematics():
    robot, session = make_robot("")
    robot.reset(30.0, np.random.default_rng(0))
    start = robot.measured_foot_shift_mm()
    assert start == pytest.approx(KickStance().start_shift_mm, abs=1e-6)
    for direction, expected in ((+1, 4.0), (+1, 8.0), (-1, 4.0)):
        robot.shift_foot(direction)
        assert robot.measured_foot_shift_mm() - start == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize("direction", [0, 2, True, "out", 1.0000001])
def test_a_bad_direction_is_a_clear_error(direction):
    robot, _ = make_robot("")
    robot.reset(0.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="MOVE-OUT"):
        robot.shift_foot(direction)


def test_moving_before_reset_is_refused():
    robot, session = make_robot()
    with pytest.raises(RuntimeError, match="reset"):
        robot.shift_foot(+1)
    assert session.interpolations() == []


# ---------------------------------------------------------------------------------------------
# Leg geometry and joint limits
# ---------------------------------------------------------------------------------------------


@given(
    forward=st.floats(-60, 90),
    lateral=st.floats(-60, 90),
    below=st.floats(120, 190),
)
def test_leg_inverse_kinematics_is_undone_by_forward_kinematics(forward, lateral, below):
    if math.hypot(forward, math.hypot(lateral, below)) > 202.9:
        with pytest.raises(UnreachableError):
            leg_ik(forward, lateral, below)
        return
    angles = leg_ik(forward, lateral, below)
    assert leg_fk(angles.hip_roll, angles.hip_pitch, angles.knee_pitch) == pytest.approx((forward, lateral, below), abs=1e-6)
    # The sole stays parallel to the ground.
    assert angles.ankle_pitch == pytest.approx(-(angles.hip_pitch + angles.knee_pitch))
    assert angles.ankle_roll == pytest.approx(-angles.hip_roll)


@settings(max_examples=60, deadline=None)
@given(moves=st.lists(st.sampled_from([+1, -1]), max_size=40))
def test_no_sequence_of_moves_commands_a_joint_past_its_limit(moves):
    robot, session = make_robot("")
    robot.reset(30.0, np.random.default_rng(0))
    stance = robot.stance
    for direction in moves:
        if robot.has_fallen():
            with pytest.raises(RobotFallenError):
                robot.shift_foot(direction)
            break
        robot.shift_foot(direction)
        assert stance.min_foot_shift_mm <= robot.foot_shift_mm() <= stance.max_foot_shift_mm
        if not robot.has_fallen():
            assert ankle_separation_mm(session.motion.angles) >= 88.0  # the soles never touch
    assert_within_limits(session)
    # Speeds too: every command passes the same gate that guards the robot.
    for _, _, names, angles, times, _ in session.interpolations():
        check_joint_command(names, angles, times)


@settings(max_examples=40, deadline=None)
@given(
    leg_length=st.floats(150.0, 202.0),
    foot_lift=st.floats(0.0, 45.0),
    clearance=st.floats(80.0, 120.0),
    max_moves_out=st.integers(0, 20),
    moves=st.lists(st.sampled_from([+1, -1]), max_size=25),
)
def test_any_stance_either_is_refused_clearly_or_stays_inside_the_limits(leg_length, foot_lift, clearance,
                                                                         max_moves_out, moves):
    try:
        stance = KickStance(leg_length_mm=leg_length, foot_lift_mm=foot_lift, foot_clearance_mm=clearance,
                            max_moves_out=max_moves_out)
        robot, session = make_robot("", "g", stance=stance)
    except ValueError:  # an impossible stance (JointLimitError and UnreachableError are ValueErrors too)
        return
    try:
        robot.reset(30.0, np.random.default_rng(0))
        for direction in moves:
            if robot.has_fallen():
                break
            robot.shift_foot(direction)
        if not robot.has_fallen():
            robot.kick()
    except ValueError as error:
        assert "rad" in str(error) or "mm" in str(error)  # it says which joint or distance was wrong
    assert_within_limits(session)


def test_leaving_the_workspace_ends_the_episode_as_a_fall_without_moving_there():
    robot, session = make_robot("")
    robot.reset(30.0, np.random.default_rng(0))
    stance = robot.stance
    inward_moves = int((stance.start_shift_mm - stance.min_foot_shift_mm) // FOOT_SHIFT_STEP_MM)
    for _ in range(inward_moves):
        robot.shift_foot(-1)
        assert not robot.has_fallen()
    sent_before = len(session.interpolations())
    robot.shift_foot(-1)
    assert robot.has_fallen()
    assert robot.foot_shift_mm() >= stance.min_foot_shift_mm
    # Nothing toward the refused target was sent: only both feet down (two poses).
    after = session.interpolations()[sent_before:]
    assert len(after) == 2
    assert after[-1][3] == [[value] for value in (stance.two_feet_pose()[n] for n in after[-1][2])]
    with pytest.raises(RobotFallenError, match="reset"):
        robot.kick()


def test_the_stance_puts_the_centre_of_mass_over_the_support_ankle():
    stance = KickStance()
    pose = stance.one_leg_pose(stance.start_shift_mm)
    right = leg_fk(pose["RHipRoll"], pose["RHipPitch"], pose["RKneePitch"])
    left = leg_fk(pose["LHipRoll"], pose["LHipPitch"], pose["LKneePitch"])
    centre = centre_of_mass_mm(leg_ik(*left), leg_ik(*right))
    assert centre[1] == pytest.approx(right[1] - 50.0, abs=0.5)  # above the right ankle, sideways
    assert abs(centre[0] - right[0]) < 44.0  # and inside the foot, front to back
    # The foot shift is measured from the stance hip, as the simulator measures it.
    assert 100.0 + left[1] == pytest.approx(stance.start_shift_mm, abs=1e-6)
    assert stance.start_shift_mm % FOOT_SHIFT_STEP_MM == 0
    assert stance.min_foot_shift_mm - stance.support_offset_mm == pytest.approx(stance.foot_clearance_mm)


def test_the_joint_gate_refuses_past_a_limit_an_unknown_joint_and_too_fast():
    upper = JOINT_LIMITS["LHipRoll"].upper
    check_joint_command(["LHipRoll"], [[upper]], [[1.0]])
    with pytest.raises(JointLimitError, match="LHipRoll"):
        check_joint_command(["LHipRoll"], [[upper + 0.01]], [[1.0]])
    with pytest.raises(JointLimitError, match="no known limit"):
        check_joint_command(["LShoulderPitch"], [[0.0]], [[1.0]])
    with pytest.raises(JointLimitError, match="top speed"):
        check_joint_command(["LKneePitch"], [[0.0, 2.0]], [[0.5, 0.6]])
    with pytest.raises(JointLimitError, match="increase"):
        check_joint_command(["LKneePitch"], [[0.5, 0.6]], [[0.5, 0.5]])
    with pytest.raises(JointLimitError, match="top speed"):
        check_joint_command(["LKneePitch"], [[2.0]], [[0.1]], start={"LKneePitch": 0.0})


def test_a_too_fast_kick_is_refused_and_nothing_is_sent():
    fast = KickStance(kick_keyframes=((-50.0, 10.0, 0.45), (80.0, 0.0, 0.47), (0.0, 0.0, 1.3)))
    robot, session = make_robot("", stance=fast)
    robot.reset(30.0, np.random.default_rng(0))
    sent = len(session.interpolations())
    with pytest.raises(JointLimitError, match="top speed"):
        robot.kick()
    assert len(session.interpolations()) == sent


def test_a_stance_outside_its_workspace_is_a_clear_error():
    with pytest.raises(ValueError, match="workspace"):
        KickStance(start_foot_shift_mm=120.0)
    with pytest.raises(ValueError, match="leg_length_mm"):
        KickStance(leg_length_mm=250.0)


def test_joint_limits_agree_with_the_project_urdf():
    urdf = REPO / "robots" / "nao_urdf" / "nao.urdf"
    if not urdf.exists():
        pytest.skip("robots/nao_urdf/nao.urdf is not there yet")
    joints = {joint.get("name"): joint.find("limit") for joint in ET.parse(urdf).getroot().iter("joint")}
    for name, limit in JOINT_LIMITS.items():
        assert float(joints[name].get("lower")) == pytest.approx(limit.lower, abs=1e-5), name
        assert float(joints[name].get("upper")) == pytest.approx(limit.upper, abs=1e-5), name
        assert float(joints[name].get("velocity")) == pytest.approx(limit.max_velocity, abs=1e-4), name


# ---------------------------------------------------------------------------------------------
# Falls
# ---------------------------------------------------------------------------------------------


def test_a_fallen_robot_refuses_to_kick_and_to_move():
    robot, session = make_robot("")
    robot.reset(30.0, np.random.default_rng(0))
    session.memory.data[TORSO_ANGLE_Y_KEY] = 1.3  # lying on its front
    assert robot.has_fallen()
    sent = len(session.interpolations())
    with pytest.raises(RobotFallenError, match="fallen"):
        robot.kick()
    with pytest.raises(RobotFallenError):
        robot.shift_foot(+1)
    assert len(session.interpolations()) == sent and kick_commands(session) == []
    # Its motors were released instead.
    assert session.motion.stiffness == 0.0


def test_naoqis_fall_flag_counts_as_a_fall_and_reset_clears_it():
    robot, session = make_robot("", "", "")  # place; stand the fallen robot up, place again
    robot.reset(30.0, np.random.default_rng(0))
    assert not robot.has_fallen()
    session.memory.data[FALL_FLAG_KEY] = 1
    assert robot.has_fallen()
    # The next reset asks the operator to stand it up, then clears the flag.
    robot.reset(30.0, np.random.default_rng(0))
    assert not robot.has_fallen()
    assert session.memory.data[FALL_FLAG_KEY] == 0
    prompts = [call[1] for call in session.calls if call[0] == "operator"]
    assert "crouching on its feet" in prompts[1] and "in place" in prompts[2] and "type stop" in prompts[2]


def test_a_fall_during_the_kick_is_confirmed_by_the_operator():
    robot, session = make_robot("", "y")
    robot.reset(30.0, np.random.default_rng(0))
    original = session.motion.angleInterpolation

    def kick_and_fall(names, angles, times, absolute):
        original(names, angles, times, absolute)
        if len(angles[0]) > 1:
            session.memory.data[TORSO_ANGLE_Y_KEY] = -1.4  # on its back
    session.motion.angleInterpolation = kick_and_fall
    assert robot.kick().outcome == FALL
    assert robot.has_fallen()
    prompts = [call[1] for call in session.calls if call[0] == "operator"]
    assert "fallen" in prompts[-1]


def test_the_operator_can_report_a_fall_the_sensors_missed():
    robot, _ = make_robot("", "f")
    robot.reset(30.0, np.random.default_rng(0))
    assert robot.kick().outcome == FALL
    assert robot.has_fallen()


# ---------------------------------------------------------------------------------------------
# Ctrl-C
# ---------------------------------------------------------------------------------------------


def assert_safe_pose(session: FakeSession) -> None:
    """Motion stopped, both feet down, crouched, and stiffness released last."""
    stance = KickStance()
    motion_calls = [call for call in session.calls if call[0] == "ALMotion" and call[1] != "getAngles"]
    kill = max(i for i, call in enumerate(motion_calls) if call[1] == "killAll")
    after = motion_calls[kill + 1:]
    assert after[-1][1:4] == ("stiffnessInterpolation", "Body", 0.0)
    poses = [dict(zip(call[2], (keys[-1] for keys in call[3]))) for call in after if call[1] == "angleInterpolation"]
    two_feet, crouch = stance.two_feet_pose(), stance.crouch_pose()
    assert any(all(pose[name] == pytest.approx(two_feet[name]) for name in pose) for pose in poses)
    assert all(pose[name] == pytest.approx(crouch[name]) for pose in poses[-1:] for name in pose)
    assert session.motion.angles["LKneePitch"] == pytest.approx(crouch["LKneePitch"])
    assert session.motion.stiffness == 0.0


def test_ctrl_c_during_the_kick_goes_to_the_safe_pose_then_reraises():
    robot, session = make_robot("")
    robot.reset(30.0, np.random.default_rng(0))
    robot.shift_foot(+1)
    session.motion.interrupt_on_keyframes = len(KickStance().kick_keyframes)
    with pytest.raises(KeyboardInterrupt):
        robot.kick()
    assert_safe_pose(session)
    assert_within_limits(session)


def test_typing_stop_at_the_console_takes_the_ctrl_c_path():
    robot, session = make_robot("stop")
    with pytest.raises(OperatorStop):
        robot.reset(30.0, np.random.default_rng(0))
    assert_safe_pose(session)


def test_ctrl_c_inside_a_with_block_rests_the_robot_and_closes():
    session = FakeSession()
    with pytest.raises(KeyboardInterrupt):
        with make_robot("", session=session)[0] as robot:
            robot.reset(30.0, np.random.default_rng(0))
            robot.camera_image()
            raise KeyboardInterrupt
    assert_safe_pose(session)
    assert session.video.subscribed == set() and session.closed


# ---------------------------------------------------------------------------------------------
# Camera
# ---------------------------------------------------------------------------------------------


def image_container(rgb: np.ndarray, colour_space: int) -> list:
    height, width, _ = rgb.shape
    if colour_space == RGB_COLOR_SPACE:
        raw = rgb.tobytes()
    elif colour_space == BGR_COLOR_SPACE:
        raw = rgb[:, :, ::-1].tobytes()
    else:
        raise AssertionError
    return [width, height, 3, colour_space, 0, 0, raw, BOTTOM_CAMERA]


@pytest.mark.parametrize("colour_space", [RGB_COLOR_SPACE, BGR_COLOR_SPACE])
def test_camera_conversion_gives_rgb_in_the_right_order(colour_space):
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, size=(120, 160, 3), dtype=np.uint8)
    image = naoqi_image_to_rgb(image_container(rgb, colour_space))
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    np.testing.assert_array_equal(image, rgb)


def test_yuv422_conversion_gives_the_expected_colours():
    # Two pixels a macropixel: grey and grey, then pure red (full-range BT.601) twice.
    grey = [128, 128, 128, 128]
    red = [76, 85, 76, 255]
    packed = bytes(grey + red)
    image = naoqi_image_to_rgb([4, 1, 2, YUV422_COLOR_SPACE, 0, 0, packed, 1])
    assert image.shape == (1, 4, 3) and image.dtype == np.uint8
    np.testing.assert_array_equal(image[0, :2], [[128, 128, 128]] * 2)
    assert image[0, 2, 0] > 250 and image[0, 2, 1] < 5 and image[0, 2, 2] < 5


def test_bad_camera_images_are_clear_errors():
    with pytest.raises(RuntimeError, match="no image"):
        naoqi_image_to_rgb(None)
    with pytest.raises(ValueError, match="colour space 0"):
        naoqi_image_to_rgb([2, 2, 1, 0, 0, 0, bytes(4), 1])
    with pytest.raises(ValueError, match="needs"):
        naoqi_image_to_rgb([2, 2, 3, RGB_COLOR_SPACE, 0, 0, bytes(5), 1])


def test_the_driver_reads_the_bottom_camera_and_unsubscribes_on_close():
    assert make_robot()[0].camera_image().shape == (120, 160, 3)  # the simulator's camera size by default
    robot, session = make_robot(camera_resolution=1)
    image = robot.camera_image()
    assert image.shape == (240, 320, 3) and image.dtype == np.uint8
    assert (image[:, :, 0] == 200).all() and (image[:, :, 2] == 7).all()  # red first, blue last
    np.testing.assert_array_equal(image[0, :, 1], np.arange(320, dtype=np.uint8))  # not mirrored
    robot.camera_image()
    subscriptions = [call for call in session.calls if call[1] == "subscribeCamera"]
    assert len(subscriptions) == 1
    assert subscriptions[0][3:6] == (BOTTOM_CAMERA, 1, RGB_COLOR_SPACE)
    robot.close()
    assert session.video.subscribed == set()
    with pytest.raises(RuntimeError, match="closed"):
        robot.camera_image()


def test_the_projects_ball_vision_finds_the_ball_in_the_drivers_image():
    from rldt_course.nao.vision import find_ball

    robot, session = make_robot()
    session.video.show_ball_at = (57, 80)
    detection = find_ball(robot.camera_image())
    assert detection is not None
    assert (detection.x, detection.y) == (pytest.approx(57, abs=0.5), pytest.approx(80, abs=0.5))


# ---------------------------------------------------------------------------------------------
# Operator console
# ---------------------------------------------------------------------------------------------


def test_operator_answers_are_scripted_and_unclear_ones_are_asked_again():
    out = io.StringIO()
    console = OperatorConsole.from_stream(io.StringIO("\nscored!\n  G \nperhaps\nn\nm\n"), output=out)
    console.place_robot_and_ball(30.0)
    assert console.kick_outcome() == GOAL
    assert console.confirm_fall() is False
    assert console.kick_outcome(allow_fall=False) == MISS
    text = out.getvalue()
    assert "30 mm to the left" in text and "15 cm behind the mark" in text
    assert "'scored!' is not one of the answers" in text and "between the posts" in text
    assert "'perhaps' is not one of the answers" in text


def test_operator_gives_up_after_max_attempts_and_when_the_answers_run_out():
    console = OperatorConsole.from_stream(io.StringIO("x\nz\n"), output=io.StringIO(), max_attempts=2)
    with pytest.raises(ValueError, match="no clear answer after 2 tries"):
        console.kick_outcome()
    with pytest.raises(EOFError, match="ran out"):
        OperatorConsole.from_stream(io.StringIO(""), output=io.StringIO()).kick_outcome()
    with pytest.raises(ValueError, match="max_attempts"):
        OperatorConsole(max_attempts=0)


def test_fall_is_not_an_answer_when_the_operator_overrules_the_sensors():
    out = io.StringIO()
    console = OperatorConsole.from_stream(io.StringIO("f\ng\n"), output=out)
    assert console.kick_outcome(allow_fall=False) == GOAL
    assert "'f' is not one of the answers" in out.getvalue()


# ---------------------------------------------------------------------------------------------
# The SDK: optional, and clear errors when it is missing or the robot is away
# ---------------------------------------------------------------------------------------------


def test_importing_the_hardware_package_does_not_import_qi():
    code = "import sys, rldt_course.hardware; assert 'qi' not in sys.modules, 'qi imported'"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_missing_qi_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "qi", None)  # makes `import qi` fail as when it is not installed
    with pytest.raises(NaoqiUnavailableError, match="pip install qi") as error:
        NaoqiRobot("192.168.1.12")
    assert isinstance(error.value, ImportError)
    assert "dry_run" in str(error.value)


def test_an_unreachable_robot_is_a_clear_error(monkeypatch):
    class Session:
        def connect(self, url):
            raise RuntimeError(f"Failed to connect to {url}: connection refused")

    monkeypatch.setitem(sys.modules, "qi", types.SimpleNamespace(Session=Session))
    with pytest.raises(ConnectionError, match=r"tcp://10\.0\.0\.7:9559.*ping 10\.0\.0\.7"):
        NaoqiRobot("10.0.0.7")


def test_no_address_and_no_session_is_a_clear_error():
    with pytest.raises(ValueError, match="address"):
        NaoqiRobot()


# ---------------------------------------------------------------------------------------------
# Recording and dry run: command logs and the experiment runner's table
# ---------------------------------------------------------------------------------------------


class FakeClock:
    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        self.now += 0.5
        return self.now


def test_recording_logs_every_command_with_timestamps_and_episodes_in_the_runner_format(tmp_path):
    log_path = tmp_path / "trial" / "commands.jsonl"
    log = CommandLog(log_path, clock=FakeClock())
    session = FakeSession()
    driver = NaoqiRobot(session=session, operator=scripted_operator("", "g", "", "m", "", ""),
                        command_log=log, sleep=lambda s: None)
    robot = RecordingRobot(driver, log, algorithm="rldt", trial=3)
    rng = np.random.default_rng(0)

    robot.reset(30.0, rng)  # episode 0: out four times, kick, goal
    for _ in range(4):
        robot.shift_foot(+1)
        assert not robot.has_fallen()
    assert robot.kick().outcome == GOAL
    robot.reset(30.0, rng)  # episode 1: kick at once, miss
    robot.kick()
    robot.reset(30.0, rng)  # episode 2: in until the workspace ends it as a fall
    while not robot.has_fallen():
        robot.shift_foot(-1)
    robot.reset(74.0, rng)  # episode 3: the run stops before a kick
    robot.shift_foot(+1)
    robot.close()

    frame = robot.episode_log_frame()
    assert tuple(frame.columns) == EPISODE_LOG_COLUMNS
    start = KickStance().start_shift_mm
    moves_in = int((start - KickStance().min_foot_shift_mm) // FOOT_SHIFT_STEP_MM) + 1
    expected = pd.DataFrame(
        [
            ("rldt", 3, 0, -4.0 + 20.0, 5, GOAL, start + 16.0, 30.0),
            ("rldt", 3, 1, -2.0, 1, MISS, start, 30.0),
            ("rldt", 3, 2, -(moves_in - 1) - 20.0, moves_in, FALL, start - 4 * (moves_in - 1), 30.0),
            ("rldt", 3, 3, -1.0, 1, "truncated", start + 4.0, 74.0),
        ],
        columns=list(EPISODE_LOG_COLUMNS),
    )
    pd.testing.assert_frame_equal(frame, expected, check_dtype=False)
    assert frame.dtypes["reward"] == float and frame.dtypes["steps"] == int

    records = read_command_log(log_path)
    times = [record["t"] for record in records]
    assert times == sorted(times) and len(set(times)) == len(times)
    levels = {record["level"] for record in records}
    assert levels == {"interface", "naoqi", "driver", "episode"}
    calls = [record["call"] for record in records if record["level"] == "interface"]
    assert calls[:3] == ["reset", "shift_foot", "has_fallen"]
    assert any(record.get("event") == "workspace_limit" for record in records)
    # Every NAOqi command that moved a joint is in the log, in the order the robot received it.
    logged = [record["args"] for record in records if record.get("method") == "angleInterpolation"]
    assert logged == [[c[2], c[3], c[4], c[5]] for c in session.interpolations()]
    # The episodes come back from both files.
    csv = write_episode_log(robot.episodes, tmp_path / "episodes.csv")
    pd.testing.assert_frame_equal(read_episode_log(csv), frame)
    pd.testing.assert_frame_equal(read_episode_log(log_path), frame)


def test_dry_run_logs_the_commands_it_would_send_without_a_robot():
    out = io.StringIO()
    robot = RecordingRobot.dry_run(out, operator=scripted_operator("", "m"), algorithm="rehearsal")
    robot.reset(30.0, np.random.default_rng(0))
    robot.shift_foot(+1)
    assert robot.kick().outcome == MISS
    image = robot.camera_image()
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    robot.close()
    lines = [line for line in out.getvalue().splitlines() if line]
    assert any('"method": "angleInterpolation"' in line for line in lines)
    assert any('"method": "subscribeCamera"' in line for line in lines)
    assert '"level": "episode"' in lines[-2] or '"level": "episode"' in " ".join(lines)
    start = KickStance().start_shift_mm
    assert robot.episodes == [EpisodeRecord("rehearsal", 0, 0, -3.0, 2, MISS, start + 4.0, 30.0)]
    assert robot.foot_shift_range_mm == (KickStance().min_foot_shift_mm, KickStance().max_foot_shift_mm)


def test_episode_logs_refuse_bad_rows_and_files(tmp_path):
    with pytest.raises(ValueError, match="outcome"):
        EpisodeRecord("rldt", 0, 0, 0.0, 1, "scored", 96.0, 30.0)
    with pytest.raises(FileNotFoundError, match="no episode log"):
        read_episode_log(tmp_path / "missing.csv")
    bad = tmp_path / "bad.csv"
    pd.DataFrame({"episode": [0], "reward": [1.0]}).to_csv(bad, index=False)
    with pytest.raises(ValueError, match="exactly"):
        read_episode_log(bad)
    assert list(episode_log_frame([]).columns) == list(EPISODE_LOG_COLUMNS)
    with pytest.raises(TypeError, match="NaoRobot"):
        RecordingRobot(object())


# ---------------------------------------------------------------------------------------------
# The environment on the real-robot driver
# ---------------------------------------------------------------------------------------------


def test_the_penalty_kick_env_runs_an_episode_on_the_driver():
    if importlib.util.find_spec("rldt_course.envs.penalty_kick") is None:
        pytest.skip("rldt_course/envs/penalty_kick.py (NaoPenaltyKickEnv, issue 3) does not exist yet")
    from rldt_course.envs.penalty_kick import NaoPenaltyKickEnv

    robot, session = make_robot("", "g")
    session.video.show_ball_at = (81, 60)  # the bottom camera sees the ball a little right of centre
    recorder = RecordingRobot(robot)
    env = NaoPenaltyKickEnv(robot=recorder)
    observation, info = env.reset(seed=0)
    assert env.observation_space.contains(observation)
    assert observation[0] == 40  # the ball's 2-pixel bin, found in the driver's camera image
    assert info["foot_shift_mm"] == KickStance().start_shift_mm
    total, terminated, truncated, steps = 0.0, False, False, 0
    for action in (0, 0, 2):  # MOVE-OUT twice, KICK
        observation, reward, terminated, truncated, info = env.step(action)
        total += reward
        steps += 1
        if terminated or truncated:
            break
    assert terminated and steps == 3 and info["outcome"] == GOAL
    assert total == pytest.approx(-2.0 + 20.0)
    assert info["foot_shift_mm"] == KickStance().start_shift_mm + 8.0
    recorder.end_episode()
    (record,) = recorder.episodes
    assert (record.reward, record.steps, record.outcome) == (pytest.approx(total), 3, GOAL)
    assert_within_limits(session)
    env.close()


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------


def test_rehearse_dry_runs_episodes_with_a_scripted_operator(tmp_path, capsys):
    from rldt_course.hardware.__main__ import main

    log = tmp_path / "rehearsal.jsonl"
    assert main(["rehearse", "--episodes", "2", "--log", str(log)], operator=scripted_operator("", "g", "", "m")) == 0
    frame = read_episode_log(log)
    start = KickStance().start_shift_mm
    assert list(frame["outcome"]) == [GOAL, MISS] and list(frame["final_leg_mm"]) == [start + 16.0] * 2
    assert "rehearsal" in capsys.readouterr().out


def test_check_reports_without_moving():
    from rldt_course.hardware.__main__ import check_robot

    robot, session = make_robot()
    report = check_robot(robot)
    assert report["fallen"] is False and report["image"].shape == (120, 160, 3)
    assert set(report["joints"]) == set(JOINT_LIMITS) - {"HeadYaw", "HeadPitch"}
    assert session.interpolations() == [] and session.motion.stiffness == 0.0


def test_episode_rewards_and_columns_agree_with_the_env_and_the_experiment_runner():
    rewards = EpisodeRewards()
    if importlib.util.find_spec("rldt_course.envs.penalty_kick") is not None:
        from rldt_course.envs import penalty_kick

        assert (rewards.move, rewards.fall, rewards.goal, rewards.miss) == (
            penalty_kick.MOVE_REWARD, penalty_kick.FALL_REWARD, penalty_kick.GOAL_REWARD, penalty_kick.MISS_REWARD)
    if importlib.util.find_spec("rldt_course.experiments") is not None:
        from rldt_course import experiments

        if hasattr(experiments, "COLUMNS"):
            assert tuple(experiments.COLUMNS) == EPISODE_LOG_COLUMNS


# ---------------------------------------------------------------------------------------------
# Unknown sensor data and errors mid-motion (issue 14): unknown is unsafe, any error stops safely
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("angles", [(math.nan, 1.3), (math.nan, 0.0), (0.0, math.nan), (math.inf, 0.0)])
def test_a_nan_torso_angle_counts_as_fallen_and_no_move_is_sent(angles):
    robot, session = make_robot("")
    robot.reset(30.0, np.random.default_rng(0))
    session.memory.data["Device/SubDeviceList/InertialSensor/AngleX/Sensor/Value"] = angles[0]
    session.memory.data[TORSO_ANGLE_Y_KEY] = angles[1]
    sent = len(session.interpolations())
    assert robot.has_fallen()
    with pytest.raises(RobotFallenError, match="unknown|tilted"):
        robot.shift_foot(+1)
    with pytest.raises(RobotFallenError):
        robot.kick()
    assert len(session.interpolations()) == sent


def test_a_nan_torso_angle_after_placement_refuses_the_episode():
    robot, session = make_robot("", "")
    original = session.memory.getData

    def nan_angle(key):
        value = original(key)
        placed = any(call[0] == "operator" for call in session.calls)
        return math.nan if placed and key == TORSO_ANGLE_Y_KEY else value
    session.memory.getData = nan_angle
    with pytest.raises(RobotFallenError, match="not upright.*unknown"):
        robot.reset(30.0, np.random.default_rng(0))
    # Nothing lifted a foot: the last pose sent is both feet down.
    assert len(session.interpolations()) == 1


def test_an_unreadable_torso_angle_is_unknown_and_unsafe_but_the_motors_keep_holding():
    robot, session = make_robot("")
    robot.reset(30.0, np.random.default_rng(0))
    del session.memory.data[TORSO_ANGLE_Y_KEY]  # getData now raises, as NAOqi does for a lost key
    assert robot.has_fallen()
    with pytest.raises(RobotFallenError, match="unknown"):
        robot.shift_foot(+1)
    # A robot whose tilt is unknown may still stand on one leg: its stiffness is not released.
    assert session.motion.stiffness == 1.0


def test_a_failed_read_of_the_fall_flag_counts_as_unknown_and_unsafe():
    robot, session = make_robot("")
    robot.reset(30.0, np.random.default_rng(0))
    assert not robot.has_fallen()
    del session.memory.data[FALL_FLAG_KEY]  # reset() wrote it, so a failed read is a real failure
    sent = len(session.interpolations())
    assert robot.has_fallen()
    with pytest.raises(RobotFallenError, match="fall flag"):
        robot.kick()
    assert len(session.interpolations()) == sent


class ConnectionDropped(RuntimeError):
    pass


def test_a_dropped_connection_mid_kick_attempts_the_safe_stop_then_reraises():
    robot, session = make_robot("")
    robot.reset(30.0, np.random.default_rng(0))
    robot.shift_foot(+1)
    original = session.motion.angleInterpolation
    kick_keyframes = len(KickStance().kick_keyframes)

    def drop_once(names, angles, times, absolute):
        original(names, angles[:1] if len(angles[0]) == kick_keyframes else angles, times, absolute)
        if len(angles[0]) == kick_keyframes:
            session.motion.angleInterpolation = original  # the link comes back for the safe stop
            raise ConnectionDropped("angleInterpolation: socket closed")
    session.motion.angleInterpolation = drop_once
    with pytest.raises(ConnectionDropped, match="socket closed"):
        robot.kick()
    assert_safe_pose(session)
    assert_within_limits(session)


def test_when_the_safe_stop_fails_too_the_first_error_propagates_with_a_note():
    robot, session = make_robot("")
    robot.reset(30.0, np.random.default_rng(0))

    def gone(*args):
        raise ConnectionDropped("the connection is gone")
    session.motion.angleInterpolation = gone
    session.motion.killAll = gone
    with pytest.raises(ConnectionDropped) as caught:
        robot.shift_foot(+1)
    assert any("safe stop" in note for note in getattr(caught.value, "__notes__", []))


def test_refusals_send_nothing_and_do_not_trigger_the_safe_stop():
    robot, session = make_robot()
    with pytest.raises(RuntimeError, match="reset"):
        robot.kick()
    assert not any(call[1] == "killAll" for call in session.calls if call[0] == "ALMotion")


@pytest.mark.parametrize("still", [1.3, math.nan])
def test_after_the_operator_overrules_a_sensed_fall_the_tilt_is_read_again_before_legs_move(still):
    robot, session = make_robot("", "n", "g")  # place; "has it fallen?" no; the kick scored
    robot.reset(30.0, np.random.default_rng(0))
    original = session.motion.angleInterpolation

    def kick_and_tilt(names, angles, times, absolute):
        original(names, angles, times, absolute)
        if len(angles[0]) > 1:
            session.memory.data[TORSO_ANGLE_Y_KEY] = still  # the sensors still say: tilted (or unknown)
    session.motion.angleInterpolation = kick_and_tilt
    result = robot.kick()
    assert result.outcome == GOAL  # the operator's word on the kick stands
    after_kick = session.interpolations()[len(kick_commands(session)) and
                                          session.interpolations().index(kick_commands(session)[-1]) + 1:]
    assert after_kick == []  # no leg motion on a robot whose sensors say it is not upright
    assert robot.has_fallen()
    with pytest.raises(RobotFallenError):
        robot.shift_foot(+1)


def test_after_the_operator_overrules_a_sensed_fall_an_upright_robot_puts_its_feet_down():
    robot, session = make_robot("", "n", "g")
    robot.reset(30.0, np.random.default_rng(0))
    original = session.motion.angleInterpolation

    def kick_and_flag(names, angles, times, absolute):
        original(names, angles, times, absolute)
        if len(angles[0]) > 1:
            session.memory.data[FALL_FLAG_KEY] = 1  # a false alarm: the tilt stays 0
    session.motion.angleInterpolation = kick_and_flag
    assert robot.kick().outcome == GOAL
    last = session.interpolations()[-1]
    assert last[3] == [[value] for value in (KickStance().two_feet_pose()[n] for n in last[2])]


def test_a_fall_the_operator_confirms_after_an_unknown_reading_releases_the_motors():
    robot, session = make_robot("", "y")  # place; "has it fallen?" yes
    robot.reset(30.0, np.random.default_rng(0))
    original = session.motion.angleInterpolation

    def kick_and_lose_the_tilt(names, angles, times, absolute):
        original(names, angles, times, absolute)
        if len(angles[0]) > 1:
            session.memory.data[TORSO_ANGLE_Y_KEY] = math.nan
    session.motion.angleInterpolation = kick_and_lose_the_tilt
    assert robot.kick().outcome == FALL
    assert session.motion.stiffness == 0.0 and robot.has_fallen()
