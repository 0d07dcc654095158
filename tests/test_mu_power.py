"""Mixed-mu lower bound by the power iteration: closed forms, brute force, mussv's upper bound,
verification of every perturbation, warm starts and the time bound."""

import itertools
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import smartbeam as sb
from smartbeam.robust._mu_lower import lower_bound
from smartbeam.robust._mu_power import power_lower, power_search, verify_perturbation
from smartbeam.systems.blocks import ComplexFull, RealRepeated, as_structure


def _cplx(rng, shape):
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


def _check_delta(M, s, lo, delta):
    """delta is structured, verified, and lo = 1/|delta|."""
    assert verify_perturbation(M, delta)
    assert_allclose(lo, 1.0 / s.delta_norm(delta), rtol=1e-12)
    mask = np.zeros(delta.shape, bool)
    for b, rs, cs in zip(s.blocks, s.row_slices, s.col_slices, strict=True):
        mask[rs, cs] = True
        blk = delta[rs, cs]
        if not isinstance(b, ComplexFull):
            assert_allclose(blk, blk[0, 0] * np.eye(b.n), atol=1e-15)
        if isinstance(b, RealRepeated):
            assert blk[0, 0].imag == 0
    assert not np.any(delta[~mask])


def test_single_full_block_is_sigma_max():
    rng = np.random.default_rng(1)
    M = _cplx(rng, (2, 3))                       # Delta is 3 x 2
    s = as_structure([ComplexFull(3, 2)])
    lo, d = power_lower(M, s)
    assert_allclose(lo, np.linalg.norm(M, 2), rtol=1e-7)
    _check_delta(M, s, lo, d)


def test_complex_repeated_is_spectral_radius():
    rng = np.random.default_rng(2)
    M = _cplx(rng, (5, 5))
    s = as_structure([sb.ComplexRepeated(5)])
    lo, d = power_lower(M, s)
    assert_allclose(lo, np.abs(np.linalg.eigvals(M)).max(), rtol=1e-7)
    _check_delta(M, s, lo, d)


def test_real_repeated_is_largest_real_eigenvalue():
    """Real M whose dominant eigenvalue is real: the power iteration finds it; for complex M
    it may not converge, and never claims more than the exact value."""
    rng = np.random.default_rng(3)
    V = rng.standard_normal((4, 4))
    M = V @ np.diag([-2.0, 1.0, 0.5, 0.2]) @ np.linalg.inv(V)
    s = as_structure([RealRepeated(4)])
    lo, d = power_lower(M, s)
    assert_allclose(lo, 2.0, rtol=1e-7)
    _check_delta(M, s, lo, d)
    for seed in range(4):
        Mc = _cplx(np.random.default_rng(30 + seed), (4, 4))
        lam = np.linalg.eigvals(Mc)
        exact = 0.0                               # no real eigenvalue: mu = 0
        lo, d = power_lower(Mc, s)
        assert lo <= exact + 1e-12 and d is None
        assert lam.imag.min() != 0


def test_repeated_vs_independent_real_scalars():
    """M = [[0, 2], [-0.5, 0]]: mu = 0 for delta I_2 (eigenvalues +-i), mu = 1 for two
    independent real scalars (det(I - M diag(d1, d2)) = 1 + d1 d2 = 0 at d1 = -d2 = 1)."""
    M = np.array([[0, 2], [-0.5, 0]], dtype=complex)
    assert power_lower(M, as_structure([RealRepeated(2)])) == (0.0, None)
    s = as_structure([RealRepeated(1), RealRepeated(1)])
    lo, d = power_lower(M, s)
    assert lo <= 1.0 + 1e-9                       # never above the exact value
    if d is not None:
        _check_delta(M, s, lo, d)
    lo, d = lower_bound(M, s)                     # SLSQP path for purely real structures
    assert_allclose(lo, 1.0, rtol=1e-9)


