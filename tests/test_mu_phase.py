"""The study's mu phase gives the same numbers in worker processes as in the calling one."""

from __future__ import annotations

import multiprocessing as mp
import subprocess
import sys

import numpy as np
import pytest

import smartbeam as sb
from smartbeam.study.mu_phase import MuPhase, default_workers, mu_analyses
from smartbeam.study.spec import paper_study


def _daemon_workers(q):
    q.put(default_workers(4))


def test_workers_do_not_change_the_numbers():
    study = paper_study()
    model = sb.assemble(sb.paper_beam()).reduced(2)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3,
                                                            stiffness=0.1))
    K = sb.h2syn(sb.plant(model)).K
    weight = 0.5
    errors: dict = {}
    serial = mu_analyses(up, {"H2": K}, weight, study.analysis, errors, workers=1)
    pooled = mu_analyses(up, {"H2": K}, weight, study.analysis, errors, workers=2)
    assert not errors
    (rs1, s1, p1), (rs2, s2, p2) = serial, pooled
    assert rs1["H2"].margin == rs2["H2"].margin
    assert np.array_equal(rs1["H2"].upper, rs2["H2"].upper)
    assert (p1["H2"].peak_lower, p1["H2"].peak_upper) == (p2["H2"].peak_lower,
                                                          p2["H2"].peak_upper)
    assert s1["H2"].worst_stability == s2["H2"].worst_stability


def test_analyses_taken_from_the_back_give_the_workers_numbers():
    """Analyses no worker has started when the caller asks for the results are taken from
    the back of the queue: by a spare worker (with a forkserver: forked with the analysis
    modules imported) or else by the calling process (it would idle otherwise); the
    numbers are those of a serial run either way."""
    study = paper_study()
    model = sb.assemble(sb.paper_beam()).reduced(2)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3,
                                                            stiffness=0.1))
    P = sb.plant(model)
    ctrls = {"H2": sb.h2syn(P).K, "Hinf": sb.hinfsyn(P, backoff=1.05).K,
             "DVF": (np.zeros((0, 0)), np.zeros((0, P.ny)), np.zeros((P.nu, 0)),
                     0.1 * np.eye(P.nu))}
    errors: dict = {}
    serial = mu_analyses(up, ctrls, 0.5, study.analysis, errors, workers=1)
    with MuPhase(2) as phase:
        phase.submit(up, ctrls, 0.5, study.analysis)
        pooled = phase.results(errors)
        back, stolen = set(phase._from_back), set(phase._stolen)
        tasks, pooled_tasks = list(phase._tasks), set(phase._futs)
        spare = phase._spare
    assert not errors
    # 6 analyses, 2 workers: the pool gets one at a time from the front, the spare worker
    # (or this process) takes the rest from the back, so what came from the back is a
    # suffix of the queue and nothing ran twice
    assert ("rp", "DVF") in back
    assert stolen == (set() if spare else back)
    assert not stolen & pooled_tasks and stolen | pooled_tasks == set(tasks)
    assert set(tasks[len(tasks) - len(back):]) == back
    for name in ctrls:
        assert serial[0][name].margin == pooled[0][name].margin
        assert np.array_equal(serial[0][name].upper, pooled[0][name].upper)
        assert serial[2][name].peak_upper == pooled[2][name].peak_upper
        assert serial[1][name].worst_stability == pooled[1][name].worst_stability


def test_controllers_submitted_one_at_a_time_give_the_numbers_of_one_submission():
    """The study submits each controller as soon as it is designed: the queue stays in kind
    order (every robust-stability analysis first, as one submission orders them) and the
    numbers are those of a serial run of all the controllers at once."""
    study = paper_study()
    model = sb.assemble(sb.paper_beam()).reduced(2)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3,
                                                            stiffness=0.1))
    P = sb.plant(model)
    ctrls = {"H2": sb.h2syn(P).K, "Hinf": sb.hinfsyn(P, backoff=1.05).K}
    errors: dict = {}
    serial = mu_analyses(up, ctrls, 0.5, study.analysis, errors, workers=1)
    with MuPhase(2) as phase:
        for name, K in ctrls.items():
            phase.submit(up, {name: K}, 0.5, study.analysis)
        with pytest.raises(ValueError, match="same uncertain plant"):
            phase.submit(sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.2)),
                         {"Ks": ctrls["H2"]}, 0.5, study.analysis)
        assert phase._tasks == [("rs", "H2"), ("rs", "Hinf"), ("rp", "H2"), ("rp", "Hinf")]
        pooled = phase.results(errors)
    assert not errors
    assert list(pooled[0]) == list(serial[0]) == ["H2", "Hinf"]
    for name in ctrls:
        assert serial[0][name].margin == pooled[0][name].margin
        assert np.array_equal(serial[0][name].upper, pooled[0][name].upper)
        assert serial[2][name].peak_upper == pooled[2][name].peak_upper


