"""The D-G upper-bound optimizer: its closed-form Newton system against the general assembly,
its Dinkelbach iteration against long solves, and warm-started sweeps on the paper's
structure against cold solves and slycot's AB13MD."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import smartbeam as sb
from smartbeam.robust._mu_barrier import Barrier
from smartbeam.robust._mu_scalings import lam_max, lam_max_diag, normalize, param_for
from smartbeam.robust._mu_upper import UpperState, _cornered, gevp, initial_state, to_full
from smartbeam.robust._square import square_form
from smartbeam.robust.mu import solve
from smartbeam.systems.blocks import as_structure

KINDS = st.lists(st.tuples(st.sampled_from("rcf"), st.integers(1, 3)), min_size=1,
                 max_size=4)


def crandn(rng, *shape):
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


@settings(max_examples=25, deadline=None)
@given(kinds=KINDS, seed=st.integers(0, 10**6))
def test_diagonal_newton_system_equals_the_basis_matrix_reference(kinds, seed):
    """newton_diag (closed-form elementwise Hessian) == the Newton step of the KKT system
    assembled basis matrix by basis matrix (_reference_kkt)."""
    rng = np.random.default_rng(seed)
    par = param_for(tuple(k for k, _ in kinds), tuple(n for _, n in kinds), False)
    M = crandn(rng, par.N, par.N)
    M /= np.linalg.norm(M, 2)
    x = np.abs(rng.standard_normal(par.size)) + 0.5
    x[par.pD:] = 0.3 * rng.standard_normal(par.pG)
    x = normalize(par, x)
    Dk = np.diag(rng.uniform(0.5, 2.0, par.N)).astype(complex)
    bar = Barrier(par, M, Dk, rng.uniform(0.3, 2.0), 1e8 * par.N, par.a)
    z = np.concatenate([x, [5.0]])
    val, fac = bar.value(z, 3.0)
    assert np.isfinite(val)
    d1, dec1 = bar.newton_diag(z, 3.0, fac)
    K, grad = _reference_kkt(bar, z, 3.0, fac)
    d2 = np.linalg.solve(K, np.concatenate([-grad, [0.0]]))[:-1]
    assert_allclose(d1, d2, rtol=1e-9, atol=1e-9 * np.abs(d2).max())
    assert_allclose(dec1, -grad @ d2, rtol=1e-7)     # -grad . dz: a sum with cancellation


@settings(max_examples=25, deadline=None)
@given(kinds=KINDS, seed=st.integers(0, 10**6))
def test_diagonal_lambda_max_equals_the_general_one(kinds, seed):
    """lam_max_diag (D^-1/2 scaling, no factorization) == lam_max (Cholesky of D) to
    round-off relative to the scaled matrix's size, and inf when D is not positive."""
    rng = np.random.default_rng(seed)
    par = param_for(tuple(k for k, _ in kinds), tuple(n for _, n in kinds), False)
    M = crandn(rng, par.N, par.N)
    x = np.abs(rng.standard_normal(par.size)) + 0.1
    x[par.pD:] = rng.standard_normal(par.pG)
    d, g = par.diag(x)
    lam = lam_max(M, *par.mats(x))
    scale = np.linalg.norm(M, 2) ** 2 * d.max() / d.min() + np.abs(g).max(initial=0) / d.min()
    assert abs(par.lam(M, x) - lam) <= 1e-12 * scale
    assert lam_max_diag(M, -d, g) == np.inf


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("full", [False, True])
def test_gevp_reaches_the_optimum_of_a_long_solve(seed, full):
    """Default tolerance (1e-4 on beta^2) against 20x the Newton budget at tol 1e-9; the
    value never exceeds the start."""
    rng = np.random.default_rng(seed)
    s = as_structure([sb.RealRepeated(2), sb.RealRepeated(1), sb.ComplexRepeated(2),
                      sb.ComplexFull(2, 2)])
    sq = square_form(s)
    M = crandn(rng, sq.N, sq.N)
    M /= np.linalg.norm(M, 2)
    st0 = initial_state(sq, M)
    if full:
        st0 = to_full(sq, st0)
    par = param_for(sq.kinds, sq.sizes, full)
    Ms, x0 = st0.scaled(M), st0.x
    start = lam_max(Ms, *par.mats(normalize(par, x0)))
    lam, _, used = gevp(par, Ms, x0)
    ref, _, _ = gevp(par, Ms, x0, tol=1e-9, max_newton=6000, outer=400)
    assert lam <= start
    assert ref <= lam <= ref * (1 + 2e-4)
    assert 0 < used <= 300


