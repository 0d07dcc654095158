"""mu of a matrix: closed forms, the repeated-versus-independent example, rank-one matrices,
certificates and the structure's symmetries (hypothesis)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import smartbeam as sb
from smartbeam.errors import ConfigError
from smartbeam.robust._mu_closed_form import rank_one_mu
from smartbeam.systems.blocks import as_structure


def crandn(rng, *shape):
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


def assert_certified(M, b, rtol_gap=None):
    """Both certificates hold and lower <= upper <= sigma_max."""
    M = np.asarray(M, dtype=complex)
    smax = np.linalg.norm(M, 2)
    assert 0 <= b.lower <= b.upper <= smax * (1 + 1e-9)
    sc = b.scalings
    for D in (sc.D_left, sc.D_right):
        assert_allclose(D, D.conj().T, atol=1e-12)
        assert np.linalg.eigvalsh(D).min() > 0
    assert sc.residual(M, b.upper) <= 1e-9 * smax**2
    if b.perturbation is None:
        assert b.lower == 0
    else:
        d = b.perturbation
        assert d.shape == (M.shape[1], M.shape[0])
        assert_allclose(np.linalg.norm(d, 2), 1 / b.lower, rtol=1e-9)
        smin = np.linalg.svd(np.eye(M.shape[0]) - M @ d, compute_uv=False)[-1]
        assert smin <= 1e-8 * (1 + smax * np.linalg.norm(d, 2))
        # block-diagonal with the structure: zero outside the blocks
        mask = np.zeros(d.shape, bool)
        s = b.structure
        for rs, cs in zip(s.row_slices, s.col_slices, strict=True):
            mask[rs, cs] = True
        assert np.all(d[~mask] == 0)


def test_repeated_versus_independent_real_scalars():
    M = np.array([[0, 2], [-0.5, 0]])
    rep = sb.mussv(M, [sb.RealRepeated(2)])
    ind = sb.mussv(M, [sb.RealRepeated(1), sb.RealRepeated(1)])
    assert rep.lower == 0 and rep.upper == 0 and rep.perturbation is None
    assert_allclose([ind.lower, ind.upper], [1.0, 1.0], rtol=1e-6)
    assert_certified(M, rep)
    assert_certified(M, ind)
    # rho(M) = 1 is NOT a lower bound for real structures (errata, Eq. 3.20)
    assert_allclose(max(abs(np.linalg.eigvals(M))), 1.0)


def test_closed_forms_single_blocks():
    rng = np.random.default_rng(1)
    M = crandn(rng, 4, 4)
    full = sb.mussv(M, [sb.ComplexFull(4, 4)])
    rep = sb.mussv(M, [sb.ComplexRepeated(4)])
    assert_allclose([full.lower, full.upper], np.linalg.norm(M, 2), rtol=1e-9)
    rho = max(abs(np.linalg.eigvals(M)))
    assert_allclose([rep.lower, rep.upper], rho, rtol=1e-8)
    for b in (full, rep):
        assert_certified(M, b)


def test_real_repeated_is_largest_real_eigenvalue():
    rng = np.random.default_rng(2)
    V = rng.standard_normal((4, 4))
    M = V @ np.diag([3.0, -1.5, 0.5, 0.2]) @ np.linalg.inv(V) + 0j
    M = M @ np.diag([1, 1, 1, 1])
    b = sb.mussv(M, [sb.RealRepeated(4)])
    assert_allclose([b.lower, b.upper], 3.0, rtol=1e-8)
    # complex M: eigenvalues 2j-shifted are not real -> mu from the real one only
    lam = np.array([2.0, 1 + 3j, -4j, 0.5 + 0.1j])
    W = crandn(rng, 4, 4)
    M = W @ np.diag(lam) @ np.linalg.inv(W)
    b = sb.mussv(M, [sb.RealRepeated(4)])
    assert_allclose([b.lower, b.upper], 2.0, rtol=1e-7)
    assert_certified(M, b)


def test_matlab_block_structure_is_accepted():
    s = as_structure([[-3, 0], [2, 0], [1, 1], [4, 2]])
    assert s.blocks == (sb.RealRepeated(3), sb.ComplexRepeated(2), sb.ComplexFull(1, 1),
                        sb.ComplexFull(4, 2))
    assert_allclose(s.to_matlab(), [[-3, 0], [2, 0], [1, 1], [4, 2]])
    assert s.m_shape == (3 + 2 + 1 + 2, 3 + 2 + 1 + 4)
    with pytest.raises(ConfigError):
        sb.mussv(np.eye(3), [[-2, 0]])
    with pytest.raises(ConfigError):
        as_structure([[0, 1]])


def test_nonsquare_full_blocks():
    rng = np.random.default_rng(3)
    blocks = [sb.RealRepeated(2), sb.ComplexFull(3, 1), sb.ComplexFull(1, 2)]
    s = as_structure(blocks)
    M = crandn(rng, *s.m_shape)                       # (2+1+2) x (2+3+1)
    b = sb.mussv(M, blocks)
    assert M.shape == (5, 6)
    assert_certified(M, b)
    assert b.upper <= 1.05 * b.lower
    # a single non-square full block: sigma_max
    N = crandn(rng, 2, 3)
    bf = sb.mussv(N, [sb.ComplexFull(3, 2)])
    assert_allclose([bf.lower, bf.upper], np.linalg.norm(N, 2), rtol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_rank_one_mixed_matches_closed_form(seed):
    """Young (1994) / Chen, Fan & Nett (1994): exact mu of a b^*; the D-G bound is exact."""
    rng = np.random.default_rng(seed)
    blocks = [sb.RealRepeated(1), sb.RealRepeated(2), sb.ComplexRepeated(1),
              sb.ComplexFull(2, 1), sb.RealRepeated(1)]
    s = as_structure(blocks)
    m, n = s.m_shape
    a, bb = crandn(rng, m), crandn(rng, n)
    M = np.outer(a, bb.conj())
    exact = rank_one_mu(a, bb, s)
    b = sb.mussv(M, blocks)
    assert_certified(M, b)
    assert b.lower >= 0.98 * exact
    assert b.lower <= exact * (1 + 1e-8) <= b.upper * (1 + 1e-8)
    assert b.upper <= 1.01 * exact


def test_rank_one_closed_form_by_brute_force():
    """Two real scalars: a*b^* -> delta1 z1 + delta2 z2 must be real; check on a grid."""
    z = np.array([1.0 + 2.0j, -0.5 + 1.0j])
    s = as_structure([sb.RealRepeated(1), sb.RealRepeated(1)])
    d1 = np.linspace(-1, 1, 4001)
    d2 = -d1 * z[0].imag / z[1].imag                 # makes the sum real
    ok = np.abs(d2) <= 1
    brute = np.max(np.abs(d1[ok] * z[0].real + d2[ok] * z[1].real))
    assert_allclose(rank_one_mu(z, np.ones(2), s), brute, rtol=1e-3)


def test_scaling_homogeneity_and_zero():
    rng = np.random.default_rng(4)
    blocks = [sb.RealRepeated(2), sb.ComplexFull(2, 2)]
    M = crandn(rng, 4, 4)
    b1 = sb.mussv(M, blocks)
    b2 = sb.mussv(-3.0 * M, blocks)
    assert_allclose(b2.lower, 3 * b1.lower, rtol=1e-6)
    assert_allclose(b2.upper, 3 * b1.upper, rtol=2e-3)
    z = sb.mussv(np.zeros((4, 4)), blocks)
    assert z.upper == 0 and z.lower == 0


def test_upper_bound_not_above_slycot_ab13md():
    slycot = pytest.importorskip("slycot")
    rng = np.random.default_rng(5)
    M = crandn(rng, 6, 6)
    blocks = [[-1, 0]] * 3 + [[1, 0]] + [[2, 2]]
    b = sb.mussv(M, blocks, rtol=1e-6)
    ref = slycot.ab13md(M, np.array([1, 1, 1, 1, 2]), np.array([1, 1, 1, 2, 2]))[0]
    assert b.upper <= ref * (1 + 1e-4)
    assert b.lower >= 0.9 * ref      # the gap on this matrix is small


def test_repeated_blocks_not_above_ab13md_split_and_full_not_above_diagonal():
    """Diagonal D, G on a repeated block are AB13MD's scalings of the split structure, so our
    bound may not exceed slycot's; full Hermitian blocks may not exceed the diagonal ones."""
    slycot = pytest.importorskip("slycot")
    from smartbeam.robust.mu import solve

    rng = np.random.default_rng(11)
    blocks = [sb.RealRepeated(3), sb.RealRepeated(2), sb.ComplexFull(2, 2)]
    M = crandn(rng, 7, 7) @ np.diag([3.0, 0.2, 1.0, 5.0, 0.1, 1.0, 2.0])
    ref = slycot.ab13md(M, np.array([1] * 5 + [2]), np.array([1] * 5 + [2]))[0]
    diag = solve(M, blocks, lower=False, full=False, rtol=1e-6)
    full = sb.mussv(M, blocks, rtol=1e-6)
    for b in (diag, full):
        assert_certified(M, b)
    assert diag.upper <= ref * (1 + 1e-4)
    assert full.upper <= diag.upper * (1 + 1e-6)
    assert full.lower <= full.upper


