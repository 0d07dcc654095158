"""H-infinity synthesis: published optima, SLICOT examples, slycot, certificates."""

import math
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import smartbeam as sb
from smartbeam.errors import AssumptionError, ConfigError, InfeasibleError

control = pytest.importorskip("control")

_SLYCOT = """
import sys, numpy as np, control as ct
d = np.load(sys.argv[1])
K, CL, gam, rcond = ct.hinfsyn(ct.ss(d['A'], d['B'], d['C'], d['D']), int(d['ny']), int(d['nu']))
np.savez(sys.argv[2], gam=gam, A=K.A, B=K.B, C=K.C, D=K.D)
"""


def slycot_hinfsyn(P, ny, nu, tmp_path, timeout=20.0):
    """control.hinfsyn in a subprocess (it can hang): (gamma, K) or None."""
    src, dst = tmp_path / "p.npz", tmp_path / "k.npz"
    np.savez(src, A=P.A, B=P.B, C=P.C, D=P.D, ny=ny, nu=nu)
    try:
        subprocess.run([sys.executable, "-c", _SLYCOT, str(src), str(dst)], timeout=timeout,
                       check=True, capture_output=True)
    except (subprocess.TimeoutExpired, subprocess.CalledProcessError):
        return None
    d = np.load(dst)
    return float(d["gam"]), control.ss(d["A"], d["B"], d["C"], d["D"])


def zdg_19_1(scale=1.0):
    A = np.array([[-1.0, 0, 4], [0, 2, 0], [0, 0, -3]])
    B1 = np.array([[0.0, 0], [1, 0], [0, 0]])
    B2 = np.ones((3, 1))
    C = np.vstack([scale * B1.T, B2.T])
    D = np.array([[0, 0, 0], [0, 0, scale], [0, 1, 0]], float)
    return control.ss(A, np.hstack([B1, B2]), C, D)


def mixed_sensitivity_sp_2_11():
    """Skogestad & Postlethwaite Example 2.11: z = [wP S; K S] w, y = w - G u."""
    G = control.tf2ss(control.tf([200], np.polymul([10, 1], np.polymul([0.05, 1], [0.05, 1]))))
    W = control.tf2ss(control.tf([1 / 1.5, 10], [1, 1e-4 * 10]))  # (s/M + wB)/(s + wB A)
    ng = G.nstates
    A = np.block([[G.A, np.zeros((ng, 1))], [-W.B @ G.C, W.A]])
    B = np.block([[np.zeros((ng, 1)), G.B], [W.B, np.zeros((1, 1))]])
    C = np.block([[-W.D @ G.C, W.C], [np.zeros((1, ng + 1))], [-G.C, np.zeros((1, 1))]])
    D = np.array([[W.D[0, 0], 0], [0, 1], [1, 0]])
    return control.ss(A, B, C, D)


def assert_certified(r, P, nmeas, ncon):
    """Recompute the closed loop here too and check the claims of the result."""
    cl = P.lft(r.K, ncon, nmeas)
    assert np.max(np.linalg.eigvals(cl.A).real) < 0
    n, _ = sb.hinfnorm(cl)
    # the result's closed loop is formed by smartbeam's own lft, this one by python-control's:
    # the same loop up to round-off of order eps * (size of P's and K's data), which is all
    # there is when the optimum is ~0 (perfect control)
    nrm = np.linalg.norm
    scale = ((1 + nrm(P.C, 2) + nrm(P.D, 2)) * (1 + nrm(P.B, 2) + nrm(P.D, 2))
             * (1 + sum(nrm(np.atleast_2d(m), 2) for m in (r.K.B, r.K.C, r.K.D) if np.size(m))))
    atol = 1e3 * np.finfo(float).eps * scale
    assert n <= r.gamma * (1 + r.rtol) + atol and abs(n - r.achieved) <= 1e-5 * n + atol


def test_zhou_doyle_glover_example_19_1_gamma_opt():
    r = sb.hinfsyn(zdg_19_1(), 1, 1, rtol=1e-6)
    g_opt = 2 + math.sqrt(6)  # published closed form
    lo, hi = r.gamma_bracket
    assert lo <= g_opt <= hi * (1 + 1e-12) and hi / lo - 1 <= 1e-6
    assert_certified(r, zdg_19_1(), 1, 1)


def test_scaled_plant_scales_gamma_exactly():
    # python-control starts at 1e100 and hangs for large gamma_opt; ours brackets it
    t0 = time.perf_counter()
    r = sb.hinfsyn(zdg_19_1(1e5), 1, 1, rtol=1e-6)
    assert time.perf_counter() - t0 < 5
    assert_allclose(r.gamma, 1e5 * (2 + math.sqrt(6)), rtol=2e-6)


