"""The penalty kick on a physical Nao (section VI, Fig. 8): driver, operator console, recording.

* :mod:`~rldt_course.hardware.driver` -- ``NaoqiRobot``, the shared robot interface on NAOqi
  (ALMotion, ALMemory, ALVideoDevice), with its safety rules.
* :mod:`~rldt_course.hardware.kinematics` -- joint limits and the planar leg geometry that turns
  "the foot 4 mm further out" into joint angles.
* :mod:`~rldt_course.hardware.console` -- ``OperatorConsole``, the person at the field.
* :mod:`~rldt_course.hardware.recording` -- ``RecordingRobot`` (command and episode logs in the
  experiment runner's table format) and the dry run without a robot.

A real trial, in outline::

    from rldt_course.envs.penalty_kick import NaoPenaltyKickEnv
    from rldt_course.hardware import NaoqiRobot, RecordingRobot

    robot = RecordingRobot(NaoqiRobot("192.168.1.12"), "results/real/commands.jsonl", trial=0)
    env = NaoPenaltyKickEnv(robot=robot)
    ...  # run the agent for 100 episodes, as in the simulator
    robot.close()  # rests the robot and writes the last episode
    write_episode_log(robot.episodes, "results/real/episodes.csv")

The NAOqi SDK (``qi``) is optional and imported only when ``NaoqiRobot`` connects.
"""

from rldt_course.hardware.console import OperatorConsole, OperatorStop
from rldt_course.hardware.driver import (
    FALL_ANGLE_RAD,
    FALL_FLAG_KEY,
    TORSO_ANGLE_X_KEY,
    TORSO_ANGLE_Y_KEY,
    JointLimitError,
    KickStance,
    NaoqiRobot,
    NaoqiUnavailableError,
    RobotFallenError,
    RobotNotReadyError,
    check_joint_command,
    connect_naoqi,
    naoqi_image_to_rgb,
)
from rldt_course.hardware.kinematics import JOINT_LIMITS, JOINT_NAMES, JointLimit, leg_fk, leg_ik
from rldt_course.hardware.recording import (
    EPISODE_LOG_COLUMNS,
    CommandLog,
    DryRunSession,
    EpisodeRecord,
    EpisodeRewards,
    RecordingRobot,
    episode_log_frame,
    read_command_log,
    read_episode_log,
    write_episode_log,
)

__all__ = [
    "CommandLog", "DryRunSession", "EPISODE_LOG_COLUMNS", "EpisodeRecord", "EpisodeRewards", "FALL_ANGLE_RAD",
    "FALL_FLAG_KEY", "JOINT_LIMITS", "JOINT_NAMES", "JointLimit", "JointLimitError", "KickStance", "NaoqiRobot",
    "NaoqiUnavailableError", "OperatorConsole", "OperatorStop", "RecordingRobot", "RobotFallenError",
    "RobotNotReadyError", "TORSO_ANGLE_X_KEY", "TORSO_ANGLE_Y_KEY", "check_joint_command", "connect_naoqi",
    "episode_log_frame",
    "leg_fk", "leg_ik", "naoqi_image_to_rgb", "read_command_log", "read_episode_log", "write_episode_log",
]
