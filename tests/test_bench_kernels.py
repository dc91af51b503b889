"""The kernel-by-kernel profile (benchmarks/bench_kernels.py): numba's code named for perf, and the report summed."""

from __future__ import annotations

import collections
import io
import re
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/ is not part of the package
from benchmarks import bench_kernels  # noqa: E402


def test_the_functions_of_numbas_object_code_are_read_with_their_sizes():
    @numba.njit  # (compiled here, not loaded from a cache: numba keeps its object code)
    def doubled(values):
        return values * 2.0

    doubled(np.ones(3))
    library = next(iter(doubled.overloads.values())).library
    functions = dict(bench_kernels.elf_functions(library._get_compiled_object()))
    named = [symbol for symbol in functions if "doubled" in symbol]
    assert named and all(functions[symbol] > 0 for symbol in named)
    with pytest.raises(ValueError, match="ELF"):
        bench_kernels.elf_functions(b"not an object")


def test_numbas_names_are_made_readable():
    mangled = "_ZN11rldt_course10tree_group15_add_transitionB4v139B40c8tJTIeFIjxB2IKSgI4CrvQClQZ6FcpCShpgEU0AEN5numba5"
    assert bench_kernels.readable_name(mangled) == "rldt_course.tree_group._add_transition"
    assert bench_kernels.readable_name("NRT_incref") == "NRT_incref"


@pytest.mark.slow
def test_the_perf_map_names_the_kernels_of_a_step(tmp_path):
    # In a process of its own: the kernels are loaded (from the cache) after the log of their objects starts.
    script = (
        "import sys; from pathlib import Path; sys.path.insert(0, sys.argv[2])\n"
        "from benchmarks import bench_kernels as b\n"
        "log = b._ObjectCodeLog()\n"
        "from rldt_course.agents import RLDT\n"
        "from rldt_course.experiments import run_trial\n"
        "run_trial(RLDT, b.ENV_ID, trial=0, n_episodes=40, env_kwargs=b.ENV_KWARGS)\n"
        "log.close()\n"
        "b.write_perf_map(b.perf_map_entries(log), Path(sys.argv[1]))\n"
    )
    path = tmp_path / "perf.map"
    subprocess.run([sys.executable, "-c", script, str(path), str(bench_kernels.ROOT)], check=True, timeout=600)
    rows = [line.split(" ", 2) for line in path.read_text().splitlines()]
    names = {name for _, _, name in rows}
    for kernel in ("rldt_course.tree_group._add_transition", "rldt_course.planning._resumed_sweeps",
                   "rldt_course.agents.compiled_act._check_and_plan", "NRT_incref", "NRT_decref"):
        assert kernel in names
    spans = sorted((int(address, 16), int(size, 16)) for address, size, _ in rows)
    assert all(size > 0 for _, size in spans)
    assert all(start + size <= following for (start, size), (following, _) in zip(spans, spans[1:]))  # no overlap


def test_the_report_is_summed_by_part():
    report = "\n".join([
        "# Overhead  Shared Object  Symbol",
        "    20.00%  [JIT] tid 7    [.] rldt_course.planning._resumed_sweeps      -      -",
        "     5.00%  [JIT] tid 7    [.] NRT_incref                                -      -",
        "     3.00%  [JIT] tid 7    [.] NRT_decref                                -      -",
        "     2.00%  [JIT] tid 7    [.] 0x00007f0000000010                        -      -",
        "    30.00%  libpython3.11.so.1.0  [.] _PyEval_EvalFrameDefault          -      -",
        "     1.50%  libpython3.11.so.1.0  [.] _Py_dict_lookup                   -      -",
        "     4.00%  libc.so.6      [.] malloc                                    -      -",
        "     1.00%  [kernel.kallsyms]  [k] do_user_addr_fault                   -      -",
        "     0.50%  _multiarray_umath.cpython-311-x86_64-linux-gnu.so  [.] PyArray_NewFromDescr  -  -",
    ])
    parts = bench_kernels.parts_of_report(report)
    assert parts["rldt_course.planning._resumed_sweeps"] == pytest.approx(20.0)
    assert parts["numba's reference counting (NRT_incref, NRT_decref)"] == pytest.approx(8.0)
    assert parts["other compiled code (numba's runtime, typed lists)"] == pytest.approx(2.0)
    assert parts["the Python interpreter"] == pytest.approx(31.5)
    assert parts["the C library (malloc, memcpy)"] == pytest.approx(4.0)
    assert parts["the operating system"] == pytest.approx(1.0)
    assert parts["numpy"] == pytest.approx(0.5)


def test_without_perf_it_says_why_and_profiles_nothing(monkeypatch, capsys):
    monkeypatch.setattr(bench_kernels.shutil, "which", lambda name: None)
    bench_kernels.main([])
    assert "perf is not installed; nothing profiled" in capsys.readouterr().out


def test_the_profiled_process_exits_only_once_the_profiler_has_stopped(monkeypatch, capsys, tmp_path):
    # Its shutdown (a full garbage collection, numba's and LLVM's teardown) is no part of the step: sampled with the
    # trials, it took a fifth of the samples.  So after "done" it waits for a second line before it returns.
    import pandas as pd

    from rldt_course import experiments

    events = []
    monkeypatch.setattr(experiments, "run_trial", lambda *args, **kwargs: pd.DataFrame({"steps": [5, 5]}))
    monkeypatch.setattr(bench_kernels, "write_perf_map", lambda entries, path: events.append("map"))
    monkeypatch.setattr(bench_kernels, "perf_map_entries", lambda log: {})

    class Lines:
        def readline(self):
            events.append(("read", capsys.readouterr().out))
            return "line\n"

    monkeypatch.setattr(sys, "stdin", Lines())
    bench_kernels._child(trials=2, n_episodes=3)
    assert events[0] == "map"
    assert [event[0] for event in events[1:]] == ["read", "read"]
    assert events[1][1] == "ready\n"  # the profiler attaches after the warm-up
    assert events[2][1].startswith("done ") and events[2][1].split()[2] == "20"  # and stops before the exit