def test_skogestad_postlethwaite_example_2_11_mixed_sensitivity():
    P = mixed_sensitivity_sp_2_11()  # D11 != 0 (wP(oo) = 1/M)
    r = sb.hinfsyn(P, 1, 1, rtol=1e-5)
    assert round(r.gamma, 2) == 1.37  # published gamma_opt = 1.37
    assert r.lower_bounds["parrott"] == pytest.approx(1 / 1.5)
    assert_certified(r, P, 1, 1)


def _general_x_residual(P, X, gamma, nmeas, ncon):
    """Residual of the Glover-Doyle X Riccati equation with D11 != 0 (plant as given)."""
    from smartbeam.systems._ss import partition

    _, (A, B1, B2, C1, C2, D11, D12, D21, D22) = partition(P, nmeas, ncon)
    B, D1 = np.hstack([B1, B2]), np.hstack([D11, D12])
    nw = B1.shape[1]
    R = D1.T @ D1
    R[:nw, :nw] -= gamma**2 * np.eye(nw)
    M = X @ B + C1.T @ D1
    res = A.T @ X + X @ A + C1.T @ C1 - M @ np.linalg.solve(R, M.T)
    return np.linalg.norm(res) / max(np.linalg.norm(A) * np.linalg.norm(X), 1.0)


def test_x_solves_the_general_riccati_equation_with_d11():
    P = mixed_sensitivity_sp_2_11()
    r = sb.hinfsyn(P, 1, 1, gamma=2.0)
    assert _general_x_residual(P, np.asarray(r.X), 2.0, 1, 1) < 1e-10
    # dual equation for Y on the transposed plant
    Pt = control.ss(P.A.T, P.C.T, P.B.T, P.D.T)
    rt = sb.hinfsyn(Pt, 1, 1, gamma=2.0)
    assert_allclose(rt.X, r.Y, rtol=1e-7, atol=1e-9 * np.abs(r.Y).max())


SB_A = np.array([[-1, 0, 4, 5, -3, -2], [-2, 4, -7, -2, 0, 3], [-6, 9, -5, 0, 2, -1],
                 [-8, 4, 7, -1, -3, 0], [2, 5, 8, -9, 1, -4], [3, -5, 8, 0, 2, -6]], float)
SB_B = np.array([[-3, -4, -2, 1, 0], [2, 0, 1, -5, 2], [-5, -7, 0, 7, -2], [4, -6, 1, 1, -2],
                 [-3, 9, -8, 0, 5], [1, -2, 3, -6, -2]], float)
SB_C = np.array([[1, -1, 2, -4, 0, -3], [-3, 0, 5, -1, 1, 1], [-7, 5, 0, -8, 2, -2],
                 [9, -3, 4, 0, 3, 7], [0, 1, -2, 1, -6, -2]], float)
FD_D = np.array([[1, -2, -3, 0, 0], [0, 4, 0, 1, 0], [5, -3, -4, 0, 1], [0, 1, 0, 1, -3],
                 [0, 0, 1, 7, 1]], float)
FD_AK = np.array([[-2.8043, 14.7367, 4.6658, 8.1596, 0.0848, 2.5290],
                  [4.6609, 3.2756, -3.5754, -2.8941, 0.2393, 8.2920],
                  [-15.3127, 23.5592, -7.1229, 2.7599, 5.9775, -2.0285],
                  [-22.0691, 16.4758, 12.5523, -16.3602, 4.4300, -3.3168],
                  [30.6789, -3.9026, -1.3868, 26.2357, -8.8267, 10.4860],
                  [-5.7429, 0.0577, 10.8216, -11.2275, 1.5074, -10.7244]])
FD_BK = np.array([[-0.1581, -0.0793], [-0.9237, -0.5718], [0.7984, 0.6627], [0.1145, 0.1496],
                  [-0.6743, -0.2376], [0.0196, -0.7598]])
FD_CK = np.array([[-0.2480, -0.1713, -0.0880, 0.1534, 0.5016, -0.0730],
                  [2.8810, -0.3658, 1.3007, 0.3945, 1.2244, 2.5690]])
FD_DK = np.array([[0.0554, 0.1334], [-0.3195, 0.0333]])


