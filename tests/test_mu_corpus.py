"""Acceptance of the lower bound on the corpus of small problems with exact mu
(``tests/mu_corpus.py``; the whole 1000-problem corpus: ``benchmarks/bench_mu.py --corpus``).

On the 100-problem subset: lower >= 0.99 mu on at least 95 % of the cases with mu > 0 and
never below 0.9 mu; upper >= mu (1 - 1e-9) always (a check of the references too); mu = 0
with two real scalars settled (upper 0)."""

import numpy as np
import pytest

import smartbeam as sb
from mu_corpus import corpus, crandn, exact_rc, exact_rr
from smartbeam.robust._mu_real import edge_points, real_search
from smartbeam.systems.blocks import as_structure
from test_mu import assert_certified
from test_mu_lower import brute_two_real


@pytest.fixture(scope="module")
def results():
    out = []
    for kind, M, blocks, exact in corpus(100):
        out.append((kind, M, blocks, exact, sb.mussv(M, blocks)))
    return out


def test_references_against_brute_force():
    """The closed-form references against grids that share nothing with them."""
    rng = np.random.default_rng(11)
    for _ in range(6):
        M = crandn(rng, 2, 2)
        assert abs(exact_rr(M) - brute_two_real(M, [1, 1], npts=4000)) <= 1e-6
    for _ in range(3):                         # rc: 2-D grid of (real d1, phase of d2)
        M = crandn(rng, 2, 2)
        m11, m22, d = M[0, 0], M[1, 1], np.linalg.det(M)
        x = np.tan(np.linspace(-1.55, 1.55, 40001))
        f = np.abs(1 - m11 * x) / np.abs(m22 - d * x)
        assert exact_rc(M) >= 1 / np.min(np.maximum(np.abs(x), f)) * (1 - 1e-9)
        assert exact_rc(M) <= 1 / np.min(np.maximum(np.abs(x), f)) * (1 + 1e-3)


def test_corpus_lower_bound_acceptance(results):
    ratios = []
    for kind, M, _, exact, b in results:
        if "do not certify" not in b.method:
            assert_certified(M, b)
        assert b.upper >= exact * (1 - 1e-9), (kind, exact, b.upper)
        assert b.lower <= exact * (1 + 1e-8), (kind, exact, b.lower)
        if exact > 0:
            ratios.append(b.lower / exact)
    ratios = np.array(ratios)
    assert np.mean(ratios >= 0.99) >= 0.95
    assert ratios.min() >= 0.9


def test_corpus_zero_mu_settled(results):
    zero = [(M, b) for kind, M, _, exact, b in results if kind == "rr" and exact == 0]
    assert len(zero) >= 10
    for _, b in zero:
        assert b.upper == 0 and b.lower == 0
        assert "exact test" in b.method


def test_two_real_scalars_exact_is_exact_on_mu_positive(results):
    for kind, _, _, exact, b in results:
        if kind == "rr" and exact > 0:
            assert b.lower >= exact * (1 - 1e-9)
            assert "exact" in b.method


def test_real_matrix_leaves_the_general_search():
    """Real M: real eigenvalues on open sets, the Kronecker pencil is singular, the general
    search runs (the docstring example: mu = 1 with two independent real scalars)."""
    M = np.array([[0, 2], [-0.5, 0]], dtype=complex)
    s = as_structure([sb.RealRepeated(1), sb.RealRepeated(1)])
    assert real_search(M / 2, s) is None
    C0, C1 = np.diag([1.0, 0.0]) @ M, np.diag([0.0, 1.0]) @ M
    assert edge_points(C0.astype(complex), C1.astype(complex)) is None
    b = sb.mussv(M, s)
    assert abs(b.lower - 1) <= 1e-6


def test_repeated_real_blocks_two_scalars_exact():
    """RealRepeated(2) x 2 on a complex 4x4: exact search agrees with the boundary brute
    force of test_mu_lower."""
    rng = np.random.default_rng(123)
    for _ in range(3):
        M = crandn(rng, 4, 4)
        ex = brute_two_real(M, [2, 2])
        b = sb.mussv(M, [sb.RealRepeated(2), sb.RealRepeated(2)])
        assert abs(b.lower - ex) <= 1e-6 * max(ex, 1)
        assert b.upper >= ex * (1 - 1e-9)


def _brute_three(M, n=121):
    """max |real eigenvalue| of M Q on the faces q_i = 1 of the cube: sign changes of
    Im(lambda) along grid lines, linear interpolation (a grid-accurate reference)."""
    g = np.linspace(-1, 1, n)
    best = 0.0
    for i in range(3):
        j, k = (x for x in range(3) if x != i)
        Q = np.zeros((n, n, 3))
        Q[..., i] = 1
        Q[..., j], Q[..., k] = np.meshgrid(g, g, indexing="ij")
        L = np.linalg.eigvals(M[None, None] * Q[:, :, None, :])
        for a in range(n):
            for b in range(1, n):
                cur = L[a, b]
                for lam in L[a, b - 1]:
                    lb = cur[np.argmin(abs(cur - lam))]
                    if np.sign(lam.imag) != np.sign(lb.imag):
                        w = lam.imag / (lam.imag - lb.imag)
                        best = max(best, abs((1 - w) * lam.real + w * lb.real))
    return best


@pytest.mark.parametrize("seed", [0, 1])
def test_three_real_scalars_complex_matrix(seed):
    """The issue's shape (three independent real scalars, complex 3x3): the face scan is at
    least the grid reference (to its accuracy) and verified."""
    rng = np.random.default_rng(300 + seed)
    M = crandn(rng, 3, 3)
    ref = _brute_three(M)
    b = sb.mussv(M, [sb.RealRepeated(1)] * 3)
    assert b.lower >= ref * (1 - 5e-3)
    assert b.upper >= b.lower
    assert "face scan" in b.method


def test_counts_not_clocks():
    """Same answer with a tiny time budget: the exact search is bounded by counts."""
    rng = np.random.default_rng(5)
    M = crandn(rng, 2, 2)
    blocks = [sb.RealRepeated(1), sb.RealRepeated(1)]
    a, b = sb.mussv(M, blocks), sb.mussv(M, blocks, max_time=1e-6)
    assert a.lower == b.lower

