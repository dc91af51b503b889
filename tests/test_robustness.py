"""Installable as users install it, and hardened against bad input and damaged results (issue 14).

Each test names the finding it guards: packaging (dependencies, floors, Python, the wheel's
URDF, calibrate's output), results that are never silently wrong (integrity records, the lock,
workers that die with their parent, Ctrl-C, file modes) and bad input (agents, sizes, kick
tables, output folders, calibrate's arguments, the gridworld, copies of the physics env).
The robot's safety on bad sensor data is tested with the driver, in test_hardware.py.
"""

from __future__ import annotations

import ast
import copy
import logging
import math
import os
import pickle
import re
import signal
import subprocess
import sys
import textwrap
import time
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from gymnasium import spaces

import rldt_course  # noqa: F401  (registers the environments)
from rldt_course import __main__ as cli
from rldt_course import calibration
from rldt_course.agents import QLearning, RLDT, RMax
from rldt_course.envs.gridworld import GridWorldEnv
from rldt_course.envs.kick_table import DEFAULT_TABLE, PenaltyKickTableEnv, load_kick_table
from rldt_course.experiments import (
    FolderInUseError,
    check_path,
    kept_trials,
    load_results,
    lock_folder,
    run_trials,
    trial_path,
)
from rldt_course.report import reproduce

REPO = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
TABLE_ENV = "rldt_course/PenaltyKickTable-v0"
GRID = "rldt_course/GridWorld-v0"


def _floor(name: str) -> tuple[int, ...]:
    for requirement in PYPROJECT["project"]["dependencies"]:
        match = re.fullmatch(rf"{re.escape(name)}\s*>=\s*([0-9.]+)", requirement)
        if match:
            return tuple(int(part) for part in match[1].split("."))
    raise AssertionError(f"{name} has no '>=' floor in pyproject.toml")


# ---------------------------------------------------------------------------------------------
# Packaging
# ---------------------------------------------------------------------------------------------

# Import names of the package's third-party modules, and the distribution that provides each.
DISTRIBUTIONS = {"numpy": "numpy", "scipy": "scipy", "pandas": "pandas", "matplotlib": "matplotlib",
                 "gymnasium": "gymnasium", "pybullet": "pybullet", "joblib": "joblib", "tqdm": "tqdm",
                 "numba": "numba"}
OPTIONAL = {"qi": "robot", "dask": "cluster", "pytest": "test"}  # module -> the extra that installs it


def _imported_modules() -> set[str]:
    modules = set()
    for path in (REPO / "rldt_course").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                modules |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules.add(node.module.split(".")[0])
    return modules - set(sys.stdlib_module_names) - {"rldt_course", "__future__"}


def test_every_third_party_import_is_a_declared_dependency():
    """Finding: scipy is imported but was missing from the dependencies (a wheel failed with No module named 'scipy')."""
    declared = {re.split(r"[<>=! ;\[]", r, maxsplit=1)[0].lower() for r in PYPROJECT["project"]["dependencies"]}
    imported = _imported_modules()
    unknown = imported - set(DISTRIBUTIONS) - set(OPTIONAL)
    assert not unknown, f"add these modules to DISTRIBUTIONS or OPTIONAL and to pyproject.toml: {unknown}"
    missing = {DISTRIBUTIONS[m] for m in imported & set(DISTRIBUTIONS)} - declared
    assert not missing, f"imported but not declared in pyproject.toml: {missing}"


def test_the_robot_extra_installs_qi():
    """Finding: `qi` is optional but had no extra: `pip install rldt-course[robot]`."""
    extras = PYPROJECT["project"]["optional-dependencies"]
    for module, extra in OPTIONAL.items():
        assert any(r.startswith(module) for r in extras[extra]), f"[{extra}] must install {module}"


def test_the_joblib_floor_has_generator_unordered():
    """Finding: joblib>=1.3 was too low; return_as='generator_unordered' needs 1.4 (the floors job installs it)."""
    assert "generator_unordered" in (REPO / "rldt_course" / "experiments.py").read_text()
    assert _floor("joblib") >= (1, 4)


