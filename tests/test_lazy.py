"""Cheap start (#12 item 4): designs import neither python-control nor matplotlib; the
documented ``control.StateSpace`` fields are built on first access."""

from __future__ import annotations

import dataclasses
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import smartbeam as sb
from smartbeam._summary_repr import NOT_BUILT, peek

SRC = str(Path(sb.__file__).resolve().parents[1])

README_SCRIPT = """
import time; t0=time.perf_counter()
import smartbeam as sb
model = sb.assemble(sb.paper_beam(n_elements=4)); P = sb.plant(model); r = sb.h2syn(P)
print(repr(r.norm))
import sys; print(time.perf_counter()-t0, 'control' in sys.modules, 'matplotlib' in sys.modules)
"""


def _run(code: str) -> list[str]:
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env,
                         capture_output=True, text=True, timeout=300, check=True)
    return out.stdout.strip().splitlines()


@pytest.fixture(scope="module")
def P4():
    return sb.plant(sb.assemble(sb.paper_beam(n_elements=4)))


def test_readme_script_imports_neither_control_nor_matplotlib(P4):
    norm, last = _run(README_SCRIPT)
    _, has_control, has_mpl = last.split()
    assert (has_control, has_mpl) == ("False", "False")
    assert float(norm) == sb.h2syn(P4).norm


def test_fields_are_statespace_built_once(P4):
    import control

    P = sb.plant(sb.assemble(sb.paper_beam(n_elements=4)))
    assert peek(P, "sys") is NOT_BUILT
    r = sb.h2syn(P)
    h = sb.hinfsyn(P, backoff=1.05)
    for obj, name in ((P, "sys"), (r, "K"), (r, "closed_loop"), (h, "K"),
                      (h, "closed_loop")):
        assert peek(obj, name) is NOT_BUILT, name
        assert "not built" in repr(obj)
        v = getattr(obj, name)
        assert type(v).__name__ == "StateSpace" and isinstance(v, control.StateSpace)
        assert getattr(obj, name) is v
        assert peek(obj, name) is v
    assert P.sys.input_labels[-1] == f"u[{P.nu - 1}]" and P.sys.output_labels[0] == "z[0]"
    assert r.K.input_labels == [f"y[{i}]" for i in range(P.ny)]
    assert r.closed_loop.nstates == P.sys.nstates + r.K.nstates
    assert r.closed_loop.input_labels == P.sys.input_labels[:P.nw]
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.K = None


def test_replace_pickle_and_copy_keep_working(P4):
    import copy

    r = sb.h2syn(P4)
    r2 = dataclasses.replace(r)
    assert r2 is not r and r2.norm == r.norm
    np.testing.assert_array_equal(r2.K.A, r.K.A)
    for obj in (r, P4, sb.hinfsyn(P4, backoff=1.05)):
        for clone in (pickle.loads(pickle.dumps(obj)), copy.deepcopy(obj)):
            name = "sys" if hasattr(obj, "sys") else "K"
            np.testing.assert_array_equal(getattr(clone, name).A, getattr(obj, name).A)
    assert r == r and r != r2       # identity equality (eq=False), as before


def test_closed_loop_matches_python_control_lft(P4):
    r = sb.h2syn(P4)
    ref = P4.sys.lft(r.K, nu=P4.nu, ny=P4.ny)
    for k in "ABCD":
        np.testing.assert_allclose(getattr(r.closed_loop, k), getattr(ref, k), rtol=1e-12,
                                   atol=1e-12 * np.abs(getattr(ref, k)).max())
    assert sb.h2norm(r.closed_loop) == pytest.approx(r.achieved, rel=1e-12)


def test_controllers_pass_as_results_without_building(P4):
    r = sb.h2syn(P4)
    K = sb.lft(P4, r)
    assert peek(r, "K") is NOT_BUILT
    assert K.nstates == 2 * P4.sys.nstates


ROBUST_SCRIPT = """
import sys
import numpy as np
import smartbeam as sb
model = sb.assemble(sb.paper_beam()).reduced(2)
up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3, stiffness=0.1))
r = sb.h2syn(up.nominal)
m = sb.robstab(up, r)
# the paper's weight (s^2 + 2 s + 10) / (s^2 + 70 s + 0.01) as arrays
w = (np.array([[-70.0, -0.01], [1.0, 0.0]]), np.array([[1.0], [0.0]]),
     np.array([[2.0 - 70.0, 10.0 - 0.01]]), np.array([[1.0]]))
p = sb.robust_performance(up, r, w, omega=[1.0, 20.8, 130.0])
print(repr(m.margin[0]), repr(p.peak_upper))
print('control' in sys.modules, 'matplotlib' in sys.modules)
"""


def test_robust_analyses_import_no_plotting_library():
    numbers, flags = _run(ROBUST_SCRIPT)
    margin, peak = numbers.split()
    assert flags.split() == ["False", "False"]
    assert float(margin) > 1 and float(peak) > 0


def test_mu_worker_module_imports_no_plotting_library():
    """What the forkserver preloads for the mu workers: no python-control, no matplotlib."""
    (flags,) = _run("import sys, importlib\n"
                    "from smartbeam._pool import WORKER_MODULES\n"
                    "for m in WORKER_MODULES: importlib.import_module(m)\n"
                    "print('control' in sys.modules, 'matplotlib' in sys.modules)")
    assert flags.split() == ["False", "False"]