blocks_strategy = st.lists(st.sampled_from([sb.RealRepeated(1), sb.RealRepeated(2),
                                            sb.ComplexRepeated(2), sb.ComplexFull(2, 2),
                                            sb.ComplexFull(1, 1)]), min_size=1, max_size=3)


@settings(max_examples=6, deadline=None)
@given(blocks=blocks_strategy, seed=st.integers(0, 10**6),
       alpha=st.floats(-5, 5).filter(lambda a: abs(a) > 0.1))
def test_properties_bounds_homogeneity(blocks, seed, alpha):
    rng = np.random.default_rng(seed)
    s = as_structure(blocks)
    M = crandn(rng, *s.m_shape)
    b = sb.mussv(M, blocks)
    assert_certified(M, b)
    ba = sb.mussv(alpha * M, blocks)
    assert_certified(alpha * M, ba)
    # mu(alpha M) = |alpha| mu(M): the two bracket intervals must overlap after scaling
    assert ba.lower <= abs(alpha) * b.upper * (1 + 1e-6)
    assert abs(alpha) * b.lower <= ba.upper * (1 + 1e-6)


@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 10**6))
def test_properties_invariance_under_structure_symmetries(seed):
    """mu(U M U^*) for unitary U commuting with Delta's complex blocks and D M D^-1 for D
    commuting with Delta leave mu unchanged: the bracket intervals overlap."""
    rng = np.random.default_rng(seed)
    blocks = [sb.RealRepeated(2), sb.ComplexRepeated(2), sb.ComplexFull(2, 2)]
    M = crandn(rng, 6, 6)
    b = sb.mussv(M, blocks)
    # D: full invertible on the repeated blocks, scalar on the full block
    D = np.zeros((6, 6), complex)
    D[:2, :2] = crandn(rng, 2, 2) + 2 * np.eye(2)
    D[2:4, 2:4] = crandn(rng, 2, 2) + 2 * np.eye(2)
    D[4:, 4:] = 3.0 * np.eye(2)
    Md = D @ M @ np.linalg.inv(D)
    # unitary: phase on the complex scalar block (left), U M V on the full block
    U = np.eye(6, dtype=complex)
    U[2:4, 2:4] *= np.exp(0.7j)
    Q, _ = np.linalg.qr(crandn(rng, 2, 2))
    U[4:, 4:] = Q
    Mu = U @ M
    for N in (Md, Mu):
        bn = sb.mussv(N, blocks)
        assert_certified(N, bn)
        assert bn.lower <= b.upper * (1 + 1e-6) and b.lower <= bn.upper * (1 + 1e-6)