def test_slicot_sb10fd_example_general_d11_d22(tmp_path):
    P = control.ss(SB_A, SB_B, SB_C, FD_D)  # D11, D22 != 0, gamma = 15 in SLICOT's example
    r = sb.hinfsyn(P, 2, 2, gamma=15.0)
    assert_certified(r, P, 2, 2)
    # SLICOT's published controller also meets 15 on our recomputed loop (data check)
    cl_ref = P.lft(control.ss(FD_AK, FD_BK, FD_CK, FD_DK), 2, 2)
    assert sb.hinfnorm(cl_ref)[0] < 15.0
    ropt = sb.hinfsyn(P, 2, 2, rtol=1e-5)
    assert ropt.gamma < 15.0
    assert_certified(ropt, P, 2, 2)
    ref = slycot_hinfsyn(P, 2, 2, tmp_path)
    if ref is not None:  # slycot's gamma counts only if its own controller achieves it
        g_ref, K_ref = ref
        n_ref = sb.hinfnorm(P.lft(K_ref, 2, 2))[0]
        assert ropt.gamma <= n_ref * (1 + 1e-4)


def test_gamma_below_optimum_is_infeasible_and_above_is_met():
    with pytest.raises(InfeasibleError, match="not achievable"):
        sb.hinfsyn(zdg_19_1(), 1, 1, gamma=4.4)
    r = sb.hinfsyn(zdg_19_1(), 1, 1, gamma=5.0)
    assert r.achieved < 5.0 and r.iterations == 1
    with pytest.raises(InfeasibleError):
        sb.hinfsyn(zdg_19_1(), 1, 1, gamma=(1.0, 4.0))
    r = sb.hinfsyn(zdg_19_1(), 1, 1, gamma=(4.0, 6.0), rtol=1e-6)
    assert_allclose(r.gamma, 2 + math.sqrt(6), rtol=2e-6)


def test_gamma_below_parrott_bound_says_so():
    with pytest.raises(InfeasibleError, match="Parrott"):
        sb.hinfsyn(mixed_sensitivity_sp_2_11(), 1, 1, gamma=0.6)


def test_backoff_designs_above_the_optimum():
    r = sb.hinfsyn(zdg_19_1(), 1, 1, backoff=1.05)
    assert_allclose(r.gamma, 1.05 * r.gamma_opt, rtol=1e-12)
    assert r.achieved <= r.gamma


@pytest.mark.parametrize("kw, field", [
    (dict(rtol=0.0), "rtol"), (dict(gamma=-1.0), "gamma"), (dict(backoff=0.9), "backoff"),
    (dict(gamma=(3, 2)), "gamma"),
    # found by a new-user review: accepted silently, or a ConvergenceError
    (dict(backoff=float("inf")), "backoff"), (dict(backoff=True), "backoff"),
    (dict(gamma="0.1"), "gamma"), (dict(gamma=("1", 2)), "gamma"),
    (dict(gamma=5.0, backoff=1.05), "backoff"),
    (dict(max_iter=0), "max_iter"), (dict(max_iter=-1), "max_iter"),
    (dict(max_iter=2.5), "max_iter"), (dict(max_time=-1.0), "max_time"),
    (dict(max_time=float("nan")), "max_time"),
])
def test_bad_arguments_are_config_errors(kw, field):
    with pytest.raises(ConfigError) as info:
        sb.hinfsyn(zdg_19_1(), 1, 1, **kw)
    assert info.value.field == field


def test_regularize_makes_a_singular_problem_solvable_and_reports_eps():
    P = zdg_19_1()
    D = P.D.copy()
    D[1, 2] = 0.0  # no control weight: D12 = 0
    Ps = control.ss(P.A, P.B, P.C, D)
    with pytest.raises(AssumptionError):
        sb.hinfsyn(Ps, 1, 1)
    r = sb.hinfsyn(Ps, 1, 1, regularize=True)
    assert set(r.regularization) == {"D12"} and r.regularization["D12"] > 0
    assert_certified(r, Ps, 1, 1)  # certified on the plant as given
    r2 = sb.hinfsyn(Ps, 1, 1, regularize=1e-2)
    assert r2.regularization == {"D12": 1e-2}


@st.composite
def plants(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    n, nw, nu = (int(v) for v in rng.integers(1, 5, 3))
    ny = int(rng.integers(1, nw + 1))
    nz = nu + int(rng.integers(0, 3))
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, nw + nu))
    C = rng.standard_normal((nz + ny, n))
    D = rng.standard_normal((nz + ny, nw + nu))
    if draw(st.booleans()):
        D[:nz, :nw] = 0.0
    return control.ss(A, B, C, D), ny, nu