def test_the_python_claimed_is_one_environment_txt_installs_on():
    """Finding: requires-python and the README claimed 3.10, but environment.txt's numpy 2.3.5 needs 3.11."""
    assert PYPROJECT["project"]["requires-python"].replace(" ", "") == ">=3.11"
    pins = dict(line.split("==") for line in (REPO / "environment.txt").read_text().splitlines()
                if line and not line.startswith("#"))
    assert tuple(int(v) for v in pins["numpy"].split(".")[:2]) >= (2, 3)  # numpy 2.3 needs Python 3.11
    readme = (REPO / "README.md").read_text()
    assert "3.10 or newer" not in readme and "Python 3.11 or newer" in readme
    assert "3.13" in readme and "from source" in readme  # pybullet's build on 3.13 is documented
    assert "Python 3.10+" not in (REPO / "environment.txt").read_text()


def test_every_floor_is_checked_by_the_lowest_versions_job_in_ci():
    """Finding: the floors were never installed; CI now installs each dependency at its floor."""
    run = (REPO / ".ci" / "run").read_text()
    assert ".ci/lowest_versions" in run and ".ci/wheel_check" in run
    script = (REPO / ".ci" / "lowest_versions").read_text()
    assert "pyproject.toml" in script and "==" in script  # the floors come from pyproject.toml, pinned


def test_calibrate_writes_to_the_current_folder_by_default_not_into_the_package(monkeypatch):
    """Finding: calibrate's default --out pointed inside site-packages (rldt_course/data)."""
    captured = {}

    class Stop(Exception):
        pass

    def record(offsets, **options):
        captured.update(options)
        raise Stop
    monkeypatch.setattr(calibration, "calibrate", record)
    with pytest.raises(Stop):
        calibration.main(["--offsets", "30", "--kicks", "1"])
    assert captured["out"] == calibration.DEFAULT_OUT == Path("kick_table.npz")  # relative: where the command runs
    package = Path(calibration.__file__).resolve().parent
    assert package not in Path(captured["out"]).resolve().parents


def test_the_urdf_is_found_in_the_checkout_and_the_build_step_copies_it():
    """Finding: the wheel carried no URDF; setup.py copies robots/nao_urdf/*.urdf into the built package."""
    from rldt_course.nao import urdf

    assert urdf.urdf_path() == (REPO / "robots" / "nao_urdf" / "nao.urdf").resolve()
    assert urdf.PACKAGED_URDF.relative_to(Path(urdf.__file__).resolve().parents[1]) == Path("data/nao_urdf/nao.urdf")
    setup = (REPO / "setup.py").read_text()
    assert "robots" in setup and "nao_urdf" in setup and "build_py" in setup
    assert "robots/nao_urdf/*.urdf" in (REPO / "MANIFEST.in").read_text()  # the sdist carries it too
    # The copy is never committed, so it cannot drift from the source.
    assert not (REPO / "rldt_course" / "data" / "nao_urdf").exists()


@pytest.mark.slow
def test_the_wheel_carries_the_urdf_the_tables_and_declares_scipy(tmp_path):
    """Finding: the wheel lacked the URDF and scipy; built here, it has both, and finds its own URDF."""
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--wheel-dir",
                            str(tmp_path / "dist"), str(REPO)], capture_output=True, text=True, timeout=300)
    if build.returncode != 0 and "No matching distribution" in build.stderr:
        pytest.skip("no package index to fetch setuptools for the isolated build")
    assert build.returncode == 0, build.stderr
    for leftover in ("build", "rldt_course.egg-info"):
        subprocess.run(["rm", "-rf", str(REPO / leftover)], check=False)
    (wheel,) = (tmp_path / "dist").glob("rldt_course-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        assert archive.read("rldt_course/data/nao_urdf/nao.urdf") == (REPO / "robots/nao_urdf/nao.urdf").read_bytes()
        assert {"rldt_course/data/kick_table.npz", "rldt_course/data/kick_table_fixed_ball.npz"} <= names
        metadata = archive.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
        archive.extractall(tmp_path / "site")
    assert "Requires-Dist: scipy" in metadata and "Requires-Python: >=3.11" in metadata
    assert 'Requires-Dist: qi>=3.1.5; extra == "robot"' in metadata
    # Imported from the unpacked wheel (no checkout around it), the URDF is the wheel's copy.
    code = "from rldt_course.nao import urdf; print(urdf.urdf_path())"
    found = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                           env={**os.environ, "PYTHONPATH": str(tmp_path / "site")}, timeout=60)
    assert found.returncode == 0, found.stderr
    assert Path(found.stdout.strip()) == (tmp_path / "site" / "rldt_course/data/nao_urdf/nao.urdf").resolve()


