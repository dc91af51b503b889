"""The compiled kernels a grading child starts from: a private copy of the grader's numba cache.

The course's inner loops (value iteration, reachability, eq. 3, the trees' growth) are numba
kernels with an on-disk cache (``rldt_course.jit``).  A grading child runs with a fresh, empty
home folder, so without help it compiles every kernel again in every child, several seconds
each time, which eats into the exercises' time limits.

The grader itself is trusted.  It fills its own cache once per process (:func:`warm_cache`, a
few seconds on a fresh machine, well under one afterwards) and then gives every child a
*copy* of the cache in the child's own working folder (:func:`seed_child_cache`).  The child may
change its copy as it likes: the grader never loads anything from it, so compiled code written
by student code never runs where scores are computed.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

_warmed = False


def _cache_subfolder(package_dir: Path) -> str:
    """The name numba gives the cache folder of the sources in ``package_dir`` (it hashes the path)."""
    from numba.core.caching import _CacheLocator

    return _CacheLocator.get_suitable_cache_subpath(str(Path(package_dir) / "jit.py"))


def warm_cache() -> None:
    """Compile (or load) every kernel the exercises reach, in this trusted process, once.

    Tiny seeded runs of the agents that plan on the package's models: RL-DT (trees, the
    joint-effect tree), R-MAX, on the gridworld and on a kick table.  Their results are thrown away.
    """
    global _warmed
    if _warmed:
        return
    _warmed = True
    import gymnasium as gym

    from rldt_course.agents import RLDT, RMax
    from rldt_course.experiments import run_episode

    runs = [
        ("rldt_course/GridWorld-v0", {}, RLDT, {}),
        ("rldt_course/GridWorld-v0", {}, RLDT, {"model": "joint-tree"}),
        ("rldt_course/GridWorld-v0", {}, RMax, {}),
        ("rldt_course/PenaltyKickTable-v0", {"ball_offset_mm": None}, RLDT, {}),
    ]
    for env_id, env_kwargs, agent_class, agent_kwargs in runs:
        env = gym.make(env_id, **env_kwargs)
        agent = agent_class(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=0,
                            **agent_kwargs)
        for episode in range(2):
            run_episode(env, agent, seed=episode)
        env.close()


def seed_child_cache(work: Path, child_package_dir: Path, uid_gid: tuple[int, int] | None = None) -> dict[str, str]:
    """Copy the grader's compiled kernels into ``work``; the environment variables that point a child at them.

    Parameters
    ----------
    work : Path
        The child's own working folder.
    child_package_dir : Path
        Where the child imports ``rldt_course`` from (a link in the child's folder: numba names
        the cache folder after the path it sees, so the copy takes that name).
    uid_gid : tuple of int, optional
        Owner to give the copy when the child runs as another user.
    """
    import numba
    from rldt_course import jit  # noqa: F401 - sets numba's cache folder when the user did not

    cache = work / "numba-cache"
    cache.mkdir(exist_ok=True)
    # (numba's folder is jit's fingerprint folder; the child's sources are ours, so it takes the same one.)
    source = Path(numba.config.CACHE_DIR) / _cache_subfolder(Path(jit.__file__).parent)
    target = cache / Path(numba.config.CACHE_DIR).name / _cache_subfolder(child_package_dir)
    if source.is_dir():
        shutil.copytree(source, target, dirs_exist_ok=True)
    if uid_gid is not None:
        for root, dirs, files in os.walk(cache):
            for name in (root, *(os.path.join(root, d) for d in dirs), *(os.path.join(root, f) for f in files)):
                os.chown(name, *uid_gid)
    return {"NUMBA_CACHE_DIR": str(cache)}