def test_corner_detection():
    s = as_structure([sb.RealRepeated(2), sb.ComplexFull(1, 1)])
    sq = square_form(s)
    par = param_for(sq.kinds, sq.sizes, False)
    x = normalize(par, np.array([1.0, 1.0, 1.0, 0.1, 0.1]))
    assert not _cornered(par, UpperState(False, x))
    x[0] = 1e-9
    assert _cornered(par, UpperState(False, normalize(par, x)))
    assert not _cornered(par, UpperState(True, x))


@pytest.fixture(scope="module")
def paper_rp_matrices():
    """30 robust-performance matrices of the 4-element paper beam (H2 loop, 10/30/10 %)."""
    from smartbeam.beam.paper import paper_weight
    from smartbeam.robust.performance import _sensitivity_plant, _weight, _weighted
    from smartbeam.systems._ss import as_arrays
    from smartbeam.systems.freqresp import freqresp

    model = sb.assemble(sb.paper_beam(n_elements=4))
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3,
                                                            stiffness=0.1))
    K = as_arrays(sb.h2syn(sb.plant(model)).K)
    N0 = sb.lft(_sensitivity_plant(up), (K.A, K.B, K.C, K.D), nu=up.nu, ny=up.ny)
    sysw = _weighted(as_arrays(N0), up.n_delta, up.ny, _weight(paper_weight())[1])
    G = freqresp(sysw, np.logspace(1, 4, 30))
    return [G[:, :, k] for k in range(30)], [*up.blocks, sb.ComplexFull(up.ny, up.ny)]


def test_warm_started_sweep_matches_cold_solves(paper_rp_matrices):
    """A warm start from the previous frequency may not leave the bound above a cold
    (balanced) diagonal solve: the degenerate-corner plateau once left it 0.4 % above."""
    mats, blocks = paper_rp_matrices
    prev, worst = None, 0.0
    for M in mats:
        prev = sb.mussv(M, blocks, warm_start=prev, lower=False)
        cold = solve(M, blocks, lower=False, full=False)
        assert prev.residual <= 1e-9 * prev.sigma_max**2
        worst = max(worst, prev.upper / cold.upper)
    assert worst <= 1 + 2e-4


def test_paper_structure_not_above_ab13md(paper_rp_matrices):
    """Diagonal scalings are AB13MD's set on the split structure; full Hermitian scalings of
    the repeated real blocks are 1-3 % tighter on these matrices."""
    slycot = pytest.importorskip("slycot")
    mats, blocks = paper_rp_matrices
    nb, it = np.array([1] * 24 + [4]), np.array([1] * 24 + [2])
    for k in (0, 9, 20):
        ref = slycot.ab13md(mats[k], nb, it)[0]
        diag = solve(mats[k], blocks, lower=False, full=False)
        assert diag.upper <= ref * (1 + 1e-4)
    full = sb.mussv(mats[9], blocks, lower=False)
    assert full.upper <= 0.99 * slycot.ab13md(mats[9], nb, it)[0]