# ---------------------------------------------------------------------------------------------
# Results that are never silently wrong
# ---------------------------------------------------------------------------------------------


def table_trials(out_dir, agent=QLearning, **options):
    options.setdefault("n_trials", 2)
    options.setdefault("n_episodes", 5)
    return run_trials(agent, TABLE_ENV, n_jobs=1, progress=False, out_dir=out_dir, **options)


@pytest.mark.parametrize("cut", [6, 10, 14, 20])
def test_a_trial_file_cut_short_is_recomputed_and_the_log_names_it(tmp_path, caplog, cut):
    """Finding: a trial CSV cut by 6-14 bytes was accepted (final_leg_mm 160.0 read as 1.0); by 20 it crashed unnamed."""
    full = table_trials(tmp_path)
    path = trial_path(tmp_path, "Q-LEARNING", 1)
    data = path.read_bytes()
    path.write_bytes(data[:-cut])
    with caplog.at_level(logging.WARNING, logger="rldt_course.experiments"):
        again = table_trials(tmp_path)
    pd.testing.assert_frame_equal(again, full)
    assert str(path) in caplog.text and "again" in caplog.text
    assert path.read_bytes() == data  # recomputed, byte for byte


def test_a_trial_file_without_its_integrity_record_is_recomputed(tmp_path, caplog):
    full = table_trials(tmp_path)
    check_path(trial_path(tmp_path, "Q-LEARNING", 0)).unlink()
    with caplog.at_level(logging.WARNING, logger="rldt_course.experiments"):
        pd.testing.assert_frame_equal(table_trials(tmp_path), full)
    assert "no integrity record" in caplog.text


def test_load_results_refuses_a_damaged_trial_file_and_names_it(tmp_path):
    table_trials(tmp_path)
    path = trial_path(tmp_path, "Q-LEARNING", 0)
    data = bytearray(path.read_bytes())
    data[-5] = ord("7") if data[-5] != ord("7") else ord("8")  # one digit of the last row changed
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=re.escape(str(path)) + ".*run the same"):
        load_results(tmp_path)


def test_trial_files_are_written_0644_like_every_other_output(tmp_path):
    """Finding: trial CSVs were 0600 (from mkstemp) while every other output is 0644."""
    previous = os.umask(0o022)
    try:
        table_trials(tmp_path, n_trials=1)
        other = tmp_path / "other.txt"
        other.write_text("x")
    finally:
        os.umask(previous)
    path = trial_path(tmp_path, "Q-LEARNING", 0)
    for file in (path, check_path(path)):
        assert file.stat().st_mode & 0o777 == other.stat().st_mode & 0o777 == 0o644
    assert not list(tmp_path.glob("*.tmp"))


def test_a_second_run_on_the_same_folder_is_told_it_is_in_use(tmp_path):
    """Finding: two reproduce runs with the same --out both did all the work."""
    with lock_folder(tmp_path):  # the first run
        with pytest.raises(FolderInUseError, match=f"{re.escape(str(tmp_path))} is in use by another run \\(pid {os.getpid()}\\)"):
            reproduce(tmp_path, env="gridworld", quick=True, jobs=1, progress=False)
        with pytest.raises(FolderInUseError, match="in use"):
            run_trials(QLearning, GRID, n_trials=1, n_episodes=1, out_dir=tmp_path, progress=False)
        assert not list(tmp_path.rglob("*-trial*.csv"))  # nothing was run
    with lock_folder(tmp_path):  # free again once the first run is done
        pass


