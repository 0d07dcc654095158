"""mu-synthesis (issue #15): known answers, independent re-certification, bad input."""

from __future__ import annotations

import time

import numpy as np
import pytest

import smartbeam as sb
from smartbeam.design._dfit import fit_magnitude, fit_system
from smartbeam.design.examples import distillation
from smartbeam.errors import AssumptionError, ConfigError
from smartbeam.systems.freqresp import freqresp


def _first_order():
    """x' = -x + w_D + w + u; z_D = x + 0.5 u; z = x + u; y = x + w."""
    A, B = [[-1.0]], [[1.0, 1.0, 1.0]]
    C, D = [[1.0], [1.0], [1.0]], [[0, 0, 0.5], [0, 0, 1.0], [0, 1.0, 0]]
    return tuple(np.array(x, float) for x in (A, B, C, D))


def _single_block_plant():
    """[w; u] -> [z; y] with one 2x2 full performance block only (no uncertainty): D-K has
    nothing to scale; mu = ||T_zw||_inf."""
    A = np.array([[-1.0, 0.5], [0.0, -2.0]])
    B1, B2 = np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([[0.0], [1.0]])
    C1, C2 = np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[1.0, 1.0]])
    D11, D12 = np.zeros((2, 2)), np.array([[0.0], [1.0]])
    D21, D22 = np.array([[0.0, 1.0]]), np.zeros((1, 1))
    return (A, np.hstack([B1, B2]), np.vstack([C1, C2]),
            np.block([[D11, D12], [D21, D22]]))


def test_dfit_is_stable_minimum_phase_and_exact_on_its_class():
    w = np.logspace(-2, 2, 60)
    true = np.abs((1j * w + 0.3) * (1j * w + 8) / ((1j * w + 1) * (1j * w + 2))) * 3.0
    f = fit_magnitude(w, true, max_order=4, tol=1e-6)
    assert all(p > 0 for p in f.poles) and all(z > 0 for z in f.zeros)
    assert f.error < 1e-8
    for inv in (False, True):
        A, B, C, D = fit_system(f, inverse=inv)
        assert np.all(np.linalg.eigvals(A).real < 0)
        g = np.abs(freqresp((A, B, C, D), w)[0, 0])
        np.testing.assert_allclose(g, true ** (-1 if inv else 1), rtol=1e-7)


def test_single_full_block_gives_the_hinf_optimum():
    """One full complex (performance) block plus a zero-size-free dummy: with a 1x1
    uncertainty channel that does not couple (zero rows/cols), the answer is gamma_opt."""
    A, B, C, D = _single_block_plant()
    # a decoupled uncertainty channel: w_D enters nowhere, z_D = 0
    B = np.hstack([np.zeros((2, 1)), B])
    C = np.vstack([np.zeros((1, 2)), C])
    D = np.block([[np.zeros((1, 1)), np.zeros((1, 3))], [np.zeros((3, 1)), D]])
    h = sb.hinfsyn((A, B[:, 1:], C[1:], D[1:, 1:]), 1, 1, rtol=1e-6)
    r = sb.musyn((A, B, C, D), [[1, 1], [2, 2]], nmeas=1, ncon=1, max_iter=2)
    assert r.mu_lower <= r.mu_upper
    assert r.mu_upper == pytest.approx(h.gamma_opt, rel=3e-3)
    assert r.mu_lower >= h.gamma_opt * (1 - 3e-3)


def test_result_is_certified_independently_on_a_dense_grid():
    P = _first_order()
    r = sb.musyn(P, [[1, 1], [1, 1]], nmeas=1, ncon=1, max_iter=4)
    N = r.closed_loop
    w = np.r_[0.0, np.logspace(-3, 3, 400)]
    G = freqresp(N, w)
    ups = np.array([sb.mussv(G[:, :, k], [[1, 1], [1, 1]], lower=False).upper
                    for k in range(w.size)])
    k = int(np.argmax(ups))
    lo = sb.mussv(G[:, :, k], [[1, 1], [1, 1]], upper=False).lower
    # the reported upper bound covers the dense grid; the reported lower bound is below
    # every upper bound; both agree with the independent peak to the solver's accuracy
    assert lo <= r.mu_upper * (1 + 1e-9)
    assert r.mu_lower <= ups.max() * (1 + 1e-9)
    assert r.mu_upper == pytest.approx(ups.max(), rel=2e-3)
    assert r.response_error < 1e-8
    # best controller kept, iteration log honest
    assert r.best_iteration == int(np.argmin([i.mu_upper for i in r.iterations]))
    assert all(i.mu_lower <= i.mu_upper * (1 + 1e-9) for i in r.iterations)
    assert len(str(r).splitlines()) <= 20


def test_reduced_controller_is_recertified():
    P = _first_order()
    r = sb.musyn(P, [[1, 1], [1, 1]], nmeas=1, ncon=1, max_iter=3, order=1)
    red = r.reduced
    assert red is not None and red.order <= 1
    assert red.stable
    assert red.mu_lower <= red.mu_upper
    N = sb.lft(P, red.K, nu=1, ny=1) if hasattr(sb, "lft") else None
    if N is not None:
        g = freqresp(N, [0.0, 1.0])
        assert np.all(np.isfinite(g))


