"""rldt-course: RL-DT (Hester, Quinlan and Stone, ICRA 2010) from a gridworld to a Nao penalty kick.

Importing the package registers its Gymnasium environments under the ``rldt_course/``
namespace, so ``gymnasium.make("rldt_course/GridWorld-v0")`` works afterwards.
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

_ENVIRONMENTS = {
    # The Fig. 2 gridworld (section IV).
    "rldt_course/GridWorld-v0": "rldt_course.envs.gridworld:GridWorldEnv",
    # The penalty kick of section V, simulated in PyBullet with the robot's head camera.
    "rldt_course/NaoPenaltyKick-v0": "rldt_course.envs.penalty_kick:NaoPenaltyKickEnv",
    # The same MDP sampled from the physics-calibrated table of kick outcomes.
    "rldt_course/PenaltyKickTable-v0": "rldt_course.envs.kick_table:PenaltyKickTableEnv",
}

for _env_id, _entry_point in _ENVIRONMENTS.items():
    if _env_id not in registry:
        register(id=_env_id, entry_point=_entry_point)