def test_a_pool_that_refuses_analyses_leaves_them_to_the_caller():
    """Whatever the pool refuses (here every submission raises a TypeError, as an
    unpicklable argument would) runs in the calling process: no analysis is lost and
    nothing waits for a worker that never gets it."""
    study = paper_study()
    model = sb.assemble(sb.paper_beam()).reduced(2)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3,
                                                            stiffness=0.1))
    K = sb.h2syn(sb.plant(model)).K
    errors: dict = {}
    serial = mu_analyses(up, {"H2": K}, 0.5, study.analysis, errors, workers=1)

    def refuse(*args, **kwargs):
        raise TypeError("cannot pickle")

    with MuPhase(2) as phase:
        phase._started()
        phase._ex.submit = refuse
        phase.submit(up, {"H2": K}, 0.5, study.analysis)
        pooled = phase.results(errors)
        assert phase._refused and set(phase._stolen) == set(phase._tasks)
    assert not errors
    assert serial[0]["H2"].margin == pooled[0]["H2"].margin
    assert serial[2]["H2"].peak_upper == pooled[2]["H2"].peak_upper


def test_the_queue_order_is_by_kind_then_submission():
    from smartbeam.study.mu_phase import _rank

    tasks = [(("rs1", "beam.E"), "H2"), ("wc", "H2"), ("rp", "H2"), ("rs", "H2"),
             ("rp", "Hinf"), ("rs", "Hinf"), (("rs1", "beam.E"), "Hinf")]
    assert sorted(tasks, key=_rank) == [("rs", "H2"), ("rs", "Hinf"), ("rp", "H2"),
                                        ("rp", "Hinf"), ("wc", "H2"),
                                        (("rs1", "beam.E"), "H2"),
                                        (("rs1", "beam.E"), "Hinf")]


def test_the_pool_starts_in_the_background_and_closes_cleanly():
    """With a forkserver the workers start in a thread (starting them waits for the
    server's imports, which the caller need not do): the constructor returns with that
    thread running or done, and a pool closed before any submission (or during its start)
    ends it without error; the workers, once started, run analyses."""
    if "forkserver" not in mp.get_all_start_methods():
        pytest.skip("no forkserver on this platform: the workers start synchronously")
    with MuPhase(2) as phase:
        assert phase._starter is not None
    assert phase._starter is None and phase._ex is None
    phase = MuPhase(2)
    phase._started()
    assert phase._starter is None
    assert phase._ex.submit(sum, [1, 2]).result(timeout=60) == 3
    phase.close()


def test_daemonic_processes_run_in_order():
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_daemon_workers, args=(q,), daemon=True)
    p.start()
    assert q.get(timeout=60) == 1
    p.join(timeout=60)
    assert default_workers(1) == 1


def test_dask_workers_without_a_nanny_run_in_order():
    """A Dask worker that is not daemonic (thread-based cluster, ``--no-nanny``) must not
    start a process pool per point: the sweep already runs a point per worker thread."""
    distributed = __import__("pytest").importorskip("distributed")
    from smartbeam._cores import usable_cores

    if usable_cores() > 1:
        assert default_workers(4) > 1          # outside a worker the analyses use the cores
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        assert client.submit(default_workers, 4).result(timeout=60) == 1


UNGUARDED = """
import warnings
import smartbeam as sb
from smartbeam.study.mu_phase import mu_analyses
from smartbeam.study.spec import paper_study
model = sb.assemble(sb.paper_beam()).reduced(2)
up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3, stiffness=0.1))
K = sb.h2syn(sb.plant(model)).K
errors = {}
with warnings.catch_warnings(record=True) as w:
    warnings.simplefilter("always")
    rs = mu_analyses(up, {"H2": K}, 0.5, paper_study().analysis, errors, workers=2)[0]
    warned = any("__main__" in str(x.message) for x in w)
print("RESULT", repr(rs["H2"].margin), warned, sorted(errors))
"""


def test_a_script_without_a_main_guard_still_gets_its_results(tmp_path):
    """Each forkserver worker re-imports the calling script; without the main guard the
    script starts a pool there, the worker dies, and the analyses run in the caller (with a
    warning) instead of failing with BrokenProcessPool."""
    script = tmp_path / "unguarded.py"
    script.write_text(UNGUARDED)
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    line = [x for x in out.stdout.splitlines() if x.startswith("RESULT")][-1]
    model = sb.assemble(sb.paper_beam()).reduced(2)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3,
                                                            stiffness=0.1))
    K = sb.h2syn(sb.plant(model)).K
    serial = mu_analyses(up, {"H2": K}, 0.5, paper_study().analysis, {}, workers=1)[0]
    assert line == f"RESULT {serial['H2'].margin!r} True []"


def test_a_broken_pool_says_why_from_the_exit_codes():
    """A worker killed from outside (the command being stopped: `timeout` signals the whole
    process group) is not blamed on a missing __main__ guard; the message has no doubled
    "smartbeam:" prefix (the CLI adds one)."""
    from types import SimpleNamespace

    def pool(*codes):
        procs = {i: SimpleNamespace(exitcode=c, join=lambda timeout=None: None)
                 for i, c in enumerate(codes)}
        return SimpleNamespace(_processes=procs)

    phase = MuPhase(1)
    phase._ex = pool(-15, -15)
    assert phase._why_broken() == "a worker was killed by signal 15"
    phase._ex = pool(1, -15)                    # one stopped by itself, the rest terminated
    assert "__main__" in phase._why_broken()
    phase._ex = None
    assert "__main__" in phase._why_broken()
    with pytest.warns(UserWarning) as w:
        phase._broken()
    assert not str(w[0].message).startswith("smartbeam")