def test_uncertain_plant_form_adds_the_performance_block():
    model = sb.assemble(sb.paper_beam(n_elements=1))
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(stiffness=0.1))
    with pytest.raises(ConfigError, match="structure from the UncertainPlant"):
        sb.musyn(up, [[1, 1]])
    with pytest.raises(ConfigError, match="level"):
        sb.musyn(up, level=-1.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(blocks=[[1, 1], [2, 2]], nmeas=1, ncon=1), "structure and nmeas"),
    (dict(blocks=[[1, 1], [1, 1]], nmeas=0, ncon=1), "nmeas"),
    (dict(blocks=[[1, 1], [1, 1]], nmeas=1, ncon=9), "ncon"),
    (dict(blocks=[[1, 1], [-1, 0]], nmeas=1, ncon=1), "performance block last"),
    (dict(blocks=[[1, 1]], nmeas=1, ncon=1), "at least two blocks"),
    (dict(blocks=[[1, 1], [1, 1]], nmeas=1, ncon=1, max_iter=0), "max_iter"),
    (dict(blocks=[[1, 1], [1, 1]], nmeas=1, ncon=1, backoff=0.5), "backoff"),
])
def test_bad_input_is_a_clear_error_fast(kwargs, match):
    P = _first_order()
    blocks = kwargs.pop("blocks")
    t0 = time.monotonic()
    with pytest.raises(ConfigError, match=match):
        sb.musyn(P, blocks, **kwargs)
    assert time.monotonic() - t0 < 1.0


def test_plant_violating_the_synthesis_assumptions_fails_fast():
    A, B, C, D = _first_order()
    D = D.copy()
    D[:2, 2] = 0.0          # u does not reach z_D nor z: D12 = 0
    t0 = time.monotonic()
    with pytest.raises(AssumptionError, match="D12"):
        sb.musyn((A, B, C, D), [[1, 1], [1, 1]], nmeas=1, ncon=1)
    assert time.monotonic() - t0 < 1.0


@pytest.mark.slow
def test_distillation_reaches_the_textbook_mu():
    P, blocks, ny, nu = distillation()
    r = sb.musyn(P, blocks, nmeas=ny, ncon=nu, max_iter=10)
    assert r.mu_upper < 1.036          # dkpy's final value
    assert r.mu_upper <= 1.02          # the aim
    # two complex scalars and a full block: mu is the D-scaling bound (three full blocks),
    # so the certified bounds meet; with the barrier-only analysis they were 0.3 % apart
    # (its bounded scalings stayed loose at DC)
    assert r.mu_upper * (1 - 1e-3) <= r.mu_lower <= r.mu_upper
    assert r.iterations[0].mu_upper > 1.15      # the unscaled H-infinity start


@pytest.mark.slow
def test_beam_musyn_is_recertified_and_not_worse_than_hinf():
    model = sb.assemble(sb.paper_beam(n_elements=4))
    kw = dict(voltage_weight=1e-5, sensor_noise=1.0)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(0.1, 0.3, 0.1), **kw)
    h = sb.hinfsyn(sb.plant(model, **kw), backoff=1.05)
    r = sb.musyn(up, level=1.2 * h.gamma_opt, max_iter=6, order=40)
    assert r.mu_lower <= r.mu_upper < 1.0         # robust performance at 1.2 gamma_opt
    assert r.complex_mu_upper >= r.mu_upper * (1 - 1e-3)
    assert r.reduced.stable and r.reduced.order == 40
    g_mu, g_h = sb.wcgain(up, r.K), sb.wcgain(up, h.K)
    assert h.gamma_opt <= g_mu.lower <= g_mu.upper < 1.2 * h.gamma_opt
    assert g_mu.upper < g_h.upper


def test_complex_structures_use_the_d_steps_bounds_as_the_certified_analysis():
    """With complex scalars and full blocks only, an iteration's analysis is the D step's
    converged pointwise bounds: its peak agrees with mussv computed independently at every
    grid frequency, and the lower bound is verified and below it."""
    from smartbeam.design import musyn as m

    P, blocks, nmeas, ncon = distillation()
    pb = m._problem(P, blocks, nmeas, ncon, 1.0)
    assert m._pointwise_is_exact(pb.st)
    assert not m._pointwise_is_exact(sb.systems.blocks.as_structure([[-1, 0], [2, 2]]))
    K = sb.hinfsyn(P, nmeas, ncon, rtol=1e-3).K
    _, N = m._closed(pb, K)
    grid = m.design_grid(pb.s.A)
    w, r, lo, bounds = m._analysis(N, pb, grid, 1e-3, time.monotonic() + 60)
    assert len(bounds) == w.size
    G = freqresp((N.A, N.B, N.C, N.D), w)
    ref = np.array([sb.mussv(G[:, :, k], blocks, lower=False).upper for k in range(w.size)])
    assert r.peak_upper == max(b.upper for b in bounds)
    assert abs(r.peak_upper / ref.max() - 1) <= 2e-3        # both within rtol of optimal
    assert 0 < lo <= r.peak_upper and lo >= 0.99 * r.peak_upper


def test_a_long_iteration_history_prints_with_a_gap_marker():
    """Ten iterations print the first and last four and a row naming the ones left out
    (without it, iterations 0-3 then 6-9 read as if 4 and 5 never ran)."""
    from dataclasses import replace

    A, B, C, D = _single_block_plant()
    B = np.hstack([np.zeros((2, 1)), B])
    C = np.vstack([np.zeros((1, 2)), C])
    D = np.block([[np.zeros((1, 1)), np.zeros((1, 3))], [np.zeros((3, 1)), D]])
    r = sb.musyn((A, B, C, D), [[1, 1], [2, 2]], nmeas=1, ncon=1, max_iter=1)
    it = r.iterations[0]
    long = replace(r, iterations=tuple(replace(it, index=i) for i in range(10)))
    text = repr(long)
    assert "iteration 3" in text and "iteration 6" in text and "iteration 4 " not in text
    assert "iterations 4..5 in .iterations" in text
    assert len(text.splitlines()) <= 20
