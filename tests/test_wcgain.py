"""Worst-case gain and robust-performance margin (issue #15)."""

from __future__ import annotations

import time

import numpy as np
import pytest

import smartbeam as sb
from smartbeam.errors import AssumptionError, ConfigError
from smartbeam.systems.freqresp import freqresp


@pytest.fixture(scope="module")
def beam_case():
    model = sb.assemble(sb.paper_beam(n_elements=2))
    unc = sb.ParametricUncertainty(mass=0.1, damping=0.3, stiffness=0.1)
    kw = dict(voltage_weight=1e-5, sensor_noise=1.0)
    up = sb.uncertain_plant(model, unc, **kw)
    P = sb.plant(model, **kw)
    h = sb.hinfsyn(P, backoff=1.05)
    return up, h


def test_beam_bounds_and_rebuilt_perturbation(beam_case):
    up, h = beam_case
    g = sb.wcgain(up, h.K)
    assert g.lower <= g.upper and g.converged and g.response_error < 1e-8
    nominal = sb.hinfnorm(sb.lft(up.at(), h.K))[0]
    assert g.nominal == pytest.approx(nominal, rel=1e-6)
    assert g.lower >= nominal * (1 - 1e-6)          # the nominal plant is in the box
    assert all(-1.0 <= v <= 1.0 for v in g.delta.values())
    # rebuild the worst-case plant independently and evaluate it at the reported frequency
    Pd = up.at(**{f"delta_{k}": v for k, v in g.delta.items()})
    T = sb.lft(Pd, h.K)
    val = np.linalg.norm(freqresp(T, [g.critical_frequency])[:, :, 0], 2)
    assert val == pytest.approx(g.lower, rel=1e-8)
    assert len(str(g).splitlines()) <= 20


def test_complex_block_known_answer():
    # T(Delta) = 1 / (s + 1 - 0.5 delta): worst case delta = 1 at DC, gain 2
    N = ([[-1.0]], [[1.0, 1.0]], [[0.5], [1.0]], [[0.0, 0.0], [0.0, 0.0]])
    g = sb.wcgain(N, [sb.ComplexFull(1, 1)])
    assert g.nominal == pytest.approx(1.0, rel=1e-6)
    assert g.lower == pytest.approx(2.0, rel=1e-6)
    assert g.lower <= g.upper <= 2.0 * 1.011
    d = np.asarray(g.delta)
    assert np.linalg.norm(d, 2) <= 1 + 1e-9


def test_musynperf_margin():
    N = ([[-1.0]], [[1.0, 1.0]], [[0.5], [1.0]], [[0.0, 0.0], [0.0, 0.0]])
    m = sb.musynperf(N, [[1, 1], [1, 1]])
    assert m.lower <= m.upper
    assert m.lower == pytest.approx(1 / 1.5, rel=2e-3)


def test_bad_input_is_fast_and_clear():
    N = ([[-1.0]], [[1.0, 1.0]], [[0.5], [1.0]], [[0.0, 0.0], [0.0, 0.0]])
    t0 = time.monotonic()
    with pytest.raises(ConfigError, match="no performance"):
        sb.wcgain(N, [sb.ComplexFull(2, 2)])
    with pytest.raises(AssumptionError, match="stabilize"):
        sb.wcgain(([[1.0]], [[1.0, 1.0]], [[0.5], [1.0]], np.zeros((2, 2))),
                  [sb.ComplexFull(1, 1)])
    with pytest.raises(ConfigError, match="tol"):
        sb.wcgain(N, [sb.ComplexFull(1, 1)], tol=0)
    with pytest.raises(ConfigError, match="performance block"):
        sb.musynperf(N, [[-1, 0], [-1, 0]])
    assert time.monotonic() - t0 < 1.0


def test_wcgain_takes_physical_uncertainty_and_rebuilds_by_re_assembly():
    import smartbeam as sb
    from smartbeam.design.wcgain import perturbed_gain

    model = sb.assemble(sb.paper_beam()).reduced(3)
    P = sb.plant(model)
    h = sb.hinfsyn(P, backoff=1.05)
    up = sb.uncertain_plant(model, sb.PhysicalUncertainty({"piezo.d31": 0.2,
                                                           "beam.sensor_gain": 0.1}))
    w = sb.wcgain(up, h.K)
    assert set(w.delta) == {"piezo.d31", "beam.sensor_gain"}
    assert w.nominal <= w.lower <= w.upper
    again = perturbed_gain(up, h.K, w.delta, w.critical_frequency)
    assert abs(again - w.lower) <= 1e-8 * w.lower
