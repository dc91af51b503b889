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
# Gymnasium's toy-text domains with factored states, beyond the paper (Gymnasium's own step limits).
_TOY_TEXT = {
    "rldt_course/FactoredTaxi-v0": ("rldt_course.envs.toy_text:FactoredTaxiEnv", 200),
    "rldt_course/FactoredFrozenLake-v0": ("rldt_course.envs.toy_text:FactoredFrozenLakeEnv", 100),
}

for _env_id, _entry_point in _ENVIRONMENTS.items():
    if _env_id not in registry:
        register(id=_env_id, entry_point=_entry_point)
for _env_id, (_entry_point, _max_steps) in _TOY_TEXT.items():
    if _env_id not in registry:
        register(id=_env_id, entry_point=_entry_point, max_episode_steps=_max_steps)
