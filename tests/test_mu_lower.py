"""Lower bound of mu: brute force on purely real structures (where the power iteration fails),
each perturbation verified, at least 98 % of the exact mu."""

import itertools

import numpy as np
import pytest
from numpy.testing import assert_allclose

import smartbeam as sb
from smartbeam.robust._mu_lower import verify_perturbation


def _square_boundary(s):
    s = s % 8.0
    side, u = int(s // 2), (s % 2) - 1.0
    return [(1.0, u), (-u, 1.0), (-1.0, -u), (u, -1.0)][side]


def brute_two_real(M, sizes, npts=3000):
    """Exact mu for two real repeated blocks and complex M: the largest |real eigenvalue| of
    M Delta(d) over the boundary of the unit square (Young & Doyle's max rho_R(QM)), found by
    tracking sign changes of Im(lambda) and bisecting."""
    def eig(s):
        return np.linalg.eigvals(M * np.repeat(_square_boundary(s), sizes)[None, :])

    ss = np.linspace(0, 8, npts + 1)
    best, prev = 0.0, eig(ss[0])
    for a, b in itertools.pairwise(ss):
        cur = eig(b)
        for lam in prev:
            lb = cur[np.argmin(np.abs(cur - lam))]
            if np.sign(lam.imag) != np.sign(lb.imag):
                lo, hi, l_lo = a, b, lam
                for _ in range(50):
                    mid = 0.5 * (lo + hi)
                    e = eig(mid)
                    lm = e[np.argmin(np.abs(e - l_lo))]
                    if np.sign(lm.imag) == np.sign(l_lo.imag):
                        lo, l_lo = mid, lm
                    else:
                        hi = mid
                if abs(l_lo.imag) < 1e-8 * max(1.0, abs(l_lo)):
                    best = max(best, abs(l_lo.real))
        prev = cur
    return best if best > 1e-10 * np.linalg.norm(M, 2) else 0.0


def brute_real_matrix(M, sizes, ngrid=31):
    """Exact mu for real M and real repeated blocks: max |real eigenvalue| over a grid of the
    cube surface (real eigenvalues of real matrices persist on open sets)."""
    g = np.linspace(-1, 1, ngrid)
    best = 0.0
    for face in range(len(sizes)):
        for rest in itertools.product(g, repeat=len(sizes) - 1):
            d = list(rest)
            d.insert(face, 1.0)
            lam = np.linalg.eigvals(M * np.repeat(d, sizes)[None, :])
            r = lam[np.abs(lam.imag) < 1e-9]
            if r.size:
                best = max(best, np.abs(r.real).max())
    return best


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_two_real_repeated_blocks_complex_matrix(seed):
    rng = np.random.default_rng(100 + seed)
    M = rng.standard_normal((4, 4)) + 1j * rng.standard_normal((4, 4))
    blocks = [sb.RealRepeated(2), sb.RealRepeated(2)]
    exact = brute_two_real(M, [2, 2])
    b = sb.mussv(M, blocks)
    assert b.lower <= exact * (1 + 1e-6) <= b.upper * (1 + 1e-6)
    assert b.lower >= 0.98 * exact
    if exact > 0:
        assert verify_perturbation(M, b.perturbation)
        d = np.diag(b.perturbation)
        assert_allclose(d.imag, 0, atol=1e-12)         # real perturbation
        assert_allclose(d[:2], d[0]) and assert_allclose(d[2:], d[2])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_three_real_repeated_blocks_real_matrix(seed):
    """The paper's robust-stability structure shape: three repeated real scalars."""
    rng = np.random.default_rng(200 + seed)
    M = rng.standard_normal((6, 6))
    b = sb.mussv(M, [sb.RealRepeated(2)] * 3)
    exact = brute_real_matrix(M, [2, 2, 2])
    assert b.lower >= 0.98 * exact
    assert b.lower <= b.upper * (1 + 1e-9)
    assert exact <= b.upper * (1 + 1e-6)


def test_mixed_real_and_full_block_gap_is_small():
    """Robust-performance shape: real repeated blocks plus a full performance block."""
    rng = np.random.default_rng(7)
    M = rng.standard_normal((8, 8)) + 1j * rng.standard_normal((8, 8))
    b = sb.mussv(M, [sb.RealRepeated(2), sb.RealRepeated(2), sb.ComplexFull(4, 4)])
    assert verify_perturbation(M, b.perturbation)
    assert b.lower >= 0.95 * b.upper
    assert_allclose(np.linalg.norm(b.perturbation, 2), 1 / b.lower, rtol=1e-9)


def test_no_destabilizing_perturbation_gives_zero():
    """Complex M whose real-repeated mu is 0: no real delta makes I - delta M singular."""
    M = np.diag([1j, 2j, -1 + 1j])
    b = sb.mussv(M, [sb.RealRepeated(3)])
    assert b.lower == 0 and b.perturbation is None and b.upper == 0


def test_eigenvalue_near_one_from_a_nearby_start_matches_full_decomposition():
    """The local search's constraint: inverse iteration about 1 from the previous
    evaluation's eigenvectors gives the full decomposition's eigenvalue nearest 1, its
    eigenvector and the gradient vector w."""
    from smartbeam.robust._mu_lower import _eig_near_one

    rng = np.random.default_rng(3)
    M = rng.standard_normal((8, 8)) + 1j * rng.standard_normal((8, 8))
    D = np.diag(rng.standard_normal(8) * 0.3)
    lam0, w0, x0, vecs = _eig_near_one(M, D)                 # full decomposition
    D2 = D + 1e-3 * np.diag(rng.standard_normal(8))
    lam1, w1, x1, _ = _eig_near_one(M, D2)
    lam2, w2, x2, _ = _eig_near_one(M, D2, start=vecs)       # inverse iteration
    assert abs(lam2 - lam1) <= 1e-12 * abs(lam1)
    all_l = np.linalg.eigvals(M @ D2)
    assert abs(lam2 - all_l[np.argmin(abs(all_l - 1))]) <= 1e-10
    ph = np.vdot(x1, x2) / abs(np.vdot(x1, x2))              # same eigenvector up to phase
    assert np.allclose(x2, ph * x1, atol=1e-9)
    assert np.allclose(np.vdot(w2, x2), np.vdot(w1, x1), atol=1e-9)  # w^* x invariant


def _rank_one(seed, n):
    rng = np.random.default_rng(seed)
    u, v = (rng.standard_normal((n, 1)) + 1j * rng.standard_normal((n, 1)) for _ in range(2))
    return u @ v.conj().T


MIXED = [sb.RealRepeated(2), sb.ComplexRepeated(1), sb.RealRepeated(1), sb.ComplexFull(2, 2)]


def test_cold_mussv_skips_the_multistart_once_the_gap_is_closed(monkeypatch):
    """Cold mussv runs the power iteration, then the upper bound, then the rest of the
    lower-bound search only while the gap exceeds rtol: on a rank-one matrix (mu equals the
    D-G bound) the power iteration closes it, and no SLSQP start runs."""
    import smartbeam.robust._mu_lower as ml

    calls = []
    real = ml._multistart
    monkeypatch.setattr(ml, "_multistart", lambda *a, **k: calls.append(1) or real(*a, **k))
    M = _rank_one(3, 6)
    b = sb.mussv(M, MIXED, rtol=1e-3)
    assert b.upper <= b.lower * (1 + 1e-3) * (1 + 1e-9)
    assert verify_perturbation(M, b.perturbation)
    assert calls == []
    sb.mussv(M, MIXED, upper=False)                      # the unstaged search does run it
    assert calls


def test_warm_mussv_is_staged_too(monkeypatch):
    """A warm-started call with both bounds (a sweep's refinement: the previous frequency's
    upper-bound result, no perturbation) is staged as a cold one: on a rank-one matrix the
    power iteration closes the gap and no SLSQP run (polish or multistart) follows; the
    bounds are those of the cold call."""
    import smartbeam.robust._mu_lower as ml

    calls = []
    real = ml.local_search
    monkeypatch.setattr(ml, "local_search", lambda *a, **k: calls.append(1) or real(*a, **k))
    M = _rank_one(3, 6)
    warm = sb.mussv(M * (1 + 1e-3), MIXED, lower=False, rtol=1e-3)
    b = sb.mussv(M, MIXED, rtol=1e-3, warm_start=warm)
    assert calls == []
    assert b.upper <= b.lower * (1 + 1e-3) * (1 + 1e-9)
    assert verify_perturbation(M, b.perturbation)
    cold = sb.mussv(M, MIXED, rtol=1e-3)
    assert abs(b.upper - cold.upper) <= 1e-3 * cold.upper


@pytest.mark.parametrize("seed", range(6))
def test_cold_mussv_bounds_match_the_separate_searches(seed):
    """The staged search (power iteration, upper bound, then the rest with the upper bound
    as target) is as good as the two bounds computed separately: the upper bound is the
    converged one or within rtol of the lower bound, the lower bound the full search's or
    within rtol of the upper bound, and its perturbation is verified.

    The staged upper-bound solve starts with the power iteration's lower bound as its target,
    so it follows another central path than the separate call; both stop once the barrier
    certifies that less than ``tol = min(1e-4, rtol / 10)`` (relative) is left to gain, so
    two converged values agree to that ``tol``, not to round-off."""
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((6, 6)) + 1j * rng.standard_normal((6, 6))
    rtol = 1e-3
    tol = min(1e-4, 0.1 * rtol)
    both = sb.mussv(M, MIXED, rtol=rtol)
    up = sb.mussv(M, MIXED, lower=False, rtol=rtol).upper
    lo = sb.mussv(M, MIXED, upper=False, rtol=rtol).lower
    assert both.lower <= both.upper
    assert both.upper <= max(up, both.lower * (1 + rtol)) * (1 + tol)
    assert both.lower >= min(lo, both.upper / (1 + rtol)) * (1 - 1e-6)
    if both.perturbation is not None:
        assert verify_perturbation(M, both.perturbation)
        s = sb.systems.blocks.as_structure(MIXED)
        assert_allclose(1.0 / s.delta_norm(both.perturbation), both.lower, rtol=1e-12)


def test_golden_steps_run_the_power_iteration_without_random_starts(monkeypatch):
    """A warm-started lower bound without the polish (a golden-section step along frequency)
    runs the power iteration from the warm start and the principal singular pair only; the
    random start is added only when those find no verified perturbation, and calls with the
    polish keep it."""
    import smartbeam.robust._mu_lower as ml

    s = sb.systems.blocks.as_structure(MIXED)
    rng = np.random.default_rng(5)
    M = rng.standard_normal((6, 6)) + 1j * rng.standard_normal((6, 6))
    warm = sb.mussv(M, MIXED, upper=False).perturbation
    M2 = M + 1e-3 * rng.standard_normal((6, 6))
    seen = []
    real = ml.power_search
    monkeypatch.setattr(ml, "power_search",
                        lambda *a, **k: seen.append(k["n_starts"]) or real(*a, **k))
    lo, d = ml.lower_bound(M2, s, warm=warm, polish=False)
    assert seen == [1] and d is not None and verify_perturbation(M2, d)
    seen.clear()
    ml.lower_bound(M2, s, warm=warm, polish=True)
    assert seen == [2]
    seen.clear()
    monkeypatch.setattr(ml, "power_search", lambda *a, **k: seen.append(k["n_starts"]) or (
        (0.0, None, []) if k["n_starts"] == 1 else real(*a, **k)))
    lo2, d2 = ml.lower_bound(M2, s, warm=warm, polish=False)
    assert seen == [1, 2] and d2 is not None