def test_the_profiled_process_runs_the_agent_and_the_trials_asked_for(monkeypatch):
    # --agent q-learning profiles Q-learning's step on the same workload: the share of the environment and the loop.
    import pandas as pd

    from rldt_course import experiments
    from rldt_course.agents import QLearning, RLDT

    runs = []
    monkeypatch.setattr(experiments, "run_trial", lambda agent, *args, trial, **kwargs:
                        runs.append((agent, trial)) or pd.DataFrame({"steps": [5]}))
    monkeypatch.setattr(bench_kernels, "write_perf_map", lambda entries, path: None)
    monkeypatch.setattr(bench_kernels, "perf_map_entries", lambda log: {})
    monkeypatch.setattr(sys, "stdin", io.StringIO("go\nstop\n"))
    bench_kernels._child(trials=2, n_episodes=3, agent_name="q-learning")
    # The warm-up (trial 1), then the timed trials: trial 0 each time, the workload the step ratio times.
    assert runs == [(QLearning, 1), (QLearning, 0), (QLearning, 0)]
    runs.clear()
    monkeypatch.setattr(sys, "stdin", io.StringIO("go\nstop\n"))
    bench_kernels._child(trials=2, n_episodes=3, varied=True)
    assert runs == [(RLDT, 1), (RLDT, 0), (RLDT, 1)]  # --varied: trials 0, 1, ...
    with pytest.raises(SystemExit):
        bench_kernels.main(["--agent", "sarsa"])


def test_the_bound_on_rl_dts_own_python():
    # RL-DT's interpreter time less Q-learning's (which holds the environment's and the loop's) is at least RL-DT's
    # own Python: 40 % of 60 us less 80 % of 12 us, 14.4 us.  Without it the step is at most 45.6 us, 3.8x; 4x
    # (48 us) needs 12 of those 14.4 us removed.
    rldt = 60.0, collections.Counter({bench_kernels.INTERPRETER: 40.0, "rldt_course.planning._resumed_sweeps": 20.0})
    q_learning = 12.0, collections.Counter({bench_kernels.INTERPRETER: 80.0, "numpy": 10.0})
    bound = bench_kernels.without_own_python(rldt, q_learning)
    assert bound["ratio"] == pytest.approx(5.0)
    assert bound["own python at least"] == pytest.approx(14.4)
    assert bound["step without it at most"] == pytest.approx(45.6)
    assert bound["ratio without it at most"] == pytest.approx(3.8)
    assert bound["share of its own python to remove for 4x"] == pytest.approx(12.0 / 14.4)
    # More interpreter time in Q-learning's step than in RL-DT's: nothing to bound, every bit of it is needed.
    fast = 60.0, collections.Counter({bench_kernels.INTERPRETER: 5.0})
    assert bench_kernels.without_own_python(fast, q_learning)["own python at least"] == 0.0
    assert bench_kernels.without_own_python(fast, q_learning)["share of its own python to remove for 4x"] == float("inf")
    # A step already within 4x (a slow phase of the machine, with Q-learning's step at 19 us): nothing to remove,
    # not a negative share.
    within = 45.0, collections.Counter({bench_kernels.INTERPRETER: 40.0})
    slow_q = 19.0, collections.Counter({bench_kernels.INTERPRETER: 80.0})
    assert bench_kernels.without_own_python(within, slow_q)["share of its own python to remove for 4x"] == 0.0
    # The same step against a 10 us one (40 % of 45 us less 80 % of 10 us, 10 us of its own): 5 of them to remove.
    fast_q = 10.0, collections.Counter({bench_kernels.INTERPRETER: 80.0})
    assert bench_kernels.without_own_python(within, fast_q)["share of its own python to remove for 4x"] == \
        pytest.approx(0.5)


def test_both_agents_are_profiled_in_turn_and_the_bounds_medians_printed(monkeypatch, capsys):
    # The machine's speed drifts between two profiles: they alternate, RL-DT first in even rounds.
    order = []
    steps = {"rl-dt": [60.0, 90.0, 62.0], "q-learning": [12.0, 18.0, 12.0]}

    def fake_profile(agent, trials, episodes, varied=False):
        order.append(agent)
        return steps[agent].pop(0), 100, collections.Counter({bench_kernels.INTERPRETER: 40.0 if agent == "rl-dt"
                                                                 else 80.0})

    monkeypatch.setattr(bench_kernels, "_why_not", lambda: None)
    monkeypatch.setattr(bench_kernels, "profile", fake_profile)
    bench_kernels.main(["--agent", "both", "--rounds", "3", "--trials", "1"])
    assert order == ["rl-dt", "q-learning", "q-learning", "rl-dt", "rl-dt", "q-learning"]
    out = capsys.readouterr().out
    # Rounds: 60 / 12, 90 / 18 and 62 / 12; own Python at least 14.4, 21.6 and 15.2 us: the median 15.2.
    assert "medians of 3 rounds" in out
    assert re.search(r"RL-DT / Q-learning CPU a step\s+5\.00 x", out)
    assert re.search(r"RL-DT's own Python.*\s15\.20 us", out)
