"""mu over frequency: the pole-aware grid finds a zeta = 1e-5 peak that a log grid misses."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import smartbeam as sb
from smartbeam.errors import AssumptionError, ConfigError


def two_mode_system(zeta):
    """Two uncoupled modes at 1 and 3 rad/s, 2 inputs / 2 outputs, damping zeta."""
    A = np.zeros((4, 4))
    for k, wn in enumerate((1.0, 3.0)):
        A[2 * k:2 * k + 2, 2 * k:2 * k + 2] = [[0, 1], [-wn**2, -2 * zeta * wn]]
    B = np.array([[0, 0], [1, 0.5], [0, 0], [0.3, 1]])
    C = np.array([[1, 0, 0.2, 0], [0, 0, 1, 0]])
    return A, B, C, np.zeros((2, 2))


def test_lightly_damped_peak_is_not_missed():
    sys = two_mode_system(1e-5)
    blocks = [sb.ComplexRepeated(1), sb.ComplexRepeated(1)]
    r = sb.mu_response(sys, blocks, lower=True)
    grid = sb.mu_response(sys, blocks, omega=np.logspace(-1, 2, 500), lower=False)
    assert grid.peak_upper < r.peak_upper / 10          # the naive grid is off by > 10x
    # reference: exact peak of the first mode, found by dense sampling at the resonance
    w = 1.0 + np.linspace(-5e-5, 5e-5, 2001)
    from smartbeam.systems.freqresp import freqresp
    G = freqresp(sys, w)
    ref = max(sb.mussv(G[:, :, k], blocks, lower=False).upper for k in range(0, 2001, 50))
    assert r.peak_upper >= 0.99 * ref
    assert_allclose(r.peak_frequency, 1.0, rtol=1e-4)
    assert np.all(r.lower <= r.upper)
    assert r.peak_lower >= 0.98 * r.peak_upper


def test_bounds_match_pointwise_mussv_and_certificates():
    sys = two_mode_system(0.05)
    blocks = [sb.RealRepeated(1), sb.ComplexFull(1, 1)]
    w = np.array([0.5, 1.0, 2.0])
    r = sb.mu_response(sys, blocks, omega=w)
    from smartbeam.systems.freqresp import freqresp
    G = freqresp(sys, w)
    for k in range(3):
        b = sb.mussv(G[:, :, k], blocks)
        assert r.lower[k] <= b.upper * (1 + 1e-6) and b.lower <= r.upper[k] * (1 + 1e-6)
    pb = r.peak_bounds
    assert pb.scalings.residual(G[:, :, int(np.argmax(r.upper))], pb.upper) <= 0


def test_unstable_or_mismatched_systems_are_rejected():
    A, B, C, D = two_mode_system(0.05)
    with pytest.raises(AssumptionError):
        sb.mu_response((-A, B, C, D), [sb.ComplexFull(2, 2)])
    with pytest.raises(ConfigError):
        sb.mu_response((A, B, C, D), [sb.ComplexFull(3, 2)])


def _rp_like_system(seed=0, n=6):
    """A random stable system with two real scalars, a repeated real pair and a 2 x 2 full
    block (the shape of the paper's robust-performance problem)."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.3) * np.eye(n)
    return A, rng.standard_normal((n, 6)), rng.standard_normal((6, n)), np.zeros((6, 6))


BLOCKS = [sb.RealRepeated(1), sb.RealRepeated(1), sb.RealRepeated(2), sb.ComplexFull(2, 2)]


@pytest.mark.parametrize("seed", range(3))
def test_stacked_recertification_equals_one_matrix_at_a_time(seed):
    """recertify_many (one stacked Hermitian eigenvalue problem) gives, on every matrix, the
    bound of the one-matrix certificate (the generalized eigenvalue problem of solve's
    _certify with the same scalings; inf where that certifies nothing below sigma_max), and
    recertify agrees; each bound's certificate holds."""
    from smartbeam.robust._mu_recertify import recertify_many
    from smartbeam.robust._square import square_form
    from smartbeam.robust.mu import CERT_TOL, _certify, _scalings_from_state, recertify, solve
    from smartbeam.systems.blocks import as_structure
    from smartbeam.systems.freqresp import freqresp

    s = as_structure(BLOCKS)
    G = freqresp(_rp_like_system(seed), np.logspace(-1, 1, 25))
    ref = solve(G[:, :, 12], s, lower=False, full=False, max_newton=3)
    ups, make = recertify_many(G, s, ref)
    for k in range(G.shape[2]):
        M = G[:, :, k]
        smax = np.linalg.norm(M, 2)
        cert = _certify(M, _scalings_from_state(square_form(s), ref._state[0], smax), smax)
        one = recertify(M, s, ref)
        if cert is None or cert[0] >= smax:
            assert ups[k] == np.inf and one is None
            continue
        assert_allclose(ups[k], cert[0], rtol=1e-10)
        assert_allclose(one.upper, cert[0], rtol=1e-10)
        b = make(k)
        assert b.scalings.residual(M, b.upper) <= CERT_TOL * b.sigma_max**2
    assert np.isfinite(ups).sum() >= 5          # the test is not vacuous


@pytest.mark.parametrize("seed", range(4))
def test_pass_one_skip_keeps_certified_values_and_the_peak(seed, monkeypatch):
    """Pass 1 gives a frequency whose previous scalings certify a value below a lower bound
    on the peak (here the largest sigma_max of the full block's own part) no Newton steps:
    fewer solves, every value still certified, and the same peak bounds as without the
    skip (such frequencies cannot set the peak). The lower bound is one: sigma_max(M_22)
    <= mu <= mussv's upper bound at every frequency."""
    import smartbeam.robust.mu_response as mr
    from smartbeam.systems.blocks import as_structure
    from smartbeam.systems.freqresp import freqresp

    s = as_structure(BLOCKS)
    G = freqresp(_rp_like_system(seed), np.logspace(-1, 1, 60))
    cheap = []
    real_solve = mr.solve

    def counting(*a, **k):
        cheap.append(k.get("max_newton") == 2)
        return real_solve(*a, **k)

    monkeypatch.setattr(mr, "solve", counting)
    on = mr.sweep_matrices(G, s, rtol=1e-3, lower=True)
    n_on, cheap[:] = sum(cheap), []
    floor = mr.full_block_floor(G, s)
    monkeypatch.setattr(mr, "full_block_floor", lambda G, s: 0.0)
    off = mr.sweep_matrices(G, s, rtol=1e-3, lower=True)
    assert n_on < sum(cheap)
    for k, b in enumerate(on):
        assert b.scalings.residual(G[:, :, k], b.upper) <= 1e-9 * b.sigma_max**2
        assert np.linalg.norm(G[4:, 4:, k], 2) <= b.upper * (1 + 1e-12)
    assert floor == pytest.approx(max(np.linalg.norm(G[4:, 4:, k], 2) for k in range(60)))
    assert_allclose(max(b.upper for b in on), max(b.upper for b in off), rtol=1e-3)
    assert_allclose(max(b.lower for b in on), max(b.lower for b in off), rtol=1e-3)


def test_pass_one_keeps_the_better_side_for_skipped_frequencies():
    """A frequency that pass 1 skips keeps the smaller of what the solved frequencies
    before and after it certify, every third frequency or more often is solved, and every
    value is certified."""
    import smartbeam.robust.mu_response as mr
    from smartbeam.robust.mu import recertify
    from smartbeam.systems.blocks import as_structure
    from smartbeam.systems.freqresp import freqresp

    s = as_structure(BLOCKS)
    G = freqresp(_rp_like_system(1), np.logspace(-1, 1, 40))
    res = [None] * G.shape[2]
    mr._cheap_pass(G, s, res, 1e300, 1e-3, 2, np.inf)
    solved = [k for k, b in enumerate(res) if not b.method.endswith("nearby frequency)")]
    assert max(np.diff(solved)) <= mr._MAX_STALE + 1
    skipped = [k for k in range(len(res)) if k not in solved]
    assert skipped
    for j in skipped:
        before = max(k for k in solved if k < j)
        after = [k for k in solved if k > j]
        sides = [recertify(G[:, :, j], s, res[before])]
        if after:
            sides.append(recertify(G[:, :, j], s, res[after[0]]))
        best = min(b.upper for b in sides if b is not None)
        assert res[j].upper <= best * (1 + 1e-9)
        assert res[j].scalings.residual(G[:, :, j], res[j].upper) <= 1e-9 * res[j].sigma_max**2