@pytest.mark.parametrize("call", [
    lambda M: sb.RealRepeated(None),
    lambda M: sb.RealRepeated(float("nan")),
    lambda M: sb.ComplexRepeated(float("inf")),
    lambda M: sb.mussv(M, [[np.nan, 0], [1, 0]]),
    lambda M: sb.mussv(M, None),
    lambda M: sb.mussv(M, "abc"),
    lambda M: sb.mussv(M, np.zeros((0, 2))),
    lambda M: sb.mussv(M, [[-2, 0], [1, 0]], seed=-1),
    lambda M: sb.mussv(M, [[-2, 0], [1, 0]], rtol=-1.0),
    lambda M: sb.mussv(M, [[-2, 0], [1, 0]], max_time=float("nan")),
    lambda M: sb.mussv(M, [[-2, 0], [1, 0]], warm_start="hello"),
    lambda M: sb.mussv(M, [[-2, 0], [1, 0]], warm_start=sb.mussv(M, [[2, 0], [1, 0]])),
])
def test_bad_inputs_name_the_field(call):
    """Found by a review: these gave numpy/builtin tracebacks, or (warm starts of another
    structure, a string) silently looser bounds."""
    M = crandn(np.random.default_rng(0), 3, 3)
    with pytest.raises(ConfigError):
        call(M)
