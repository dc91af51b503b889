"""The grading child starts from a private copy of the grader's compiled kernels (grading/compiled_code.py)."""

import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numba
import numpy as np
import pytest

from rldt_course import jit
from rldt_course.grading import compiled_code

PACKAGE_DIR = Path(jit.__file__).resolve().parent

CHILD = textwrap.dedent("""
    import gymnasium as gym, numba
    import rldt_course, rldt_course.planning as planning, rldt_course.models as models, rldt_course.tree_engine as engine
    import rldt_course.kept_routing as kept_routing, rldt_course.tree_group as group
    from rldt_course.agents import RLDT
    from rldt_course.experiments import run_episode
    assert rldt_course.__file__.startswith(LINK_DIR), rldt_course.__file__
    env = gym.make("rldt_course/GridWorld-v0")
    agent = RLDT(env.observation_space, env.action_space, rmax=env.unwrapped.max_reward, seed=0)
    for episode in range(2):
        run_episode(env, agent, seed=episode)
    hits = misses = 0
    for module in (planning, models, engine, kept_routing, group):
        for value in vars(module).values():
            if isinstance(value, numba.core.registry.CPUDispatcher) and value.signatures:
                hits += sum(value.stats.cache_hits.values())
                misses += sum(value.stats.cache_misses.values())
    print(hits, misses)
""")


def run_child(tmp_path, environment):
    link_dir = tmp_path / "packages"
    link_dir.mkdir(exist_ok=True)
    link = link_dir / "rldt_course"
    if not link.exists():
        link.symlink_to(PACKAGE_DIR, target_is_directory=True)
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env.update(environment, HOME=str(tmp_path / "home"), PYTHONPATH=str(link_dir))
    code = f"LINK_DIR = {str(link_dir)!r}\n" + CHILD
    done = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    return tuple(int(x) for x in done.stdout.split()[-2:])


@pytest.mark.slow
def test_a_child_loads_the_kernels_instead_of_compiling_them(tmp_path):
    compiled_code.warm_cache()
    work = tmp_path / "work"
    work.mkdir()
    environment = compiled_code.seed_child_cache(work, tmp_path / "packages" / "rldt_course")
    hits, misses = run_child(tmp_path, environment)
    assert hits > 0 and misses == 0, f"{hits} kernels loaded, {misses} compiled in the child"


@pytest.mark.slow
def test_without_the_copy_a_child_compiles(tmp_path):
    # The check above can fail: a child with an empty cache of its own compiles every kernel it calls.
    (tmp_path / "empty").mkdir()
    hits, misses = run_child(tmp_path, {"NUMBA_CACHE_DIR": str(tmp_path / "empty")})
    assert misses > 0 and hits == 0


def test_the_child_gets_a_copy_never_the_graders_cache(tmp_path):
    compiled_code.warm_cache()
    work = tmp_path / "work"
    work.mkdir()
    environment = compiled_code.seed_child_cache(work, tmp_path / "packages" / "rldt_course")
    child_cache = Path(environment["NUMBA_CACHE_DIR"])
    assert child_cache.is_relative_to(work)
    grader_cache = Path(numba.config.CACHE_DIR).resolve()
    assert not child_cache.resolve().is_relative_to(grader_cache)
    copied = [p for p in child_cache.rglob("*") if p.is_file()]
    assert copied, "nothing was copied: the grader's cache is empty after warm_cache()"
    before = {p: p.read_bytes() for p in (grader_cache / compiled_code._cache_subfolder(PACKAGE_DIR)).iterdir()}
    for path in copied:
        path.write_bytes(b"tampered")  # what student code could do to its copy
    assert {p: p.read_bytes() for p in before} == before


# --- The cache folder follows the compiled sources (jit.sources_fingerprint) ----------------------------------