@pytest.mark.parametrize("n, blocks, nblock, itype", [
    (3, [[1, 1]] * 3, [1, 1, 1], [2, 2, 2]),
    (3, [[-1, 0], [-1, 0], [1, 0]], [1, 1, 1], [1, 1, 2]),
    (4, [[-1, 0], [-1, 0], [2, 2]], [1, 1, 2], [1, 1, 2]),
])
def test_small_matrices_reach_ab13md(n, blocks, nblock, itype):
    """A level whose barrier point still had s > 0 used to end at the first centering (its gap
    below 10 |s|) and the iteration stalled up to 0.64 % above AB13MD (found by a review:
    three complex scalars, seed 14: 4.54504 vs 4.53183). Now: at most the optimizer's
    tolerance above AB13MD, unless already within rtol of the lower bound."""
    slycot = pytest.importorskip("slycot")
    for seed in range(12):
        rng = np.random.default_rng(seed + 7 * n)
        M = crandn(rng, n, n)
        b = sb.mussv(M, blocks)
        ref = slycot.ab13md(M, np.array(nblock), np.array(itype))[0]
        assert b.upper <= ref * (1 + 2e-4) or b.upper <= b.lower * (1 + 1e-3) * (1 + 1e-9)
    M = crandn(np.random.default_rng(14), 3, 3)
    if n == 3 and blocks == [[1, 1]] * 3:
        b = sb.mussv(M, blocks, rtol=1e-8)
        assert b.upper <= slycot.ab13md(M, np.array(nblock), np.array(itype))[0] * (1 + 1e-6)


def _barrier_at_identity(par, M, b=2.0, R2=1e8, g=None):
    """A Barrier with D = I (normalized), G = ``g`` (zeros) and D_k = D, at s = 5."""
    x = np.zeros(par.size)
    x[:par.pD] = np.linalg.lstsq(par.CD.real, np.eye(par.N)[par.rD, par.cD], rcond=None)[0]
    x = normalize(par, x)
    if g is not None:
        x[par.pD:] = g
    Dk = par.mats(x)[0]
    a = np.real(par.CD.T @ np.linalg.inv(Dk)[par.cD, par.rD])
    return Barrier(par, M, Dk, b, R2, a), np.concatenate([x, [5.0]]), a


def _reference_kkt(bar, z, tau, fac):
    """(KKT matrix, gradient) of the barrier phi = tau s - log det S - log det (D - shift)
    - log(R^2 - |g|^2), assembled from the basis matrices dS/dz_i and dD/dz_i one pair at
    a time: Re tr(W dS_i W dS_j) + Re tr(D^-1 dD_i D^-1 dD_j) (any parametrization)."""
    par, M, N = bar.par, bar.M, bar.par.N
    p, pD, x = par.size, par.pD, z[:-1]
    h = 1e-8 / N
    L = np.tril(fac[0])                 # potrf leaves the upper triangle uncleaned
    W = np.linalg.inv(L @ L.conj().T)
    Di = np.linalg.inv(par.mats(x)[0] - h * float(par.a @ x[:pD]) * np.eye(N))
    WF, DE = [], []
    for k in range(p):
        e = np.zeros(p)
        e[k] = 1.0
        D, G = par.mats(e)
        GM = G @ M
        WF.append(W @ (bar.b * D - M.conj().T @ D @ M - 1j * (GM - GM.conj().T)))
        DE.append(Di @ (D - h * (par.a[k] if k < pD else 0.0) * np.eye(N)))
    WF.append(W @ bar.Dk)                      # d/ds
    DE.append(np.zeros((N, N)))
    H = np.array([[np.real(np.trace(WF[i] @ WF[j]) + np.trace(DE[i] @ DE[j]))
                   for j in range(p + 1)] for i in range(p + 1)])
    grad = -np.real([np.trace(WF[i]) + np.trace(DE[i]) for i in range(p + 1)])
    grad[p] += tau
    xg = x[pD:]
    den = bar.R2 - xg @ xg
    grad[pD:p] += 2.0 * xg / den
    H[pD:p, pD:p] += (2.0 / den) * np.eye(p - pD) + (4.0 / den**2) * np.outer(xg, xg)
    K = np.zeros((p + 2, p + 2))
    K[:p + 1, :p + 1] = H
    K[:pD, p + 1] = K[p + 1, :pD] = bar.a
    return K, grad