@pytest.mark.slow
def test_the_command_line_says_the_folder_is_in_use_and_a_killed_run_leaves_no_stale_lock(tmp_path):
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(f"""
            import sys, time
            from rldt_course.experiments import lock_folder
            with lock_folder({str(tmp_path)!r}):
                print("locked", flush=True)
                time.sleep(60)
        """)], stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(REPO)})
    try:
        assert holder.stdout.readline().strip() == "locked"
        result = subprocess.run([sys.executable, "-m", "rldt_course", "reproduce", "--env", "gridworld", "--quick",
                                 "--out", str(tmp_path)], capture_output=True, text=True, timeout=120,
                                env={**os.environ, "PYTHONPATH": str(REPO)})
        assert result.returncode == 1 and f"is in use by another run (pid {holder.pid})" in result.stderr
        assert "Traceback" not in result.stderr and not list(tmp_path.rglob("*-trial*.csv"))
    finally:
        holder.kill()
        holder.wait()
    with lock_folder(tmp_path):  # the killed run's lock went with it
        pass


def test_ctrl_c_says_how_many_trials_were_kept_and_how_to_resume(tmp_path, monkeypatch, capsys):
    """Finding: Ctrl-C gave a raw KeyboardInterrupt traceback."""
    table_trials(tmp_path / "experiment1", n_trials=3)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr("rldt_course.report.reproduce", interrupted)
    assert cli.main(["reproduce", "--out", str(tmp_path)]) == 130
    assert "interrupted: 3 trials kept; rerun the same command to resume" in capsys.readouterr().err
    assert kept_trials(tmp_path) == 3