def _brute_real_full(M, nreal, sizes, ngrid):
    """Exact mu for real blocks delta_i I_{k_i} (first rows/cols) and one full complex block:
    1/mu = min over real d of max(|d|_inf, 1/sigma_max(F(d))), F the upper LFT of M closed by
    diag(d); dense grid over the box, then a zoomed grid around the best point."""
    k = sum(sizes)
    M11, M12, M21, M22 = M[:k, :k], M[:k, k:], M[k:, :k], M[k:, k:]

    def inv_norm(d):
        D = np.diag(np.repeat(d, sizes))
        try:
            X = np.linalg.solve(np.eye(k) - M11 @ D, M12)
        except np.linalg.LinAlgError:
            return np.abs(d).max()
        sv = np.linalg.norm(M22 + M21 @ D @ X, 2)
        return max(np.abs(d).max(), 1.0 / sv)

    best_val, best_d, half = np.inf, np.zeros(nreal), 1.0 / np.linalg.norm(M, 2) * 4
    center = np.zeros(nreal)
    for level in range(9):
        g = np.linspace(-half, half, ngrid if level == 0 else 21)
        for d in itertools.product(g, repeat=nreal):
            v = inv_norm(center + np.array(d))
            if v < best_val:
                best_val, best_d = v, center + np.array(d)
        center, half = best_d, 4 * half / (len(g) - 1)
    return 1.0 / best_val


@pytest.mark.parametrize("seed", range(4))
def test_brute_force_real_and_full_block(seed):
    rng = np.random.default_rng(40 + seed)
    M = _cplx(rng, (4, 4))
    s = as_structure([RealRepeated(2), ComplexFull(2, 2)])
    exact = _brute_real_full(M, 1, [2], 401)
    lo, d = power_lower(M, s, seed=seed)
    assert exact * 0.98 <= lo <= exact * (1 + 1e-5)
    _check_delta(M, s, lo, d)


@pytest.mark.parametrize("seed", range(3))
def test_brute_force_two_real_and_full_block(seed):
    rng = np.random.default_rng(50 + seed)
    M = _cplx(rng, (4, 4))
    s = as_structure([RealRepeated(1), RealRepeated(1), ComplexFull(2, 2)])
    exact = _brute_real_full(M, 2, [1, 1], 61)
    lo, d = power_lower(M, s, seed=seed)
    assert exact * 0.98 <= lo <= exact * (1 + 1e-5)
    _check_delta(M, s, lo, d)


@pytest.mark.parametrize("seed", range(3))
def test_complex_structures_with_exact_upper_bound(seed):
    """At most three complex blocks (2S + F <= 3): the D-scaling upper bound equals mu
    (Packard & Doyle 1993), so mussv's certified upper bound is the exact value."""
    rng = np.random.default_rng(60 + seed)
    blocks = [ComplexFull(1, 1), ComplexFull(2, 1), ComplexFull(1, 2)]
    s = as_structure(blocks)
    M = _cplx(rng, s.m_shape)
    lo, d = power_lower(M, s, seed=seed)
    up = sb.mussv(M, blocks, lower=False).upper
    assert up * 0.98 <= lo <= up * (1 + 1e-9)
    _check_delta(M, s, lo, d)


_BLOCK = st.one_of(
    st.builds(RealRepeated, st.integers(1, 2)),
    st.builds(sb.ComplexRepeated, st.integers(1, 2)),
    st.builds(ComplexFull, st.integers(1, 2), st.integers(1, 2)))


@settings(max_examples=25, deadline=None)
@given(blocks=st.lists(_BLOCK, min_size=1, max_size=3), seed=st.integers(0, 2**16),
       real_m=st.booleans())
def test_lower_below_mussv_upper(blocks, seed, real_m):
    s = as_structure(blocks)
    rng = np.random.default_rng(seed)
    M = rng.standard_normal(s.m_shape) + (0 if real_m else 1j * rng.standard_normal(s.m_shape))
    lo, d = power_lower(M, s, seed=seed, max_time=0.5)
    up = sb.mussv(M, blocks, lower=False).upper
    # a perturbation counts as verified when sigma_min(I - M Delta) <= 1e-8 (1 + |M| |Delta|),
    # so its 1/|Delta| may exceed the exact mu by that much (hypothesis found 8e-9 on a real
    # 2 x 2 with one repeated real scalar, where the upper bound is the exact closed form)
    slack = 0.0 if d is None else 1e-8 * (1 + np.linalg.norm(M, 2) * np.linalg.norm(d, 2))
    assert lo <= up * (1 + 1e-9 + slack)
    if d is None:
        assert lo == 0.0
    else:
        _check_delta(M, s, lo, d)