def test_run_command_imports_no_validation_or_spatial_library():
    """What the ``smartbeam run`` process imports before its study runs (the paper's study,
    no file; its imports delay the mu analyses): no pydantic (only a study file needs
    validating) and no scipy.spatial (the H-infinity norm's pairing test imports it when it
    runs; the mu workers get it with scipy.optimize anyway)."""
    (flags,) = _run("import sys\n"
                    "import smartbeam.cli, smartbeam.study.run, smartbeam.report.write\n"
                    "print('pydantic' in sys.modules, 'scipy.spatial' in sys.modules)")
    assert flags.split() == ["False", "False"]


def test_mu_result_modules_import_no_optimizer():
    """The modules a study's caller imports to unpickle the mu results (and to compute the
    controllers' H-infinity norms) import neither scipy.optimize nor scipy.spatial (~0.2 s
    of CPU on a 2-core machine that the mu workers need); the workers preload them."""
    (flags,) = _run("import sys, importlib\n"
                    "from smartbeam._pool import ANALYSIS_MODULES, WORKER_MODULES\n"
                    "for m in ANALYSIS_MODULES: importlib.import_module(m)\n"
                    "import numpy as np, smartbeam as sb\n"
                    "A = np.array([[0.0, 1.0], [-1.0, -0.02]])\n"
                    "sb.hinfnorm((A, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]))\n"
                    "print('scipy.optimize' in sys.modules, 'scipy.spatial' in sys.modules,"
                    " 'scipy.optimize' in WORKER_MODULES)")
    assert flags.split() == ["False", "False", "True"]


def test_the_study_hands_out_its_analyses_before_importing_them():
    """The caller of a study imports the mu-analysis modules only after the workers have
    their tasks (the import would delay them); the workers have them preloaded."""
    (flags,) = _run("import sys, smartbeam.study.run\n"
                    "print(any(m.startswith(('smartbeam.robust', 'smartbeam.design'))\n"
                    "          for m in sys.modules))")
    assert flags == "False"


STUDY_SCRIPT = """
import sys, warnings
from dataclasses import replace
from smartbeam.errors import Failure
from smartbeam.study import mu_phase
from smartbeam.study.run import run_study
from smartbeam.study.spec import Analysis, paper_study

def skipped(kind, *args):            # the mu analyses are tested elsewhere; here: the rest
    f = Failure("ConvergenceError", "skipped in this test")
    return (f, f, f) if kind == "rs" else (f, f)

mu_phase._task = skipped
s = paper_study(analysis=replace(Analysis(), t_end=0.2, dt=1e-3, samples=8, n_frequencies=60,
                                 truth_elements=8, convergence_elements=(2, 4)))
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    r = run_study(s, workers=1)
print('control' in sys.modules, 'matplotlib' in sys.modules, 'scipy.signal' in sys.modules)
from smartbeam.report.comparison import paper_comparison
from smartbeam.report.export import mat_data
mat_data(r), paper_comparison(r.summary(), r)     # results.mat and the report's table
print('control' in sys.modules)
import control
print(isinstance(r.weight, control.TransferFunction),
      all(isinstance(o.K, control.StateSpace) for n, o in r.controllers.items() if n != "none"),
      isinstance(r.hinf_plant, control.StateSpace), r.controllers["none"].K is None)
w1 = 2 * 3.141592653589793 * r.model.natural_frequencies(1)[0]
print(repr(float(abs(r.weight(1j * w1)))), repr(float(s.weights.performance_gain)))
"""


def test_study_builds_no_python_control_object_until_asked():
    """The study computes on arrays (the json run never imports python-control, nor does
    writing results.mat or the report); its documented ``control`` fields (controllers,
    weight, H-infinity plant) build on access.
    Nor scipy.signal (0.3 s of imports): the simulations' modal recursion is numpy's."""
    flags, outputs, types, mags = _run(STUDY_SCRIPT)
    assert flags.split() == ["False", "False", "False"]
    assert outputs == "False"          # nor do results.mat and the report's comparison
    assert types.split() == ["True"] * 4
    got, want = (float(x) for x in mags.split())
    assert got == pytest.approx(want, rel=1e-12)      # |w_p(j w1)| = gain (the weight's peak)


def test_transfer_recipe_realizes_its_transfer_function():
    import control

    from smartbeam.systems._ss import transfer_recipe

    for num, den in (([1.0, 2.0, 10.0], [1.0, 70.0, 0.01]), ([3.0, 0.0], [2.0, 4.0, 1e4]),
                     ([5.0], [1.0]), ([0.0, 1.0, 1.0], [1.0, 3.0, 3.0, 1.0])):
        w = transfer_recipe(num, den)
        ref = control.tf(num, den)
        for s in (0.0, 0.3j, 2j, 50j, 1e4j):
            n = w.nstates
            G = (w.C @ np.linalg.solve(s * np.eye(n) - w.A, w.B) + w.D)[0, 0]
            assert G == pytest.approx(complex(ref(s)), rel=1e-12, abs=1e-14)
        assert isinstance(w.build(), control.TransferFunction)
    with pytest.raises(sb.ConfigError, match="proper"):
        transfer_recipe([1.0, 0.0, 0.0], [1.0, 1.0])