def _design_random(P, ny, nu):
    t0 = time.perf_counter()
    try:
        r = sb.hinfsyn(P, ny, nu, rtol=1e-4)
    except AssumptionError:
        assert time.perf_counter() - t0 < 1.0
        return None
    except sb.ConvergenceError as e:
        # known limitation (docs/synthesis.md): when gamma_opt ~ 0 (perfect control is
        # possible) the central controller is numerically singular and hinfsyn refuses to
        # return an uncertified design; any other ConvergenceError is a failure
        from smartbeam.synthesis.hinf import _scale

        assert "could not certify" in str(e)
        assert e.last < 1e-3 * _scale(P), str(e)
        return None
    assert_certified(r, P, ny, nu)
    lo, hi = r.gamma_bracket
    assert lo == 0.0 or hi / lo - 1 <= 1e-4
    return r


@settings(max_examples=25, deadline=None)
@given(plants())
def test_random_plants_are_certified_and_bracketed(p):
    _design_random(*p)


@pytest.mark.slow
@settings(max_examples=15, deadline=None)
@given(plants())
def test_random_plants_not_worse_than_slycot(tmp_path_factory, p):
    P, ny, nu = p
    r = _design_random(P, ny, nu)
    if r is None:
        return
    lo = r.gamma_bracket[0]
    ref = slycot_hinfsyn(P, ny, nu, tmp_path_factory.mktemp("s"), timeout=10.0)
    if ref is None:
        return  # slycot hung or failed: we did not
    g_ref, K_ref = ref
    cl = P.lft(K_ref, nu, ny)
    if np.max(np.linalg.eigvals(cl.A).real) >= 0:
        return  # slycot returned a destabilizing controller
    n_ref = sb.hinfnorm(cl)[0]
    if abs(n_ref - g_ref) <= 1e-3 * g_ref:  # slycot's answer survives recomputation
        assert r.gamma <= n_ref * (1 + 1e-3)
        assert_allclose(r.gamma, g_ref, rtol=1e-3) if g_ref > lo else None


def test_paper_beam_consistent_where_slycot_is_not(tmp_path):
    P = sb.plant(sb.assemble(sb.paper_beam(n_elements=4)))
    r = sb.hinfsyn(P)
    assert_certified(r, P.sys, P.ny, P.nu)
    ref = slycot_hinfsyn(P.sys, P.ny, P.nu, tmp_path, timeout=60)
    if ref is not None:
        g_ref, K_ref = ref
        cl = P.sys.lft(K_ref, P.nu, P.ny)
        stable = np.max(np.linalg.eigvals(cl.A).real) < 0
        n_ref = sb.hinfnorm(cl)[0] if stable else math.inf
        # whatever slycot reports, no stabilizing controller beats our lower bound, and our
        # design is within rtol of the best closed loop slycot delivers
        assert n_ref >= r.gamma_bracket[0]
        assert r.gamma <= n_ref * (1 + 1e-4)


def test_paper_beam_25_elements_few_gamma_steps_and_bracket_holds(tmp_path):
    # 100 states, gamma to 1e-4: the merit-based steps (regula falsi / inverse quadratic on
    # 1 - gamma^2 / rho(XY), secant from above) need far fewer levels than the ~17 of a
    # bisection from a factor-4 bracket; the bracket's lower end must really be infeasible
    P = sb.plant(sb.assemble(sb.paper_beam(n_elements=25)))
    r = sb.hinfsyn(P, rtol=1e-4)
    assert_certified(r, P.sys, P.ny, P.nu)
    lo, hi = r.gamma_bracket
    assert hi / lo - 1 <= 1e-4
    assert r.iterations <= 14
    with pytest.raises(InfeasibleError):
        sb.hinfsyn(P, gamma=lo)
    # the same design from the controller-free level test: a fixed gamma just above hi
    r2 = sb.hinfsyn(P, gamma=hi * (1 + 1e-4))
    assert r2.achieved <= hi * (1 + 1e-4) ** 2


def test_riccati_balancing_falls_back_when_scale_factors_overflow(monkeypatch):
    """gebal's scale factors can overflow (scipy warns "invalid value encountered in cast",
    seen once under hypothesis); the Riccati solver then uses the unbalanced Hamiltonian."""
    from smartbeam.synthesis import riccati

    def overflowing(H, permute=False, separate=True):
        n = H.shape[0]
        return np.full_like(H, np.nan), (np.full(n, np.inf), np.arange(n))

    monkeypatch.setattr(riccati.sla, "matrix_balance", overflowing)
    sol = riccati.solve_hamiltonian_are(np.array([[1.0]]), np.array([[-1.0]]),
                                        np.array([[3.0]]))
    assert sol.ok and abs(sol.X[0, 0] - 3.0) < 1e-12
