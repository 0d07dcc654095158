"""smartbeam.sweep: sweep files, Dask execution, resume, failures, killed workers, CLI."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from smartbeam.errors import ConfigError
from smartbeam.sweep.points import execute_point
from smartbeam.sweep.run import run_sweep
from smartbeam.sweep.spec import load_sweep, sweep_from_dict

pytest.importorskip("distributed")
xr = pytest.importorskip("xarray")
cloudpickle = pytest.importorskip("cloudpickle")
cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers get these functions

# cheap real studies: one model-based design (H2), short runs; mu-analysis still runs
CHEAP = {"analysis": {"t_end": 0.2, "samples": 10, "n_frequencies": 60, "truth_elements": 8,
                      "convergence_elements": [4]}, "hinf": {"enabled": False}}
CHEAP_TOML = """[hinf]
enabled = false

[analysis]
t_end = 0.2
samples = 10
n_frequencies = 60
truth_elements = 8
convergence_elements = [4]
"""
CALLS: list[tuple] = []


def fake_summary(tables):
    """A stand-in for run_study: numbers that depend on the point, a failure at k = 0.3."""
    k = tables.get("uncertainty", {}).get("stiffness", 0.1)
    m = tables.get("uncertainty", {}).get("mass", 0.1)
    CALLS.append((k, m))
    if k == 0.3:
        raise ValueError(f"stiffness {k} is too uncertain for this test")
    A = np.array([[1.0 + k, m], [m, 2.0 - k]])
    return {"hinf": {"gamma": float(np.linalg.eigvalsh(A)[-1])},
            "robust_stability": {"margin": [1 / (k + m), 1.01 / (k + m)]},
            "spillover": {"stable": k < 0.25}, "pid": os.getpid()}


def slow_summary(tables):
    time.sleep(0.6)
    return {**fake_summary(tables), "pid": os.getpid()}


def paced_summary(tables):
    time.sleep(0.15)
    return fake_summary(tables)


def _records(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / "points").glob("p*.json"))]


def _log(out: Path) -> list[int]:
    return [json.loads(line)["index"] for line in (out / "log.jsonl").read_text().splitlines()]


# --- sweep files ------------------------------------------------------------------------------

@pytest.mark.parametrize("sweep, field, words", [
    ({"axes": {"uncertanty.stiffness": [0.1]}}, "sweep.axes", "did you mean uncertainty.stiffness"),
    ({"axes": {"uncertainty.stiffness": []}}, "sweep.axes.uncertainty.stiffness", "is empty"),
    ({"mode": "zip", "axes": {"uncertainty.mass": [0.1], "uncertainty.stiffness": [0.1, 0.2]}},
     "sweep.axes", "equal length"),
    ({"points": [{"uncertainty.mass": 0.1}, {"uncertainty.stiffness": 0.2}]}, "sweep.points[1]",
     "must set the same fields"),
    ({"axes": {"uncertainty.stiffness": [0.1, 1.5]}}, "sweep.axes.uncertainty.stiffness[1]",
     "fraction"),
    ({"axes": {"loads.impulse.forc": [1.0]}}, "sweep.axes", "loads.impulse.force"),
    ({"placement": {"candidates": 4, "choose": 5}}, "sweep.placement.choose", "<= candidates"),
    ({"axes": {"uncertainty.mass": [0.1]}, "modes": "zip"}, "sweep.modes", "unknown key"),
    ({"mode": "grid", "axes": {"uncertainty.mass": [0.1]}}, "sweep.mode", "product"),
    ({}, "sweep.axes", "no axes"),
    # found by a new-user review: accepted, with duplicate coordinates / all 70 points
    ({"axes": {"uncertainty.mass": [0.1, 0.1]}}, "sweep.axes.uncertainty.mass", "repeats"),
    ({"placement": {"candidates": 8, "choose": 4, "sample": 1000}}, "sweep.placement.sample",
     "exceeds the 70 combinations"),
])
def test_bad_sweep_files_give_clear_errors(sweep, field, words):
    with pytest.raises(ConfigError) as e:
        sweep_from_dict({"sweep": sweep})
    assert e.value.field == field and words in str(e.value)


def test_bad_sweep_file_on_the_command_line_is_one_line_exit_2(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('[sweep]\naxes = { "uncertainty.stifness" = [0.1] }\n')
    p = subprocess.run([sys.executable, "-m", "smartbeam.sweep.cli", "sweep", str(f)],
                       capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [
        "smartbeam: error: sweep.axes = 'uncertainty.stifness': is not a field of the study "
        "file; give a dotted path in the TOML layout, e.g. uncertainty.stiffness (did you mean "
        "uncertainty.stiffness?)"]


def test_product_order_zip_and_explicit_points():
    s = sweep_from_dict({"sweep": {"axes": {"uncertainty.stiffness": [0.1, 0.2, 0.3],
                                            "beam.n_elements": [4, 8]}}})
    assert s.n_points == 6 and s.lengths == (3, 2)
    assert [tuple(s.coords(i).values()) for i in range(6)] == [
        (0.1, 4), (0.1, 8), (0.2, 4), (0.2, 8), (0.3, 4), (0.3, 8)]
    assert s.study_dict(5) == {"uncertainty": {"stiffness": 0.3}, "beam": {"n_elements": 8}}
    z = sweep_from_dict({"sweep": {"mode": "zip", "axes": {"uncertainty.stiffness": [0.1, 0.2],
                                                           "uncertainty.mass": [0.3, 0.4]}}})
    assert z.n_points == 2 and z.coords(1) == {"uncertainty.stiffness": 0.2,
                                               "uncertainty.mass": 0.4}
    p = sweep_from_dict({"sweep": {"points": [{"dvf.gain": 10.0}, {"dvf.gain": 20.0}]}})
    assert p.mode == "points" and p.study_dict(1) == {"dvf": {"gain": 20.0}}


def test_placement_puts_patches_on_the_chosen_segments():
    from smartbeam.io.study_config import study_from_dict

    s = sweep_from_dict({"sweep": {"placement": {"candidates": 8, "choose": 4}}})
    assert s.n_points == 70  # C(8, 4)
    combos = [s.coords(i)["placement"] for i in range(70)]
    assert len(set(combos)) == 70 and combos[0] == (0, 1, 2, 3)
    study = study_from_dict(s.study_dict(combos.index((1, 3, 5, 7))))
    L = study.beam.length
    got = [(p.start, p.end, p.width, p.thickness) for p in study.beam.patches]
    assert np.allclose(got, [(j * L / 8, (j + 1) * L / 8, 0.0258, 0.001) for j in (1, 3, 5, 7)])
    r = sweep_from_dict({"sweep": {"placement": {"candidates": 8, "choose": 4, "sample": 6,
                                                 "seed": 3}}})
    again = sweep_from_dict({"sweep": {"placement": {"candidates": 8, "choose": 4,
                                                     "sample": 6, "seed": 3}}})
    picked = [r.coords(i)["placement"] for i in range(r.n_points)]
    assert r.n_points == 6 and len(set(picked)) == 6 and set(picked) <= set(combos)
    assert picked == [again.coords(i)["placement"] for i in range(6)]


def test_hash_ignores_formatting_and_detects_changes(tmp_path):
    a, b, c = (tmp_path / n for n in ("a.toml", "b.toml", "c.toml"))
    a.write_text('[sweep]\naxes = { "uncertainty.mass" = [0.1, 0.2] }\n')
    b.write_text('# a comment\n[sweep]\n\naxes = {"uncertainty.mass"=[0.1,0.2]}  # same\n')
    c.write_text('[sweep]\naxes = { "uncertainty.mass" = [0.1, 0.25] }\n')
    assert load_sweep(a).hash == load_sweep(b).hash != load_sweep(c).hash


# --- running ----------------------------------------------------------------------------------

SPEC = {"sweep": {"axes": {"uncertainty.stiffness": [0.1, 0.2, 0.3],
                           "uncertainty.mass": [0.05, 0.15]}}}


def test_failing_point_is_recorded_with_its_message_and_the_sweep_goes_on(tmp_path):
    with ThreadPoolExecutor(2) as ex:
        ds = run_sweep(SPEC, ex, out=tmp_path / "o", point_function=fake_summary,
                       progress=False)
    assert ds.sizes == {"uncertainty_stiffness": 3, "uncertainty_mass": 2}
    bad = ds.sel(uncertainty_stiffness=0.3)
    assert (bad.status == "failed").all() and (ds.sel(uncertainty_stiffness=0.1).status
                                                == "ok").all()
    assert str(bad.error.values[0]) == "ValueError: stiffness 0.3 is too uncertain for this test"
    assert np.isnan(bad.hinf_gamma).all()
    # the headline numbers are the function's, in the grid layout
    g = ds.hinf_gamma.sel(uncertainty_stiffness=0.2, uncertainty_mass=0.15)
    assert float(g) == pytest.approx(np.linalg.eigvalsh([[1.2, 0.15], [0.15, 1.8]])[-1])
    assert float(ds.robust_stability_mu_peak_upper.sel(
        uncertainty_stiffness=0.1, uncertainty_mass=0.05)) == pytest.approx(0.15)
    csv = (tmp_path / "o" / "results.csv").read_text().splitlines()
    assert len(csv) == 7 and "too uncertain" in csv[5]
    on_disk = xr.open_dataset(tmp_path / "o" / "results.nc")
    assert np.array_equal(on_disk.hinf_gamma, ds.hinf_gamma, equal_nan=True)
    assert list(on_disk.status.values.ravel()) == list(ds.status.values.ravel())
    on_disk.close()


def test_interrupt_then_rerun_resumes_without_recomputing(tmp_path):
    out, CALLS[:] = tmp_path / "o", []
    fired = []

    def interrupt_after_three(state):
        if state["done"] >= 3 and not fired:
            fired.append(True)
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt), ThreadPoolExecutor(1) as ex:
        run_sweep(SPEC, ex, out=out, point_function=paced_summary,
                  progress=interrupt_after_three)
    first = {r["index"]: (r["key"], r["recorded"]) for r in _records(out)}
    assert 3 <= len(first) < 6
    CALLS[:] = []
    with ThreadPoolExecutor(1) as ex:
        ds = run_sweep(SPEC, ex, out=out, point_function=fake_summary, progress=False)
    assert len(CALLS) == 6 - len(first)  # only the missing points ran
    assert {r["index"]: (r["key"], r["recorded"]) for r in _records(out)
            if r["index"] in first} == first  # finished points untouched
    assert sorted(_log(out)) == list(range(6)) and ds.attrs["n_missing"] == 0
    CALLS[:] = []
    with ThreadPoolExecutor(1) as ex:  # a third run has nothing to do
        run_sweep(SPEC, ex, out=out, point_function=fake_summary, progress=False)
    assert CALLS == []
    with ThreadPoolExecutor(1) as ex:  # failed points run again only when asked
        run_sweep(SPEC, ex, out=out, point_function=fake_summary, progress=False,
                  retry_failed=True)
    assert sorted(CALLS) == [(0.3, 0.05), (0.3, 0.15)]


def test_changed_sweep_is_refused_unless_restart(tmp_path):
    out = tmp_path / "o"
    with ThreadPoolExecutor(2) as ex:
        run_sweep(SPEC, ex, out=out, point_function=fake_summary, progress=False)
        changed = {"sweep": {"axes": {"uncertainty.stiffness": [0.1, 0.2],
                                      "uncertainty.mass": [0.05, 0.15]}}}
        with pytest.raises(ConfigError, match="different sweep.*--restart"):
            run_sweep(changed, ex, out=out, point_function=fake_summary, progress=False)
        ds = run_sweep(changed, ex, out=out, point_function=fake_summary, progress=False,
                       restart=True)
    assert ds.attrs["n_points"] == 4 and len(_records(out)) == 4 and len(_log(out)) == 4


def test_timeout_stops_the_sweep_keeps_finished_points_and_resumes(tmp_path):
    from smartbeam.errors import ConvergenceError

    out = tmp_path / "o"
    with pytest.raises(ConvergenceError, match="timeout_s"), ThreadPoolExecutor(1) as ex:
        run_sweep(SPEC, ex, out=out, point_function=paced_summary, progress=False,
                  timeout_s=0.4)
    partial = xr.open_dataset(out / "results.nc")
    assert 0 < int((partial.status != "missing").sum()) < 6
    partial.close()
    with ThreadPoolExecutor(2) as ex:
        ds = run_sweep(SPEC, ex, out=out, point_function=fake_summary, progress=False)
    assert ds.attrs["n_missing"] == 0 and sorted(_log(out)) == list(range(6))


def dying_summary(tables):
    if tables["uncertainty"]["stiffness"] == 0.2:
        os._exit(3)  # the process running the point dies
    return fake_summary(tables)


def test_points_lost_with_an_executor_process_are_not_recorded(tmp_path):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    from smartbeam.errors import SmartBeamError

    out = tmp_path / "o"
    with ProcessPoolExecutor(1, mp_context=mp.get_context("fork")) as ex:
        with pytest.raises(SmartBeamError, match="could not be run.*BrokenProcessPool"):
            run_sweep(SPEC, ex, out=out, point_function=dying_summary, progress=False)
    recorded = {r["index"] for r in _records(out)}
    assert {2, 3} - recorded == {2, 3}  # the points of the dead process are not recorded
    assert all(r["status"] in ("ok", "failed") for r in _records(out))
    with ThreadPoolExecutor(2) as ex:  # a re-run computes what was lost
        ds = run_sweep(SPEC, ex, out=out, point_function=fake_summary, progress=False)
    assert ds.attrs["n_missing"] == 0 and sorted(_log(out)) == list(range(6))


@pytest.fixture(scope="module")
def cluster2():
    from smartbeam.sweep.run import _local_cluster

    with _local_cluster(2, allowed_failures=3) as client:
        client.wait_for_workers(2, timeout=60)
        yield client


def test_local_cluster_of_two_workers_equals_serial(cluster2):
    serial = run_sweep(SPEC, workers=0, point_function=fake_summary, progress=False)
    par = run_sweep(SPEC, cluster2, point_function=fake_summary, progress=False)
    assert list(par.status.values.ravel()) == list(serial.status.values.ravel())
    for v in ("hinf_gamma", "robust_stability_margin_lower", "spillover_stable"):
        assert np.array_equal(par[v], serial[v], equal_nan=True)
    pids = {int(p) for p in par.pid.values.ravel() if np.isfinite(p)}
    assert pids and pids <= set(cluster2.run(os.getpid).values()) and os.getpid() not in pids
    assert set(cluster2.run(os.environ.get, "OMP_NUM_THREADS").values()) == {"1"}


def test_killed_worker_mid_sweep_every_point_recorded_exactly_once(cluster2, tmp_path):
    out = tmp_path / "o"
    spec = {"sweep": {"axes": {"uncertainty.stiffness": [0.1, 0.15, 0.2, 0.25],
                               "uncertainty.mass": [0.05, 0.1, 0.15]}}}
    result = {}
    runner = threading.Thread(target=lambda: result.setdefault("ds", run_sweep(
        spec, cluster2, out=out, point_function=slow_summary, progress=False, timeout_s=90)))
    runner.start()
    deadline = time.monotonic() + 60
    while not (out / "log.jsonl").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    victim = sorted(cluster2.run(os.getpid).values())[0]
    assert len(_log(out)) < 12
    os.kill(victim, signal.SIGKILL)  # a worker process dies while running a point
    runner.join(120)
    assert not runner.is_alive()
    ds = result["ds"]
    assert ds.attrs["n_ok"] == 12 and ds.attrs["n_missing"] == 0
    assert sorted(_log(out)) == list(range(12))  # every point once, none twice
    cluster2.wait_for_workers(2, timeout=60)  # the nanny restarted it
    assert victim not in cluster2.run(os.getpid).values()


# --- real studies -----------------------------------------------------------------------------

def _run_study_works() -> bool:
    try:
        import smartbeam.robust.sampling  # noqa: F401  (run_study's last missing phase)
    except ImportError:
        return False
    return True


needs_run_study = pytest.mark.skipif(not _run_study_works(), reason="run_study not complete")


@needs_run_study
@pytest.mark.slow  # a real study per point: about a minute with the workers
def test_real_point_returns_the_headline_numbers():
    from smartbeam.io.study_config import study_from_dict
    from smartbeam.study.run import run_study

    r = execute_point({"index": 0, "key": "k", "study": CHEAP})
    assert r["status"] == "ok", r.get("traceback")
    ref = run_study(study_from_dict(CHEAP)).summary()
    m = r["metrics"]
    assert np.isnan(m["hinf_gamma"])  # the cheap study designs H2 only
    assert m["h2_norm"] == pytest.approx(ref["h2"]["norm"], rel=1e-9)
    assert [m["robust_stability_margin_lower"], m["robust_stability_margin_upper"]] == \
        pytest.approx(ref["robust_stability"]["margin"], rel=1e-9)
    assert m["loads_impulse_H2_rms_reduction"] == pytest.approx(
        ref["loads"]["impulse"]["H2"]["rms_reduction"], rel=1e-9)
    assert m["spillover_stable"] == ref["spillover"]["stable"]
    assert m["robust_stability_mu_peak_upper"] == pytest.approx(
        1 / ref["robust_stability"]["margin"][0])


@needs_run_study
@pytest.mark.slow
def test_real_studies_on_two_workers_equal_the_serial_run(cluster2):
    spec = {**CHEAP, "sweep": {"axes": {"uncertainty.stiffness": [0.05, 0.2]}}}
    serial = run_sweep(spec, workers=0, progress=False)
    par = run_sweep(spec, cluster2, progress=False)
    assert serial.attrs["n_ok"] == par.attrs["n_ok"] == 2
    for v in ("h2_norm", "robust_stability_margin_lower",
              "loads_impulse_H2_rms_reduction"):
        np.testing.assert_allclose(par[v], serial[v], rtol=1e-6, err_msg=v)
    assert (par.spillover_stable == serial.spillover_stable).all()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(procs):
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(10)


@needs_run_study
@pytest.mark.slow
def test_cli_runs_on_a_dask_scheduler_with_two_workers_on_loopback(tmp_path):
    dask = str(Path(sys.executable).with_name("dask"))
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    log = open(tmp_path / "dask.log", "w")
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], stdout=log, stderr=log, env=env)]
    try:
        procs += [subprocess.Popen([dask, "worker", addr, "--nthreads", "1", "--host",
                                    "127.0.0.1", "--no-dashboard", "--name", f"w{i}"],
                                   stdout=log, stderr=log, env=env) for i in range(2)]
        from dask.distributed import Client

        with Client(addr, timeout=30) as c:
            c.wait_for_workers(2, timeout=60)
        f = tmp_path / "s.toml"
        f.write_text(CHEAP_TOML + '[sweep]\naxes = { "uncertainty.stiffness" = [0.05, 0.2] }\n')
        cmd = [sys.executable, "-m", "smartbeam.sweep.cli", "sweep", str(f), "-o",
               str(tmp_path / "o"), "--scheduler", addr, "--quiet"]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stderr
        assert "2 points: 2 ok, 0 failed, 0 missing" in p.stdout
        hosts = {r["pid"] for r in _records(tmp_path / "o")}
        assert len(hosts) >= 1 and os.getpid() not in hosts
        again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert again.returncode == 0 and len(_log(tmp_path / "o")) == 2  # resumed: no rerun
        ds = xr.open_dataset(tmp_path / "o" / "results.nc")
        assert ds.h2_norm.notnull().all() and list(ds.uncertainty_stiffness.values) == \
            [0.05, 0.2]
        ds.close()
    finally:
        _stop(procs[::-1])
        log.close()


def test_progress_counts_no_point_running_once_none_is_pending():
    """The running count is refreshed once a second; the bar read '15/15 done, 0 failed,
    1 running' after the last point (a new-user review)."""
    import time as _time

    from smartbeam.sweep.run import _Loop

    loop = _Loop.__new__(_Loop)
    loop._running, loop._checked, loop.pending = 1, _time.monotonic(), {}
    assert loop.running() == 0
    loop.pending = {object(): 0, object(): 1}
    assert loop.running() == 1