def _copy_of_the_sources(tmp_path):
    copy = tmp_path / "rldt_course"
    shutil.copytree(PACKAGE_DIR, copy, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return copy


def test_the_cache_folder_is_named_after_the_compiled_sources():
    assert Path(numba.config.CACHE_DIR).name == jit.FINGERPRINT_PREFIX + jit.sources_fingerprint()


def test_importing_jit_again_keeps_the_folder():
    folder = numba.config.CACHE_DIR
    assert jit._cache_folder() == folder


def test_a_change_to_a_module_a_kernel_calls_changes_the_fingerprint(tmp_path):
    # numba itself would keep tree_group's cached kernels, which hold tree_engine's code, after tree_engine.py changed.
    copy = _copy_of_the_sources(tmp_path)
    before = jit.sources_fingerprint(copy)
    assert before == jit.sources_fingerprint(PACKAGE_DIR)  # a copy of the same sources: the same folder
    engine = copy / "tree_engine.py"
    engine.write_text(engine.read_text().replace("TIE_TOLERANCE = 256", "TIE_TOLERANCE = 512"))
    assert jit.sources_fingerprint(copy) != before


def test_a_change_to_a_module_without_kernels_keeps_the_fingerprint(tmp_path):
    copy = _copy_of_the_sources(tmp_path)
    before = jit.sources_fingerprint(copy)
    for module in (copy / "envs" / "kick_table.py", copy / "grading" / "compiled_code.py"):  # (the latter names jit)
        module.write_text(module.read_text() + "\n# an edit that compiles nothing\n")
    assert jit.sources_fingerprint(copy) == before


def test_folders_of_old_sources_are_removed_once_stale(tmp_path):
    old, recent, current, other = (tmp_path / name for name in ("src-old", "src-recent", "src-current", "keep-me"))
    for folder in (old, recent, current, other):
        folder.mkdir()
        (folder / "index.nbi").write_bytes(b"")
    long_ago = time.time() - (jit.STALE_AFTER_DAYS + 1) * 86400
    for folder in (old, current, other):
        os.utime(folder, (long_ago, long_ago))
    jit._remove_stale_folders(tmp_path, current)  # a folder the user chose: only the fingerprint folders
    assert not old.exists()
    assert recent.exists() and current.exists() and other.exists()
    jit._remove_stale_folders(tmp_path, current, everything=True)  # the course's own: numba's old folders too
    assert not other.exists()
    assert recent.exists() and current.exists()


# --- jit.entry_point types arrays by what numba types them by -------------------------------------------------
def _array_kinds():
    c = np.zeros((4, 3))
    read_only = np.zeros(5, dtype=np.int32)
    read_only.flags.writeable = False
    unaligned = np.frombuffer(np.zeros(41, dtype=np.uint8).data, dtype=np.float64, count=5, offset=1)
    return [c, np.asfortranarray(c), c[:, ::2], c[0], np.zeros(5, dtype=np.bool_), read_only, unaligned,
            np.zeros((2, 2, 2), dtype=np.int32), np.zeros(0), c.T]


def test_entry_point_types_each_array_as_numba_does():
    dispatcher = numba.njit(lambda a: a.shape[0])
    for array in _array_kinds():
        assert jit._argument_type(dispatcher, array) == dispatcher.typeof_pyval(array)
        assert jit._argument_type(dispatcher, array) == dispatcher.typeof_pyval(array)  # (remembered, the same)
    for value in (3, 2.5, True, 2**63):
        assert jit._argument_type(dispatcher, value) == dispatcher.typeof_pyval(value)


def test_entry_point_finds_the_code_the_dispatcher_runs():
    dispatcher = numba.njit(lambda a, n: a.shape[0] + n)
    kinds = _array_kinds()
    for array in kinds:
        dispatcher(array, 1)
    for array in kinds:
        call = jit.entry_point(dispatcher, (array, 1))
        assert call is not dispatcher and call(array, 1) == array.shape[0] + 1
    assert jit.entry_point(dispatcher, (np.zeros(3, dtype=np.complex64), 1)) is dispatcher  # (never compiled for)
