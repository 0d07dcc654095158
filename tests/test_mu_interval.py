"""mu upper bounds certified on frequency intervals (KYP pencil) and on the whole axis."""

from __future__ import annotations

import numpy as np
import pytest

import smartbeam as sb
from smartbeam.robust.mu import solve
from smartbeam.robust.mu_interval import (
    certified_interval,
    certify_axis,
    lmi_crossings,
)
from smartbeam.systems.freqresp import freqresp


def spike_loop(zeta=1e-4, a=1.0, mu_exact=2.0):
    """One real scalar closing K / ((s + a)(s^2 + 2 zeta s + 1)). M(j w) is real only at
    w = 0 and at w_c = sqrt(1 + 2 a zeta), where M(j w_c) = -K / (2 zeta (a^2 + 1 + 2 a
    zeta)); K is chosen so that this is -mu_exact. So the exact real mu is mu_exact at w_c
    and 0 elsewhere (but K / a at DC): a 50 % change of the parameter puts a pole on the
    imaginary axis, and no grid sees it."""
    K = mu_exact * 2 * zeta * (a * a + 1 + 2 * a * zeta)
    # controllable canonical form of K / (s^3 + c2 s^2 + c1 s + c0)
    c2, c1, c0 = a + 2 * zeta, 1 + 2 * a * zeta, a
    A = np.array([[0, 1, 0], [0, 0, 1], [-c0, -c1, -c2]], float)
    B = np.array([[0.0], [0.0], [1.0]])
    C = np.array([[K, 0.0, 0.0]])
    return (A, B, C, np.zeros((1, 1))), np.sqrt(1 + 2 * a * zeta), K / a


def test_spike_loop_reference_is_exact():
    sys, wc, dc = spike_loop()
    m = freqresp(sys, [wc])[0, 0, 0]
    assert abs(m.real + 2.0) < 1e-9 and abs(m.imag) < 1e-9
    # the closed loop 1 - delta M with delta = -1/2 has a pole at j w_c
    A, B, C, _ = sys
    poles = np.linalg.eigvals(A + B @ (-0.5 * C))
    assert np.min(np.abs(poles - 1j * wc)) < 1e-9


def test_grid_misses_the_spike_the_cover_does_not_claim_it():
    sys, wc, dc = spike_loop()
    blocks = [sb.RealRepeated(1)]
    grid = sb.mu_response(sys, blocks)
    assert grid.peak_upper < 0.01            # the grid-only estimate: "infinitely robust"
    low = certify_axis(sys, blocks, level=1e-3)
    assert not low.guaranteed                # never a silent partial cover
    assert abs(low.covered - wc) < 1e-3 * wc and "rad/s" in low.reason
    ok = certify_axis(sys, blocks, level=2.0 * (1 + 1e-3))
    assert ok.guaranteed and ok.level >= 2.0  # not below the exact peak
    assert ok.intervals[0].low == 0.0 and ok.intervals[-1].high == np.inf
    for a, b in zip(ok.intervals, ok.intervals[1:], strict=False):
        assert b.low <= a.high               # contiguous cover