def _rp_like(rng, n=8):
    """Robust-performance shape: three real repeated scalars and a full block."""
    blocks = [RealRepeated(n), RealRepeated(n), RealRepeated(n), ComplexFull(4, 4)]
    s = as_structure(blocks)
    return s, _cplx(rng, s.m_shape) / np.sqrt(s.m_shape[0])


def test_warm_start_saves_iterations():
    """Nearby matrices warm-started from the previous perturbation: the warm run converges to
    the same value in fewer iterations than a cold start (linear convergence: the saving is
    the transient, not the asymptotic rate)."""
    rng = np.random.default_rng(70)
    s = as_structure([RealRepeated(2), sb.ComplexRepeated(2), ComplexFull(3, 3)])
    M0 = _cplx(rng, s.m_shape)
    dM = _cplx(rng, s.m_shape)
    lo0, d, _ = power_search(M0, s, max_iter=1000)
    warm_its, cold_its = [], []
    for k in range(1, 6):
        M = M0 + 1e-4 * k * dM
        lo, d, it = power_search(M, s, warm=d, max_iter=1000, n_starts=1)
        lo_c, _, it_c = power_search(M, s, max_iter=1000, n_starts=1)
        assert d is not None and lo >= lo_c * (1 - 1e-6)
        warm_its.append(it[0])
        cold_its.append(it_c[0])
    assert sum(warm_its) < 0.8 * sum(cold_its)


def test_time_bound():
    rng = np.random.default_rng(80)
    s = as_structure([RealRepeated(16), RealRepeated(16), RealRepeated(16), ComplexFull(12, 12)])
    M = _cplx(rng, s.m_shape)
    power_lower(M, s, max_time=0.05)               # warm-up (imports, BLAS)
    t = time.perf_counter()
    power_lower(M, s, max_time=0.05, max_iter=10**6)
    assert time.perf_counter() - t < 0.2


def test_lower_bound_uses_power_and_keeps_quality():
    """lower_bound (power iteration + one SLSQP polish) is at least the SLSQP-only value."""
    rng = np.random.default_rng(90)
    for _ in range(3):
        s, M = _rp_like(rng, 3)
        M = M / np.linalg.norm(M, 2)
        new, d = lower_bound(M, s)
        old, _ = lower_bound(M, s, power=False)
        assert new >= 0.995 * old
        _check_delta(M, s, new, d)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), start=st.sampled_from([-1.0, -0.3, 0.0, 0.7, 1.0]),
       scale=st.sampled_from([1e-3, 1.0, 1e3, np.inf]))
def test_the_real_block_step_is_the_clipped_projected_step(seed, start, scale):
    """align's real-block update (min/max, the cheap form) equals np.clip of the projected
    step bit for bit, also where it saturates at +-1 and for a non-finite step."""
    from smartbeam.robust._lapack import vnorm
    from smartbeam.robust._mu_power import _Blocks

    rng = np.random.default_rng(seed)
    s = as_structure([sb.RealRepeated(3), sb.ComplexFull(2, 2), sb.RealRepeated(2)])
    blocks = _Blocks(s)
    n = s.delta_shape[0]
    a = (rng.standard_normal(n) + 1j * rng.standard_normal(n)) * scale
    z = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    parts = [start, (np.ones(2) / np.sqrt(2), np.ones(2) / np.sqrt(2)), -start]
    with np.errstate(invalid="ignore", over="ignore"):
        out = blocks.align(parts, a, z, step=True)
        for i in blocks.real:
            ai, zi = a[blocks.cs[i]], z[blocks.rs[i]]
            den = vnorm(ai) * vnorm(zi)
            want = (float(np.clip(parts[i] + np.vdot(zi, ai).real / den, -1.0, 1.0))
                    if den > 1e-300 else parts[i])
            assert (np.isnan(want) and np.isnan(out[i])) or out[i] == want
            assert type(out[i]) is float