@pytest.mark.slow
def test_ctrl_c_of_a_real_run_prints_the_message_without_a_traceback(tmp_path):
    # Far more trials than are run before the interrupt: once started, the gridworld's trials finish at about 80 a
    # second, so a run of 30 trials a loaded machine could finish between the poll that saw two and the signal.
    # A user's Ctrl-C reaches a process whose SIGINT is at its default.  A test run started in the background by a
    # shell without job control has SIGINT ignored, which a child inherits (and Python then keeps ignoring it): the
    # child puts Python's handler back before it runs the command.
    launcher = ("import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
                "runpy.run_module('rldt_course', run_name='__main__', alter_sys=True)")
    process = subprocess.Popen([sys.executable, "-c", launcher, "reproduce", "--env", "gridworld", "--trials",
                                "2000", "--out", str(tmp_path), "--jobs", "2", "--no-progress"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**os.environ, "PYTHONPATH": str(REPO)})
    deadline = time.monotonic() + 120
    while len(list(tmp_path.rglob("*-trial*.csv.check"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert process.poll() is None, "the run ended before it was interrupted: " + process.communicate()[1]
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    match = re.search(r"interrupted: (\d+) trials kept; rerun the same command to resume", err)
    assert match and int(match[1]) >= 2, err
    assert "Traceback" not in err and process.returncode == 130
    assert int(match[1]) == kept_trials(tmp_path)


WORKER_SCRIPT = """
import os, sys, time
from pathlib import Path
from rldt_course.experiments import run_trials

def slow_agent(env, seed):
    (Path(sys.argv[1]) / str(os.getpid())).touch()
    time.sleep(600)

run_trials(slow_agent, "rldt_course/GridWorld-v0", n_trials=2, n_episodes=1, n_jobs=2, progress=False, algorithm="slow")
"""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads worker states from /proc")
def test_workers_exit_when_the_parent_is_killed(tmp_path):
    """Finding: after SIGKILL of reproduce, the loky workers kept running (about 260 MB, 9 minutes or more)."""
    script = tmp_path / "run.py"
    script.write_text(WORKER_SCRIPT)
    pids = tmp_path / "pids"
    pids.mkdir()
    parent = subprocess.Popen([sys.executable, str(script), str(pids)], env={**os.environ, "PYTHONPATH": str(REPO)})
    deadline = time.monotonic() + 120
    while len(list(pids.iterdir())) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    workers = [int(p.name) for p in pids.iterdir()]
    assert len(workers) == 2 and all(_alive(pid) for pid in workers)
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 20
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    alive = [pid for pid in workers if _alive(pid)]
    for pid in alive:
        os.kill(pid, signal.SIGKILL)
    assert not alive, "workers outlived their parent"


# ---------------------------------------------------------------------------------------------
# Bad input: the agents
# ---------------------------------------------------------------------------------------------

GRID_SPACES = (spaces.MultiDiscrete([5, 5]), spaces.Discrete(4))


@pytest.mark.parametrize("agent", [RLDT, RMax])
@pytest.mark.parametrize("rmax", [math.nan, -5.0, 0.0, math.inf, "ten"])
def test_a_bad_rmax_is_refused(agent, rmax):
    """Finding: RLDT(rmax=nan) and rmax=-5 were accepted (exploration skipped); RMax(rmax=nan) failed in numpy."""
    with pytest.raises(ValueError, match="rmax"):
        agent(*GRID_SPACES, rmax=rmax)


@pytest.mark.parametrize("agent", [RLDT, RMax])
@pytest.mark.parametrize("gamma", [1.0, 1.5, -0.1, math.nan])
def test_a_discount_the_planners_cannot_use_is_refused(agent, gamma):
    """Finding: gamma=1.0 raised ZeroDivisionError."""
    with pytest.raises(ValueError, match="gamma"):
        agent(*GRID_SPACES, rmax=10.0, gamma=gamma)


def test_q_learning_takes_an_undiscounted_task_but_not_a_bad_gamma():
    QLearning(*GRID_SPACES, gamma=1.0)
    with pytest.raises(ValueError, match="gamma"):
        QLearning(*GRID_SPACES, gamma=math.nan)


@pytest.mark.parametrize("agent", [RLDT, RMax, QLearning])
@pytest.mark.parametrize("reward", [math.nan, math.inf, -math.inf])
def test_a_non_finite_reward_is_refused_before_it_is_learned(agent, reward):
    """Finding: a NaN reward was stored silently by QLearning and reported by RMax as a convergence problem."""
    learner = agent(*GRID_SPACES, rmax=10.0, seed=0)
    before = learner.q_.copy()
    with pytest.raises(ValueError, match="finite"):
        learner.observe(np.array([4, 0]), 0, reward, np.array([3, 0]), False, False)
    assert np.array_equal(learner.q_, before)
    learner.observe(np.array([4, 0]), 0, -1.0, np.array([3, 0]), False, False)  # still usable
    assert np.isfinite(learner.q_).all()


def test_run_trials_on_a_box_space_names_the_real_problem():
    """Finding: run_trials(RLDT, 'CartPole-v1') said 'needs rmax' and hid the Box space."""
    for agent in (RLDT, RMax, QLearning):
        with pytest.raises(ValueError, match="Box.*not Discrete or MultiDiscrete"):
            run_trials(agent, "CartPole-v1", n_trials=1, n_episodes=1, n_jobs=1, progress=False)


@pytest.mark.parametrize("agent", [RLDT, RMax, QLearning])
def test_a_state_space_too_large_to_tabulate_is_refused_with_the_estimate(agent):
    """Finding: MultiDiscrete([1e6, 1e6]) raised a raw MemoryError for 21.8 TiB."""
    started = time.perf_counter()
    with pytest.raises(ValueError, match=r"GiB.*MultiDiscrete\(\[1000000, 1000000\]\)"):
        agent(spaces.MultiDiscrete([10**6, 10**6]), spaces.Discrete(3), rmax=20.0)
    assert time.perf_counter() - started < 1.0  # refused from the estimate, nothing was allocated
    with pytest.raises(ValueError, match="GiB"):  # beyond int64: the size is computed exactly
        agent(spaces.MultiDiscrete([2**40, 2**40]), spaces.Discrete(3), rmax=20.0)


# ---------------------------------------------------------------------------------------------
# Bad input: reproduce, kick tables, output folders
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("option", ["trials", "fixed_episodes", "random_episodes"])
@pytest.mark.parametrize("value", [0, -3, 2.5, True])
def test_reproduce_refuses_zero_and_other_bad_sizes(tmp_path, option, value):
    """Finding: reproduce(trials=0) from Python silently ran 30 trials."""
    with pytest.raises(ValueError, match=option):
        reproduce(tmp_path, quick=True, jobs=1, progress=False, **{option: value})
    assert not list(tmp_path.rglob("*.csv"))


def _damaged_tables(tmp_path: Path) -> dict[str, Path]:
    data = DEFAULT_TABLE.read_bytes()
    tables = {}
    for name, content in (("truncated", data[: len(data) // 2]), ("empty", b""), ("cut-by-1", data[:-1])):
        tables[name] = tmp_path / f"{name}.npz"
        tables[name].write_bytes(content)
    table = load_kick_table()
    edits = {
        "goals-above-kicks": lambda t: t.goals.__setitem__((0, 8), t.kicks[0, 8] + 1),
        "negative-counts": lambda t: t.misses.__setitem__((3, 8), -1),
        "start-index-999": lambda t: setattr(t, "start_index", 999),
        "leg-bin-off-the-feature": lambda t: t.leg_bins.__setitem__(0, 10**6),
        "offsets-not-increasing": lambda t: t.offsets_mm.__setitem__(1, t.offsets_mm[0]),
    }
    for name, edit in edits.items():
        copy_ = copy.deepcopy(table)
        edit(copy_)
        tables[name] = copy_.save(tmp_path / f"{name}.npz")
    return tables


def test_damaged_and_invalid_kick_tables_are_clear_errors_at_load(tmp_path):
    """Finding: truncated, empty or bit-flipped tables gave BadZipFile/EOFError; goals > kicks, negative counts
    and start_index=999 were accepted."""
    for name, path in _damaged_tables(tmp_path).items():
        with pytest.raises(ValueError, match=re.escape(str(path)) + ".*calibrate"):
            load_kick_table(path)
        with pytest.raises(ValueError, match="calibrate"):
            PenaltyKickTableEnv(table=path)


def test_every_single_bit_flip_in_a_table_is_refused_or_harmless(tmp_path):
    data = bytearray(DEFAULT_TABLE.read_bytes())
    original = load_kick_table(DEFAULT_TABLE)
    path = tmp_path / "flipped.npz"
    refused = 0
    for position in np.random.default_rng(0).choice(len(data), size=120, replace=False):
        flipped = bytearray(data)
        flipped[position] ^= 0x10
        path.write_bytes(bytes(flipped))
        try:
            table = load_kick_table(path)
        except ValueError as error:
            assert str(path) in str(error)
            refused += 1
            continue
        # A flip the zip format does not check (a timestamp, a comment) must leave the counts as they were.
        for name in ("kicks", "goals", "misses", "kick_falls", "arrivals", "move_falls", "ball_bins", "leg_bins"):
            assert np.array_equal(getattr(table, name), getattr(original, name)), (position, name)
    # The compressed data is checked (CRC-32): every flip there is caught.  The rest land in the zip's
    # headers (names, timestamps), a larger share of a small table (the shipped one is about 4 kB).
    assert refused > 0.75 * 120


def test_a_bad_kick_table_on_the_command_line_is_a_usage_error(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(DEFAULT_TABLE.read_bytes()[:100])
    with pytest.raises(SystemExit) as caught:
        cli.main(["reproduce", "--quick", "--kick-table", str(bad), "--out", str(tmp_path / "out"), "--jobs", "1"])
    assert caught.value.code == 2
    assert "is not a kick table" in capsys.readouterr().err


def test_out_dev_null_and_other_non_folders_are_usage_errors(tmp_path, capsys):
    """Finding: --out /dev/null gave a FileExistsError traceback."""
    a_file = tmp_path / "a-file"
    a_file.write_text("")
    for out in ("/dev/null", str(a_file)):
        with pytest.raises(SystemExit) as caught:
            cli.main(["reproduce", "--quick", "--env", "gridworld", "--out", out])
        assert caught.value.code == 2
        assert "is not a folder" in capsys.readouterr().err
        with pytest.raises(ValueError, match="not a folder"):
            run_trials(QLearning, GRID, n_trials=1, n_episodes=1, out_dir=out, progress=False)


@pytest.mark.parametrize("arguments, message", [
    (["--offsets", ""], "no offset"),
    (["--offsets", "30,10"], "increasing"),
    (["--offsets", "nan"], "finite"),
    (["--offsets", "5000"], "within"),
    (["--jobs", "0"], "--jobs"),
    (["--seed", "-1"], "--seed"),
    (["--kicks", "0"], "--kicks"),
    (["--out", "/"], "not a file"),
])
def test_calibrate_checks_its_arguments_before_any_worker_starts(monkeypatch, capsys, arguments, message):
    """Finding: calibrate --offsets "", 30,10, nan, 5000, --jobs 0 and --seed -1 gave tracebacks (some after the
    workers started)."""
    def no_workers(*args, **kwargs):
        raise AssertionError("the sweep started")
    monkeypatch.setattr(calibration, "calibrate", no_workers)
    with pytest.raises(SystemExit) as caught:
        calibration.main(arguments)
    assert caught.value.code == 2
    assert message in capsys.readouterr().err


def test_calibrate_from_python_refuses_a_bad_seed_and_jobs_before_workers():
    for options, message in (({"seed": -1}, "seed"), ({"n_jobs": 0}, "n_jobs")):
        with pytest.raises(ValueError, match=message):
            calibration.calibrate([30.0], kicks=1, progress=False, **options)


# ---------------------------------------------------------------------------------------------
# Bad input: the gridworld and copies of the physics env
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("options, message", [
    ({"max_steps": 0}, "max_steps"),
    ({"max_steps": 2.5}, "max_steps"),
    ({"step_reward": math.nan}, "step_reward"),
    ({"goal_reward": math.inf}, "goal_reward"),
    ({"goal": (4, 0)}, "goal .* is the start"),
    ({"east_walls": [(2, 0), (7, 1)]}, r"east_walls \[\(7, 1\)\]"),
    ({"north_walls": [(-1, 0)]}, "north_walls"),
    ({"start": (5, 0)}, "start"),
])
def test_gridworld_refuses_layouts_that_make_no_mdp(options, message):
    """Finding: GridWorld accepted max_steps=0, step_reward=nan, a goal equal to the start and walls off the grid."""
    with pytest.raises(ValueError, match=message):
        GridWorldEnv(**options)


@pytest.mark.physics
def test_the_physics_env_refuses_to_be_pickled_or_copied_and_the_original_keeps_working():
    """Finding: a pickled or deep-copied physics env shared its PyBullet client (MOVEs on the copy moved the original)."""
    import gymnasium as gym

    from rldt_course.envs.penalty_kick import MOVE_OUT

    env = gym.make("rldt_course/NaoPenaltyKick-v0")
    try:
        env.reset(seed=0)
        for attempt in (lambda: pickle.dumps(env.unwrapped), lambda: copy.deepcopy(env), lambda: copy.copy(env.unwrapped)):
            with pytest.raises(TypeError, match="cannot be pickled or copied.*gymnasium.make"):
                attempt()
        _, _, terminated, _, info = env.step(MOVE_OUT)
        assert "foot_shift_mm" in info
    finally:
        env.close()