def test_full_scaling_newton_system_matches_the_basis_matrix_reference():
    """The full-parametrization KKT system (gathers of W, X, Y; G blocks as slices of the D
    gathers; Re(P o H) + Re(Q o H[sigma])) equals _reference_kkt, on layouts with full
    blocks of sizes 1 and 2 among real and complex repeated blocks in any order."""
    rng = np.random.default_rng(0)
    for kinds, sizes in ((("r", "r", "f"), (3, 2, 2)), (("f", "r", "c", "r"), (2, 3, 2, 1)),
                         (("c", "f", "f", "r"), (3, 1, 2, 2)), (("r", "r"), (1, 4)),
                         (("f", "r", "f", "f"), (2, 2, 1, 3))):
        par = param_for(kinds, sizes, True)
        N = par.N
        M = (rng.standard_normal((N, N)) + 1j * rng.standard_normal((N, N))) / N
        bar, z, _ = _barrier_at_identity(par, M, g=0.01 * rng.standard_normal(par.pG))
        _, fac = bar.value(z, 10.0)
        K, grad = (np.array(v) for v in bar.kkt_entries(z, 10.0, fac))
        K_ref, grad_ref = _reference_kkt(bar, z, 10.0, fac)
        assert_allclose(K, K_ref, rtol=1e-9, atol=1e-9 * np.abs(K_ref).max())
        assert_allclose(grad, grad_ref, rtol=1e-9, atol=1e-9 * np.abs(grad_ref).max())


def test_dense_newton_system_matches_the_reference_and_the_gathers():
    """The stacked-basis Newton system of small problems (_mu_dense: Gram matrices of
    L^-1 S_i L^-*) equals _reference_kkt and the entry gathers, and its S and shifted D
    (one product each) give the same barrier value."""
    from smartbeam.robust import _mu_barrier as mb

    rng = np.random.default_rng(1)
    for kinds, sizes in ((("r", "r", "f"), (3, 2, 2)), (("f", "r", "c", "r"), (2, 3, 2, 1)),
                         (("c", "f", "f", "r"), (3, 1, 2, 2)), (("r", "r"), (1, 4)),
                         (("r", "c", "r", "f"), (4, 3, 3, 2))):
        par = param_for(kinds, sizes, True)
        assert mb.use_dense(par)
        N = par.N
        M = (rng.standard_normal((N, N)) + 1j * rng.standard_normal((N, N))) / N
        bar, z, _ = _barrier_at_identity(par, M, g=0.01 * rng.standard_normal(par.pG))
        v_dense, fac = bar.value(z, 10.0)
        K, grad = bar.kkt_dense(z, 10.0, fac)
        K_ref, grad_ref = _reference_kkt(bar, z, 10.0, fac)
        K_ent, grad_ent = (np.array(v) for v in bar.kkt_entries(z, 10.0, fac))
        for K2, g2 in ((K_ref, grad_ref), (K_ent, grad_ent)):
            assert_allclose(K, K2, rtol=1e-9, atol=1e-9 * np.abs(K2).max())
            assert_allclose(grad, g2, rtol=1e-9, atol=1e-9 * np.abs(g2).max())
        D, G = par.mats(z[:-1])
        GM = G @ M
        S = z[-1] * bar.Dk + bar.b * D - M.conj().T @ D @ M - 1j * (GM - GM.conj().T)
        Dsh = D - 1e-8 / N * float(par.a @ z[:par.pD]) * np.eye(N)
        v = (10.0 * z[-1] - np.linalg.slogdet(S)[1] - np.linalg.slogdet(Dsh)[1]
             - np.log(bar.R2 - z[par.pD:-1] @ z[par.pD:-1]))
        assert_allclose(v_dense, v, rtol=1e-12)
    big = param_for(("r", "r", "r", "f"), (8, 8, 8, 4), True)     # the paper's 28 x 28
    assert not mb.use_dense(big)


