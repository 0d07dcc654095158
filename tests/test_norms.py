"""H-infinity and H2 norms against closed forms, SLICOT's published example and slycot."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.stats import ortho_group

import smartbeam as sb
from smartbeam.errors import AssumptionError, ConfigError, ConvergenceError


def second_order(wn, zeta, gain=None):
    """Well-scaled realization of gain * wn^2 / (s^2 + 2 zeta wn s + wn^2) (gain 1 default)."""
    A = np.array([[0.0, wn], [-wn, -2 * zeta * wn]])
    B = np.array([[0.0], [wn * (1.0 if gain is None else gain)]])
    return A, B, np.array([[1.0, 0.0]]), np.zeros((1, 1))


def block_diagonal(systems, rng):
    """Block-diagonal MIMO system hidden by random orthogonal state/input/output rotations."""
    n = sum(s[0].shape[0] for s in systems)
    k = len(systems)
    A, B, C = np.zeros((n, n)), np.zeros((n, k)), np.zeros((k, n))
    i = 0
    for j, (a, b, c, _) in enumerate(systems):
        m = a.shape[0]
        A[i:i + m, i:i + m], B[i:i + m, j], C[j, i:i + m] = a, b[:, 0], c[0]
        i += m
    Q, U, V = (ortho_group.rvs(d, random_state=rng) for d in (n, k, k))
    return Q.T @ A @ Q, Q.T @ B @ V, U @ C @ Q, np.zeros((k, k))


def grid_peak(sys, w):
    G = sb.freqresp(sys, w)
    return np.linalg.svd(np.moveaxis(G, -1, 0), compute_uv=False)[:, 0].max()


def slycot_norm(A, B, C, D):
    from slycot import ab13dd

    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    return ab13dd("C", "I", "N", "D", n, m, p, A, np.eye(n), B, C, D, 1e-10)


# --- closed forms --------------------------------------------------------------------------

def test_hinfnorm_of_textbook_second_order_is_2_over_sqrt3_at_sqrt50():
    # |G| peaks at wn sqrt(1 - 2 zeta^2) with value 1 / (2 zeta sqrt(1 - zeta^2)), zeta = 1/2
    n, w = sb.hinfnorm(ct.ss(ct.tf([100], [1, 10, 100])))
    assert_allclose(n, 2 / np.sqrt(3), rtol=1e-6)
    assert_allclose(w, np.sqrt(50), rtol=1e-6)


def test_h2norm_of_textbook_second_order_is_sqrt5():
    # H2^2 = wn / (4 zeta) for wn^2 / (s^2 + 2 zeta wn s + wn^2): 10 / 2 = 5
    assert_allclose(sb.h2norm(ct.ss(ct.tf([100], [1, 10, 100]))), np.sqrt(5), rtol=1e-12)


@pytest.mark.parametrize("wn,zeta", [(1.0, 1e-2), (7.0, 1e-4), (1e3, 1e-6), (0.05, 1e-6)])
def test_h2norm_closed_form_second_order(wn, zeta):
    assert_allclose(sb.h2norm(second_order(wn, zeta)), np.sqrt(wn / (4 * zeta)), rtol=1e-9)


def test_slicot_ab13dd_documentation_example():
    # SLICOT AB13DD example: three lightly damped modes; published 0.5000000001D+06 at
    # 0.1414213562D+01 rad/s (examples/AB13DD.res of SLICOT-Reference).
    A = np.zeros((6, 6))
    for i, (k, c) in enumerate([(0.5, 2e-4), (1.0, 2e-5), (2.0, 2e-6)]):
        A[2 * i, 2 * i + 1], A[2 * i + 1, 2 * i], A[2 * i + 1, 2 * i + 1] = 1.0, -k, -c
    B = np.zeros((6, 1))
    B[[0, 2, 4], 0] = 1.0
    n, w = sb.hinfnorm((A, B, B.T, np.zeros((1, 1))))
    assert_allclose(n, 0.5000000001e6, rtol=1e-6)
    assert_allclose(w, 1.414213562, rtol=1e-9)


@pytest.mark.parametrize("zeta", [1e-2, 1e-4, 1e-6])
@pytest.mark.parametrize("wn", [3e-2, 1.0, 2e4])
def test_lightly_damped_single_mode_peak_is_found(wn, zeta):
    peak = 1 / (2 * zeta * np.sqrt(1 - zeta**2))
    n, w = sb.hinfnorm(second_order(wn, zeta), rtol=1e-7)
    assert_allclose(n, peak, rtol=1e-7)
    assert_allclose(w, wn * np.sqrt(1 - 2 * zeta**2), rtol=max(zeta, 1e-9))
    if zeta <= 1e-4:  # a 500-point grid over four decades around wn misses the peak
        assert grid_peak(second_order(wn, zeta), wn * np.logspace(-2, 2, 500)) < 0.2 * peak


def test_lightly_damped_multimode_mimo_equals_largest_channel_peak():
    # block-diagonal system: ||G||_inf = max over blocks; orthogonal rotations leave the
    # singular values unchanged but make every matrix dense
    rng = np.random.default_rng(3)
    modes = [(0.7, 1e-6, 1.0), (13.0, 3e-6, 0.5), (410.0, 1e-5, 3.0), (2.0, 1e-3, 40.0)]
    systems = [second_order(wn, z, g) for wn, z, g in modes]
    peaks = [g / (2 * z * np.sqrt(1 - z * z)) for _, z, g in modes]
    sys = block_diagonal(systems, rng)
    n, w = sb.hinfnorm(sys)
    k = int(np.argmax(peaks))
    assert_allclose(n, peaks[k], rtol=2e-6)
    assert_allclose(w, modes[k][0], rtol=1e-5)
    assert grid_peak(sys, np.logspace(-2, 3, 500)) < 0.5 * peaks[k]


def test_peak_at_infinity_from_feedthrough():
    # G = 2 - 1/(s+1) = (2s+1)/(s+1): |G(jw)|^2 = (4w^2+1)/(w^2+1) < 4, sup 2 at w = inf
    sys = (np.array([[-1.0]]), np.array([[1.0]]), np.array([[-1.0]]), np.array([[2.0]]))
    n, w = sb.hinfnorm(sys)
    assert_allclose(n, 2.0, rtol=1e-12)
    assert w == np.inf


# --- random systems against slycot and a dense grid ---------------------------------------

def random_stable(rng, n, m, p, feedthrough, zeta_min=1e-4, decades=2):
    """Real and complex poles (damping ratios zeta_min..1, frequencies 10**(+-decades) rad/s)
    hidden by a random similarity; random B, C and optionally D."""
    A = np.zeros((n, n))
    i = 0
    while i < n:
        wn = 10 ** rng.uniform(-decades, decades)
        if i + 1 < n and rng.random() < 0.7:
            z = 10 ** rng.uniform(np.log10(zeta_min), 0)
            wd = wn * np.sqrt(max(1 - z * z, 1e-6))
            A[i:i + 2, i:i + 2] = [[-z * wn, wd], [-wd, -z * wn]]
            i += 2
        else:
            A[i, i] = -wn
            i += 1
    T = rng.standard_normal((n, n)) + 3 * np.eye(n)
    A = np.linalg.solve(T, A @ T)
    D = rng.standard_normal((p, m)) if feedthrough else np.zeros((p, m))
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), D


@st.composite
def stable_systems(draw, zeta_min=1e-4, decades=2):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n, m, p = draw(st.integers(1, 10)), draw(st.integers(1, 3)), draw(st.integers(1, 3))
    return random_stable(rng, n, m, p, draw(st.booleans()), zeta_min, decades)


@settings(max_examples=60, deadline=None)
@given(stable_systems(zeta_min=1e-3, decades=1))
def test_random_mimo_matches_slycot(sys):
    # well-conditioned problems only: with damping 1e-4 at 0.01 rad/s behind a random
    # similarity, G at the peak is itself sensitive at ~1e-5 and every method (dense solve,
    # Schur, eigen, slycot) gives a different answer at that level
    n, _ = sb.hinfnorm(sys, rtol=1e-8)
    g_ref, _ = slycot_norm(*sys)
    assert_allclose(n, g_ref, rtol=1e-6)


@settings(max_examples=60, deadline=None)
@given(stable_systems())
def test_random_mimo_norm_is_attained_and_bounds_a_dense_grid(sys):
    n, w = sb.hinfnorm(sys, rtol=1e-8)
    # the returned norm is attained at the returned frequency, to what two evaluations of
    # G(jw) can agree on: summation order differs, so ~cond(jwI - A) eps (hypothesis found
    # a system with cond ~1e8 where they differ by 3.5e-8)
    A = sys[0]
    cond = np.linalg.cond(1j * w * np.eye(A.shape[0]) - A) if np.isfinite(w) else 1.0
    assert_allclose(grid_peak(sys, [w]), n, rtol=max(1e-9, 10 * cond * np.finfo(float).eps))
    # ... and no frequency of a dense grid exceeds it
    assert grid_peak(sys, np.concatenate([[0.0], np.logspace(-3, 3, 2000)])) <= n * (1 + 1e-8)


@settings(max_examples=40, deadline=None)
@given(stable_systems(zeta_min=1e-3, decades=1))
def test_random_h2norm_matches_python_control(sys):
    A, B, C, _ = sys
    ref = ct.norm(ct.ss(A, B, C, 0), 2)
    assert_allclose(sb.h2norm((A, B, C, np.zeros((C.shape[0], B.shape[1])))), ref, rtol=1e-8)


def test_h2norm_matches_impulse_response_energy():
    # ||G||_2^2 = integral of ||C e^{At} B||_F^2 dt, here by Simpson quadrature
    import scipy.linalg as sla
    from scipy.integrate import simpson

    A = np.array([[-1.0, 2.0, 0.0], [-2.0, -1.0, 1.0], [0.0, 0.0, -3.0]])
    B = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    C = np.array([[1.0, 0.0, 2.0]])
    t = np.linspace(0, 20, 20001)
    E = sla.expm(A * (t[1] - t[0]))
    X, vals = B.copy(), []
    for _ in t:
        vals.append(np.sum((C @ X) ** 2))
        X = E @ X
    energy = simpson(vals, x=t)
    assert_allclose(sb.h2norm((A, B, C, np.zeros((1, 2)))) ** 2, energy, rtol=1e-9)


# --- infinite norms and bad input ----------------------------------------------------------

def test_unstable_system_has_infinite_norms():
    sys = (np.array([[1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.0]]))
    n, w = sb.hinfnorm(sys)
    assert n == np.inf and np.isnan(w)
    assert sb.h2norm(sys) == np.inf


def test_pole_on_imaginary_axis_gives_infinite_norm_at_that_frequency():
    A = np.array([[0.0, 3.0], [-3.0, 0.0]])
    sys = (A, np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)))
    n, w = sb.hinfnorm(sys)
    assert n == np.inf
    assert_allclose(w, 3.0)


def test_feedthrough_makes_h2norm_infinite():
    assert sb.h2norm((np.array([[-1.0]]), [[1.0]], [[1.0]], [[0.1]])) == np.inf


def test_static_gain():
    assert_allclose(sb.hinfnorm((np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)),
                                 np.diag([3.0, 4.0])))[0], 4.0)


def test_discrete_time_and_nan_are_rejected():
    with pytest.raises(AssumptionError, match="discrete"):
        sb.hinfnorm(ct.ss([[0.5]], [[1]], [[1]], [[0]], 0.1))
    with pytest.raises(AssumptionError, match="discrete"):
        sb.h2norm(ct.ss([[0.5]], [[1]], [[1]], [[0]], 0.1))
    with pytest.raises(AssumptionError, match="NaN"):
        sb.hinfnorm((np.array([[np.nan]]), [[1.0]], [[1.0]], [[0.0]]))
    with pytest.raises(AssumptionError, match="NaN"):
        sb.h2norm((np.array([[-1.0]]), [[np.nan]], [[1.0]], [[0.0]]))


def test_bad_rtol_is_a_config_error():
    with pytest.raises(ConfigError, match="rtol"):
        sb.hinfnorm(second_order(1.0, 0.1), rtol=0.0)


def test_iteration_bound_raises_convergence_error():
    with pytest.raises(ConvergenceError, match="iterations"):
        sb.hinfnorm(ct.ss(ct.tf([100], [1, 10, 100])), max_iter=0)


def test_stiff_beam_physical_and_modal_realizations_agree():
    # the same 50-element smart beam (force at the tip, tip velocity out) in physical
    # coordinates (M^-1 K explicit, eigenvalues 14..5e8 rad/s) and in modal coordinates from
    # scipy.linalg.eigh(K, M); Rayleigh damping keeps the modal form exact
    import scipy.linalg as sla
    import scipy.sparse as sps

    model = sb.assemble(sb.paper_beam(n_elements=50))
    M, K, D = (x.toarray() if sps.issparse(x) else np.asarray(x)
               for x in (model.M, model.K, model.D))
    N = M.shape[0]
    f = np.zeros((N, 1))
    f[-2] = 1.0
    Mi = np.linalg.inv(M)
    phys = (np.block([[np.zeros((N, N)), np.eye(N)], [-Mi @ K, -Mi @ D]]),
            np.vstack([np.zeros((N, 1)), Mi @ f]), np.hstack([np.zeros((1, N)), f.T]),
            np.zeros((1, 1)))
    lam, Phi = sla.eigh(K, M)
    wn, c = np.sqrt(lam), np.diag(Phi.T @ D @ Phi)
    A = np.zeros((2 * N, 2 * N))
    for i in range(N):  # states (wn q_i, dq_i/dt)
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[0.0, wn[i]], [-wn[i], -c[i]]]
    B = np.zeros((2 * N, 1))
    B[1::2] = Phi.T @ f
    modal = (A, B, B.T.copy(), np.zeros((1, 1)))
    n_p, w_p = sb.hinfnorm(phys)
    n_m, w_m = sb.hinfnorm(modal)
    assert_allclose(n_p, n_m, rtol=2e-6)
    assert_allclose(w_p, w_m, rtol=1e-4)


def test_generalized_plant_like_input_is_accepted():
    from types import SimpleNamespace

    plant = SimpleNamespace(sys=ct.ss(ct.tf([100], [1, 10, 100])))  # carries .sys
    assert_allclose(sb.hinfnorm(plant)[0], 2 / np.sqrt(3), rtol=1e-6)
    assert_allclose(sb.h2norm(plant), np.sqrt(5), rtol=1e-12)


def _lightly_damped_mimo(n_modes, n_io, rng, zeta=1e-3):
    """Real modal system (2 x 2 blocks), many inputs and outputs, random mode shapes."""
    wn = np.geomspace(1.0, 1e4, n_modes)
    A = np.zeros((2 * n_modes, 2 * n_modes))
    for i, w in enumerate(wn):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[0.0, w], [-w, -2 * zeta * w]]
    B = np.zeros((2 * n_modes, n_io))
    B[1::2] = rng.standard_normal((n_modes, n_io))
    C = np.zeros((n_io, 2 * n_modes))
    C[:, 1::2] = rng.standard_normal((n_io, n_modes))
    return A, B, C, np.zeros((n_io, n_io))


def test_wide_mimo_norm_candidate_subset_matches_slycot():
    # 180 states, 120 x 120 I/O: the modal table would exceed the chunk size (one product per
    # frequency instead) and there are more candidate frequencies than are evaluated in full
    # (the resonance estimate ranks them); the level-set test must still certify the peak
    from smartbeam.systems import freqresp as fr
    from smartbeam.systems import norms

    sys = _lightly_damped_mimo(90, 120, np.random.default_rng(3))
    assert sys[0].shape[0] * 120 * 120 > fr._CHUNK
    assert 90 > norms._MAX_CANDIDATES
    n, w = sb.hinfnorm(sys, rtol=1e-8)
    assert_allclose(n, slycot_norm(*sys)[0], rtol=1e-6)
    assert_allclose(grid_peak(sys, [w]), n, rtol=1e-9)


@settings(max_examples=20, deadline=None)
@given(stable_systems(zeta_min=1e-3, decades=2))
def test_h2norm_modal_formula_matches_bartels_stewart(sys):
    from hypothesis import assume

    from smartbeam._threads import blas_threads
    from smartbeam.systems import norms
    from smartbeam.systems.freqresp import _Evaluator

    A, B, C, _ = sys
    s = (A, B, C, np.zeros((C.shape[0], B.shape[1])))
    with blas_threads():   # the thread setting h2norm itself runs with (same rounding)
        modal = norms._h2_modal(_Evaluator(*s))
    assume(modal is not None)  # the closed form was accepted for this system
    assert sb.h2norm(s) == modal
    old = norms._H2_MODAL_COND
    try:
        norms._H2_MODAL_COND = -1.0  # force the Lyapunov (Bartels-Stewart) path
        ref = sb.h2norm(s)
    finally:
        norms._H2_MODAL_COND = old
    assert_allclose(modal, ref, rtol=1e-8)


# --- non-minimal realizations ---------------------------------------------------------------

def test_stacked_non_minimal_mixed_sensitivity_loop_peak_is_found():
    # bug report: S&P Example 2.11 with W3, the closed loop [W1 S; W2 K S; W3 T] stacked from
    # separate control.feedback loops (26 states, repeated and uncontrollable poles). Its
    # true peak is 1.2359165 at 9.98 rad/s (dense grid, minreal); hinfnorm returned 1.235680
    # at 14.04 rad/s: a level crossing near 0.5 rad/s of H(gamma) is ill-conditioned and
    # was computed 8e-5 |mu| off the imaginary axis, so the iteration stopped early.
    G = ct.tf2ss(ct.tf(200, np.polymul([10, 1], np.polymul([0.05, 1], [0.05, 1]))))
    W1 = ct.tf2ss(ct.tf([1 / 1.5, 10], [1, 1e-3]))
    W3 = ct.tf2ss(ct.tf([1, 10], [0.01, 100]))
    K = sb.mixsyn(G, W1, 0.5, W3, backoff=1.05).K      # positive feedback, S = (I - G K)^-1
    S = ct.feedback(ct.ss([], [], [], [[1.0]]), G * K, sign=+1)
    KS = ct.feedback(K, G, sign=+1)
    T = -ct.feedback(G * K, 1, sign=+1)                # T = I - S = -G K S
    cl = ct.append(W1 * S, 0.5 * KS, W3 * T) * ct.ss([], [], [], np.ones((3, 1)))
    assert cl.nstates == 26
    sys = tuple(np.asarray(m, float) for m in (cl.A, cl.B, cl.C, cl.D))
    ref = grid_peak(sys, np.linspace(9.9, 10.1, 201))
    assert_allclose(ref, 1.2359165, rtol=1e-7)
    n, w = sb.hinfnorm(cl)
    assert ref * (1 - 1e-6) <= n <= ref * (1 + 1e-9)
    assert_allclose(w, 9.98, rtol=2e-3)
    assert_allclose(grid_peak(sys, [w]), n, rtol=1e-9)
    assert_allclose(n, sb.hinfnorm(ct.minreal(cl, verbose=False))[0], rtol=1e-6)


def non_minimal(sys, rng):
    """sys with an uncontrollable (B = 0) and an unobservable (C = 0) copy of its own modes
    appended, hidden by a random orthogonal state rotation: the same transfer function."""
    A, B, C, D = sys
    n = A.shape[0]
    Z = np.zeros((n, n))
    A3 = np.block([[A, Z, Z], [Z, A, Z], [Z, Z, A]])
    B3 = np.vstack([B, np.zeros_like(B), B])
    C3 = np.hstack([C, C, np.zeros_like(C)])
    Q = ortho_group.rvs(3 * n, random_state=rng) if 3 * n > 1 else np.eye(1)
    return Q.T @ A3 @ Q, Q.T @ B3, C3 @ Q, D


@settings(max_examples=40, deadline=None)
@given(stable_systems(zeta_min=1e-3, decades=1), st.integers(0, 2**32 - 1))
def test_non_minimal_copies_of_own_modes_leave_the_norm_unchanged(sys, seed):
    n, _ = sb.hinfnorm(sys, rtol=1e-8)
    big = non_minimal(sys, np.random.default_rng(seed))
    n3, w3 = sb.hinfnorm(big, rtol=1e-8)
    assert_allclose(n3, n, rtol=1e-6)
    assert_allclose(grid_peak(big, [w3]), n3, rtol=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 40))
def test_mirror_pairing_matches_a_kd_tree_query(seed, n):
    """The Hamiltonian's eigenvalue pairing (all pairwise distances) flags the same
    eigenvalues as a nearest-neighbour query of scipy.spatial's k-d tree."""
    from scipy.spatial import cKDTree

    from smartbeam.systems.norms import _PAIR_RTOL, _unpaired

    rng = np.random.default_rng(seed)
    z = rng.normal(size=n) + 1j * rng.normal(size=n)
    mirror = -z.conj() * (1 + 0.3 * rng.normal(size=n) * (rng.random(n) < 0.5))
    mu = np.concatenate([z, mirror[rng.random(n) < 0.8]])
    idx = np.flatnonzero(rng.random(mu.size) < 0.7)
    pts = np.column_stack([mu.real, mu.imag])
    d, j = cKDTree(pts).query(np.column_stack([-mu.real[idx], mu.imag[idx]]), k=2)
    d = np.where(j[:, 0] == idx, d[:, 1], d[:, 0])
    np.testing.assert_array_equal(_unpaired(mu, idx), d > _PAIR_RTOL * np.abs(mu.real[idx]))