def _random_stable(rng, n, p, q):
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    return (A, rng.standard_normal((n, q)), rng.standard_normal((p, n)),
            0.3 * rng.standard_normal((p, q)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_interval_ends_are_crossings_and_the_inside_is_certified(seed):
    rng = np.random.default_rng(seed)
    sys = _random_stable(rng, 6, 3, 3)
    blocks = [sb.RealRepeated(1), sb.ComplexRepeated(1), sb.ComplexFull(1, 1)]
    w0 = 1.0
    b = solve(freqresp(sys, [w0])[..., 0], blocks, lower=False, full=False)
    beta = 1.05 * b.upper
    low, high, tol = certified_interval(sys, b.scalings, beta, w0)
    assert low < w0 < high
    ends = [x for x in (low, high) if 0 < x < np.inf]
    scale = max(1.0, beta**2)
    for x in ends:   # an end is a crossing (moved inwards by its accuracy): lambda ~ 0
        lam = b.scalings.residual(freqresp(sys, [x])[..., 0], beta)
        assert lam <= 0 and lam > -1e-4 * scale
        assert np.min(np.abs(lmi_crossings(sys, b.scalings, beta) - x)) <= 2 * tol + 1e-12
    hi = high if np.isfinite(high) else 1e4 * max(w0, 1.0)
    xs = rng.uniform(low, hi, 1000)
    G = freqresp(sys, xs)
    lams = [b.scalings.residual(G[..., k], beta) for k in range(xs.size)]
    assert max(lams) < 0


def test_full_block_cover_is_the_hinf_norm():
    rng = np.random.default_rng(5)
    sys = _random_stable(rng, 5, 2, 2)
    n, _ = sb.hinfnorm(sys)
    c = certify_axis(sys, [sb.ComplexFull(2, 2)], level=0.5 * n)
    assert c.guaranteed
    assert n <= c.level <= n * (1 + 1e-3) ** 3


def test_bad_level_is_a_clear_error():
    sys, _, _ = spike_loop()
    with pytest.raises(sb.ConfigError, match="level"):
        certify_axis(sys, [sb.RealRepeated(1)], level=-1.0)


@pytest.mark.parametrize("seed", [3, 11, 29])
def test_no_false_certificate_below_the_spike_in_other_realizations(seed):
    """The same loop in a random state basis and with other damping: a level below the exact
    mu is never certified (the cover stops with a reason); just above it, it is."""
    rng = np.random.default_rng(seed)
    (A, B, C, D), wc, _ = spike_loop(zeta=10 ** rng.uniform(-5, -2), a=10 ** rng.uniform(-1, 1))
    T = rng.standard_normal((3, 3)) + 3 * np.eye(3)
    Ti = np.linalg.inv(T)
    sys = (Ti @ A @ T, Ti @ B, C @ T, D)
    for level in (1e-3, 0.5, 1.9):
        c = certify_axis(sys, [sb.RealRepeated(1)], level, max_intervals=400)
        assert not c.guaranteed or c.level >= 2.0
    assert certify_axis(sys, [sb.RealRepeated(1)], 2.002, max_intervals=400).guaranteed


def test_mu_response_guaranteed_flag_never_certifies_below_the_spike():
    sys, wc, _ = spike_loop()
    blocks = [sb.RealRepeated(1)]
    grid = sb.mu_response(sys, blocks)
    assert not grid.guaranteed and "certify=True" in grid.guarantee
    r = sb.mu_response(sys, blocks, certify=True)
    # the grid says ~0; the exact mu is 2 at w_c: no whole-axis level below 2 may be claimed
    assert r.peak_upper < 0.01
    assert (not r.guaranteed and np.isnan(r.certified_level)) or r.certified_level >= 2.0
    assert r.guaranteed or "rad/s" in r.guarantee


def test_mu_response_guaranteed_on_a_resonance():
    A = np.array([[0.0, 1.0], [-1.0, -0.02]])          # zeta = 0.01: |M| peaks at 50.0025
    r = sb.mu_response((A, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]), [sb.ComplexFull(1, 1)],
                       certify=True)
    exact = 1.0 / (0.02 * np.sqrt(1 - 0.01**2))
    assert r.guaranteed and exact <= r.certified_level <= 1.03 * exact


def _random_loop(rng, nx=6, n=3):
    A = rng.standard_normal((nx, nx))
    A -= (np.abs(np.linalg.eigvals(A).real).max() + 0.3) * np.eye(nx)
    return (A, rng.standard_normal((nx, n)), rng.standard_normal((n, nx)),
            0.1 * rng.standard_normal((n, n)))


def _scalings(rng, n, spread):
    """Hermitian positive definite D (eigenvalues spread over ``spread`` decades), small G."""
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n)))
    D = (Q * np.logspace(-spread, 0, n)) @ Q.conj().T
    H = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    return sb.MuScalings(D, D, 0.05 * (H + H.conj().T))


@pytest.mark.parametrize("seed", range(6))
def test_window_test_is_sound(seed):
    """Where _negative_on says the LMI is negative on a window, it is at 1,000 random
    frequencies of that window (checked directly)."""
    from smartbeam.robust.mu_kyp import _negative_on, _scaled_frame
    from smartbeam.systems._ss import as_arrays

    rng = np.random.default_rng(seed)
    s = as_arrays(_random_loop(rng))
    sc = _scalings(rng, 3, spread=6)
    frame = _scaled_frame(s, sc)
    M = freqresp(s, np.geomspace(0.01, 100, 200))
    peak = max(np.sqrt(max(np.linalg.eigvals(np.linalg.solve(sc.D_right, sc.lmi(M[..., k], 0.0)
                                                             )).real.max(), 0))
               for k in range(M.shape[-1]))
    beta = 1.3 * peak + 1e-3
    proved = 0
    for x in rng.uniform(0.05, 20.0, 12):
        for h in (1e-3, 1e-2, 1e-1):
            if _negative_on(s, sc, frame, beta, float(x), h):
                proved += 1
                pts = rng.uniform(x - h, x + h, 1000)
                G = freqresp(s, pts)
                assert max(sc.residual(G[..., k], beta) for k in range(pts.size)) < 0
    assert proved > 0


@pytest.mark.parametrize("seed", range(4))
def test_pencil_misses_no_sign_change(seed):
    """Every change of the LMI's inertia on a fine grid has a possible crossing of the
    pencil (built in the frame that removes D by congruence) in that grid cell."""
    import scipy.linalg as sla

    from smartbeam.robust.mu_kyp import _crossings
    from smartbeam.systems._ss import as_arrays

    rng = np.random.default_rng(10 + seed)
    s = as_arrays(_random_loop(rng))
    sc = _scalings(rng, 3, spread=4)
    w = np.geomspace(0.01, 100, 3000)
    G = freqresp(s, w)
    lam1 = np.array([sc.residual(G[..., k], 1.0) for k in range(w.size)])
    # lam(beta) = lam(1) + 1 - beta^2: at beta^2 = median + 1 the LMI changes inertia
    beta = float(np.sqrt(np.median(lam1) + 1.0))
    npos = np.array([np.sum(sla.eigh(sc.lmi(G[..., k], beta), sc.D_right,
                                     eigvals_only=True) > 0) for k in range(w.size)])
    cells = np.flatnonzero(np.diff(npos) != 0)
    assert cells.size > 0
    ws, acc = _crossings(s, sc, beta)
    for k in cells:
        assert np.any((ws >= w[k] - acc) & (ws <= w[k + 1] + acc)), (w[k], w[k + 1])