def test_large_newton_step_by_cholesky_equals_the_lu_of_the_kkt_system():
    """The full parametrization's Newton step eliminates tr D = N by a Cholesky
    factorization of the Hessian block (reused buffers): the same step as the LU of the
    KKT system."""
    from smartbeam.robust._mu_barrier import _solve_kkt
    from smartbeam.robust._mu_scalings import Work, param_for

    rng = np.random.default_rng(3)
    par = param_for(("r", "c", "f"), (5, 4, 3), True)
    N = par.N
    M = crandn(rng, N, N) / N
    bar, z, a = _barrier_at_identity(par, M)
    _, fac = bar.value(z, 10.0)
    K, grad = bar.kkt_entries(z, 10.0, fac)
    np.linalg.cholesky(K[:-1, :-1])       # the Hessian block is positive definite: no fallback
    d_lu, dec_lu = _solve_kkt(K.copy(), grad)
    d_ch, dec_ch = _solve_kkt(K, grad, Work())
    assert abs(a @ d_ch[:par.pD]) < 1e-10 * np.abs(d_ch).max()     # tr D stays fixed
    assert_allclose(d_ch, d_lu, rtol=1e-8, atol=1e-10 * np.abs(d_lu).max())
    assert_allclose(dec_ch, dec_lu, rtol=1e-8)


def _random_barrier(kinds, seed, full):
    """(rng, Barrier, z) at D = I on a random normalized M of the structure ``kinds``."""
    rng = np.random.default_rng(seed)
    par = param_for(tuple(k for k, _ in kinds), tuple(n for _, n in kinds), full)
    M = crandn(rng, par.N, par.N)
    M /= np.linalg.norm(M, 2)
    bar, z, _ = _barrier_at_identity(par, M, rng.uniform(0.3, 2.0), 1e8 * par.N,
                                     0.3 * rng.standard_normal(par.pG))
    return rng, bar, z


@settings(max_examples=25, deadline=None)
@given(kinds=KINDS, seed=st.integers(0, 10**6), full=st.booleans())
def test_the_damped_newton_step_passes_the_line_search(kinds, seed, full):
    """phi is self-concordant: the step 1/(1 + lambda) along the Newton direction is
    feasible and passes the Armijo test with 0.25, which bounds the line search's trials."""
    rng, bar, z = _random_barrier(kinds, seed, full)
    tau = float(rng.uniform(0.1, 100.0))
    val, fac = bar.value(z, tau)
    assert np.isfinite(val)
    dz, dec = bar.newton(z, tau, fac)
    assert dec > 0
    t = 1.0 / (1.0 + np.sqrt(dec))
    v2, _ = bar.value(z + t * dz, tau)
    assert v2 <= val - 0.25 * t * dec + 1e-9 * abs(val)


@settings(max_examples=20, deadline=None)
@given(kinds=KINDS, seed=st.integers(0, 10**6), full=st.booleans())
def test_a_new_barrier_weight_reuses_the_log_dets_bit_for_bit(kinds, seed, full):
    """Barrier.retau (the value at another tau from the point's stored log-det terms) is
    the value a fresh evaluation gives, to the last bit, with the same factors."""
    rng, bar, z = _random_barrier(kinds, seed, full)
    val, fac = bar.value(z, 2.0)
    assert np.isfinite(val)
    for tau in (40.0, 800.0):
        fresh, fac2 = bar.value(z, tau)
        again, fac3 = bar.retau(z, tau, fac)
        assert again == fresh and fac3 is fac
        assert np.array_equal(fac2[0], fac[0])


def test_the_hermitian_inverse_from_potri_is_the_old_fill_bit_for_bit():
    """_inverse (potri's lower triangle, its conjugate transpose above, the diagonal's real
    part) equals the tril + conj-transpose fill it replaced, and is S^-1."""
    from scipy.linalg import lapack

    from smartbeam.robust._mu_barrier import _inverse

    rng = np.random.default_rng(3)
    for n in (1, 5, 24, 28):
        X = crandn(rng, n, n)
        S = X @ X.conj().T + n * np.eye(n)
        L, info = lapack.zpotrf(S, lower=1, clean=0)
        assert info == 0
        Li = np.tril(lapack.zpotri(L, lower=1)[0])
        old = Li + Li.conj().T
        old.flat[::n + 1] *= 0.5
        W = _inverse(L)
        assert np.array_equal(W, old)
        assert_allclose(W @ S, np.eye(n), atol=1e-12)


def test_generalized_eigenvalues_are_scipys_and_fail_like_it():
    """eigvalsh_general == scipy.linalg.eigh(a, b, eigvals_only=True) (the same LAPACK
    driver) for complex and real pencils; non-finite input is a ValueError and a b that is
    not positive definite a LinAlgError, as in scipy."""
    import scipy.linalg as sla

    from smartbeam.robust._lapack import eigvalsh_general

    rng = np.random.default_rng(4)
    for n, cplx in ((1, True), (6, True), (28, True), (9, False)):
        X = crandn(rng, n, n) if cplx else rng.standard_normal((n, n))
        Y = crandn(rng, n, n) if cplx else rng.standard_normal((n, n))
        a, b = X + X.conj().T, Y @ Y.conj().T + np.eye(n)
        assert np.array_equal(eigvalsh_general(a, b), sla.eigh(a, b, eigvals_only=True))
    a[0, 0] = np.nan
    with pytest.raises(ValueError):
        eigvalsh_general(a, b)
    with pytest.raises(np.linalg.LinAlgError):
        eigvalsh_general(np.eye(3), -np.eye(3))


def test_gevp_uses_a_given_start_value_only_for_an_unchanged_start():
    """gevp's lam0 (lambda_max at x0, known to the caller) replaces the recomputation when
    normalizing leaves x0 as it is: the same optimization, bit for bit; a wrong lam0 for a
    start that normalizing changes is ignored."""
    rng = np.random.default_rng(5)
    par = param_for(("r", "c", "f"), (2, 1, 2), False)
    M = crandn(rng, par.N, par.N)
    M /= np.linalg.norm(M, 2)
    x0 = normalize(par, np.abs(rng.standard_normal(par.size)) + 0.5)
    lam0 = par.lam(M, x0)
    ref = gevp(par, M, x0, max_newton=60)
    got = gevp(par, M, x0, max_newton=60, lam0=lam0)
    assert got[0] == ref[0] and np.array_equal(got[1], ref[1]) and got[2] == ref[2]
    scaled = 3.0 * x0          # normalizing changes it: lam0 = -1 must not be used
    bad = gevp(par, M, scaled, max_newton=60, lam0=-1.0)
    assert bad[0] > 0 and bad[0] == gevp(par, M, scaled, max_newton=60)[0]


@settings(max_examples=25, deadline=None)
@given(kinds=KINDS, seed=st.integers(0, 10**6))
def test_diagonal_scalings_enter_the_full_parametrization_exactly(kinds, seed):
    """to_full maps diagonal scalings to the full parameters through the cached
    pseudo-inverse of the entry map (C^* over its orthogonal columns' squared norms): the
    same D and G, bit for bit on repeated blocks (each parameter's entries have weights 1 or
    1/2, exact in binary), to round-off on full blocks (d I_k: an average of k copies), and
    the pseudo-inverse equal to numpy's to round-off."""
    from smartbeam.robust._mu_upper import _pinvs

    rng = np.random.default_rng(seed)
    ks = tuple(k for k, _ in kinds)
    sq = square_form(as_structure([{"r": sb.RealRepeated, "c": sb.ComplexRepeated}[k](n)
                                   if k != "f" else sb.ComplexFull(n, n) for k, n in kinds]))
    pd, pf = param_for(sq.kinds, sq.sizes, False), param_for(sq.kinds, sq.sizes, True)
    x = np.abs(rng.standard_normal(pd.size)) + 0.5
    x[pd.pD:] = rng.standard_normal(pd.pG)
    full = to_full(sq, UpperState(False, x))
    D0, G0 = pd.mats(x)
    D1, G1 = pf.mats(full.x)
    if "f" in ks:
        assert_allclose(D1, D0, rtol=4 * np.finfo(float).eps, atol=0)
        assert_allclose(G1, G0, rtol=4 * np.finfo(float).eps, atol=0)
    else:
        assert np.array_equal(D0, D1) and np.array_equal(G0, G1)
    for C, P in zip((pf.CD, pf.CG), _pinvs(sq.kinds, sq.sizes), strict=True):
        if C.size:
            assert_allclose(P, np.linalg.pinv(C), atol=1e-14)
