"""H2 synthesis against published numbers, SLICOT's example and slycot."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import smartbeam as sb
from smartbeam.errors import AssumptionError, ConfigError

control = pytest.importorskip("control")

# SLICOT SB10HD documentation example (examples/SB10HD.dat / .res, SLICOT-Reference)
SB_A = np.array([[-1, 0, 4, 5, -3, -2], [-2, 4, -7, -2, 0, 3], [-6, 9, -5, 0, 2, -1],
                 [-8, 4, 7, -1, -3, 0], [2, 5, 8, -9, 1, -4], [3, -5, 8, 0, 2, -6]], float)
SB_B = np.array([[-3, -4, -2, 1, 0], [2, 0, 1, -5, 2], [-5, -7, 0, 7, -2], [4, -6, 1, 1, -2],
                 [-3, 9, -8, 0, 5], [1, -2, 3, -6, -2]], float)
SB_C = np.array([[1, -1, 2, -4, 0, -3], [-3, 0, 5, -1, 1, 1], [-7, 5, 0, -8, 2, -2],
                 [9, -3, 4, 0, 3, 7], [0, 1, -2, 1, -6, -2]], float)
HD_D = np.array([[0, 0, 0, -4, -1], [0, 0, 0, 1, 0], [0, 0, 0, 0, 1], [3, 1, 0, 1, -3],
                 [-2, 0, 1, 7, 1]], float)
HD_AK = np.array([[88.0015, -145.7298, -46.2424, 82.2168, -45.2996, -31.1407],
                  [25.7489, -31.4642, -12.4198, 9.4625, -3.5182, 2.7056],
                  [54.3008, -102.4013, -41.4968, 50.8412, -20.1286, -26.7191],
                  [108.1006, -198.0785, -45.4333, 70.3962, -25.8591, -37.2741],
                  [-115.8900, 226.1843, 47.2549, -47.8435, -12.5004, 34.7474],
                  [59.0362, -101.8471, -20.1052, 36.7834, -16.1063, -26.4309]])
HD_BK = np.array([[3.7345, 3.4758], [-0.3020, 0.6530], [3.4735, 4.0499], [4.3198, 7.2755],
                  [-3.9424, -10.5942], [2.1784, 2.5048]])
HD_CK = np.array([[-2.3346, 3.2556, 0.7150, -0.9724, 0.6962, 0.4074],
                  [7.6899, -8.4558, -2.9642, 7.0365, -4.2844, 0.1390]])


def zdg_19_1():
    A = np.array([[-1.0, 0, 4], [0, 2, 0], [0, 0, -3]])
    B1 = np.array([[0.0, 0], [1, 0], [0, 0]])
    B2 = np.ones((3, 1))
    return control.ss(A, np.hstack([B1, B2]), np.vstack([B1.T, B2.T]),
                      [[0, 0, 0], [0, 0, 1], [0, 1, 0]])


def test_zhou_doyle_glover_example_19_1_h2_norm():
    r = sb.h2syn(zdg_19_1(), 1, 1)
    assert round(r.norm, 6) == 8.958193  # published: min ||Tzw||_2 = 8.958193
    assert_allclose(r.achieved, r.norm, rtol=1e-9)
    assert r.spectral_abscissa < 0


def test_slicot_sb10hd_example_controller_including_d22():
    # the H2-optimal controller is unique, so transfer functions must agree (4 printed digits)
    r = sb.h2syn(control.ss(SB_A, SB_B, SB_C, HD_D), 2, 2)
    K_ref = control.ss(HD_AK, HD_BK, HD_CK, np.zeros((2, 2)))
    w = 1j * np.array([0.01, 0.3, 1.0, 3.0, 10.0, 100.0])
    G, G_ref = r.K(w), K_ref(w)
    assert np.max(np.abs(G - G_ref)) < 2e-4 * np.max(np.abs(G_ref))


def _riccati_residuals(P, r, nmeas, ncon):
    """Residuals of the unnormalized H2 Riccati equations for the plant as given."""
    from smartbeam.systems._ss import partition

    _, (A, B1, B2, C1, C2, D11, D12, D21, D22) = partition(P, nmeas, ncon)
    X, Y = r.X, r.Y
    R, S = D12.T @ D12, D21 @ D21.T
    KX = X @ B2 + C1.T @ D12
    rx = A.T @ X + X @ A - KX @ np.linalg.solve(R, KX.T) + C1.T @ C1
    KY = Y @ C2.T + B1 @ D21.T
    ry = A @ Y + Y @ A.T - KY @ np.linalg.solve(S, KY.T) + B1 @ B1.T
    # gains in the plant's units: F = -R^-1 (B2'X + D12'C1), L = -(Y C2' + B1 D21') S^-1
    assert_allclose(r.F, -np.linalg.solve(R, KX.T), rtol=1e-8, atol=1e-10 * np.abs(r.F).max())
    assert_allclose(r.L, -np.linalg.solve(S, KY.T).T, rtol=1e-8,
                    atol=1e-10 * np.abs(r.L).max())
    scale = max(np.linalg.norm(A) * np.linalg.norm(X), 1.0)
    return np.linalg.norm(rx) / scale, np.linalg.norm(ry) / max(
        np.linalg.norm(A) * np.linalg.norm(Y), 1.0)


def test_riccati_residuals_with_cross_terms_and_unnormalized_d12_d21():
    P = control.ss(SB_A, SB_B, SB_C, HD_D)
    rx, ry = _riccati_residuals(P, sb.h2syn(P, 2, 2), 2, 2)
    assert rx < 1e-12 and ry < 1e-12


def test_d11_nonzero_is_infinite_h2_norm():
    P = zdg_19_1()
    D = P.D.copy()
    D[0, 0] = 0.5
    with pytest.raises(AssumptionError, match="infinite H2"):
        sb.h2syn(control.ss(P.A, P.B, P.C, D), 1, 1)


def test_results_are_read_only():
    r = sb.h2syn(zdg_19_1(), 1, 1)
    for a in (r.X, r.Y, r.F, r.L):
        with pytest.raises(ValueError):
            a[0, 0] = 1.0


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
    D[:nz, :nw] = 0.0
    return A, B, C, D, ny, nu


@settings(max_examples=25, deadline=None)
@given(plants())
def test_random_plants_agree_with_slycot_and_ignore_d22(p):
    A, B, C, D, ny, nu = p
    P = control.ss(A, B, C, D)
    try:
        r = sb.h2syn(P, ny, nu)
    except AssumptionError:
        return  # random plants may violate an assumption; checked in test_assumptions
    nz = C.shape[0] - ny
    # the optimal H2 cost does not depend on D22 (the controller compensates it)
    D0 = D.copy()
    D0[nz:, -nu:] = 0.0
    P0 = control.ss(A, B, C, D0)
    r0 = sb.h2syn(P0, ny, nu)
    # an optimum of 0 (perfect control) is known only to ~sqrt(eps) from the Riccati traces
    atol = 1e-7
    assert_allclose(r.norm, r0.norm, rtol=1e-6, atol=atol)
    # slycot's SB10HD (D22 = 0), judged on its recomputed closed loop
    K = control.h2syn(P0, ny, nu)
    cl = P0.lft(K, nu, ny)
    if np.max(np.linalg.eigvals(cl.A).real) < 0:
        assert r0.norm <= sb.h2norm(cl) * (1 + 1e-6) + atol
        assert_allclose(r0.norm, sb.h2norm(cl), rtol=1e-5, atol=atol)


def test_zero_optimum_is_certified_not_a_convergence_error():
    # found by hypothesis: D12/D21 let a controller cancel w -> z exactly; the closed loop has
    # H2 norm ~1e-15 while the Riccati traces give ~1e-8 (sqrt of round-off). The certificate
    # must accept that (absolute round-off floor), not raise ConvergenceError.
    A = np.array([[-0.21259748, -0.82264331], [0.71018228, -0.84512602]])
    B = np.array([[-0.42069327, -0.19321857, -0.05912037, 0.39513287],
                  [0.10636105, 0.43862554, -0.2986537, -0.35623638]])
    C = np.array([[1.05380439, 1.39956597], [0.26552715, -0.35760409],
                  [1.23820566, 0.27619833], [-0.13699473, -1.22577725]])
    D = np.array([[0.0, 0.719069, -0.837854, -1.13819339],
                  [0.0, 0.67756862, -0.38145327, -0.54543508],
                  [0.0, 0.36848023, -1.18941004, -1.60398706],
                  [0.41905084, 1.75520553, -1.38575973, 0.06127103]])
    r = sb.h2syn((A, B, C, D), 1, 3)
    assert r.norm < 1e-7 and r.achieved < 1e-7 and r.spectral_abscissa < 0


def test_paper_beam_h2_matches_slycot():
    P = sb.plant(sb.assemble(sb.paper_beam(n_elements=4)))
    r = sb.h2syn(P)
    cl = P.sys.lft(control.h2syn(P.sys, P.ny, P.nu), P.nu, P.ny)
    assert_allclose(r.norm, sb.h2norm(cl), rtol=1e-6)
    assert_allclose(r.achieved, r.norm, rtol=1e-6)


def test_stiff_beam_uses_modal_coordinates_and_returns_plant_coordinates():
    # 25-element beam in physical coordinates: eigenvalues from 14 to ~1e8 rad/s, so the
    # Riccati steps run in real modal coordinates; X, Y, F, L must still be those of the
    # plant as given (checked by the Riccati residuals and F, L formulas there)
    from smartbeam.synthesis import _modal
    from smartbeam.synthesis import _normalize as nz
    from smartbeam.synthesis.riccati import care_residual
    from smartbeam.systems._ss import partition

    P = sb.plant(sb.assemble(sb.paper_beam(n_elements=25)))
    _, blocks = partition(P, None, None)
    p = nz.Parts.of(blocks)
    pn, Su, Sy = nz.normalize(nz.remove_d22(p))
    assert _modal.modal_basis(pn.A) is not None  # the modal path is the one under test
    r = sb.h2syn(P)
    X, Y = np.asarray(r.X), np.asarray(r.Y)
    E = pn.D12.T @ pn.C1
    assert care_residual(pn.A - pn.B2 @ E, -pn.B2 @ pn.B2.T, pn.C1.T @ pn.C1 - E.T @ E,
                         X) < 1e-10
    G = pn.B1 @ pn.D21.T
    assert care_residual((pn.A - G @ pn.C2).T, -pn.C2.T @ pn.C2, pn.B1 @ pn.B1.T - G @ G.T,
                         Y) < 1e-10
    assert_allclose(r.F, -Su @ (pn.B2.T @ X + pn.D12.T @ pn.C1), rtol=1e-8,
                    atol=1e-10 * np.abs(r.F).max())
    assert_allclose(r.achieved, r.norm, rtol=1e-6)
    # and the same optimum as slycot's SB10HD, judged on its own closed loop
    cl = P.sys.lft(control.h2syn(P.sys, P.ny, P.nu), P.nu, P.ny)
    assert_allclose(r.norm, sb.h2norm(cl), rtol=1e-6)


@pytest.mark.parametrize("rtol", [-1, 0, 0.0, 1.0, "a", None, float("nan")])
def test_bad_rtol_is_a_config_error_naming_it(rtol):
    """As for hinfsyn: a ConfigError that names rtol, before any work (a negative rtol used
    to surface as a failed certificate, a string as a TypeError)."""
    P = sb.plant(sb.assemble(sb.paper_beam(n_elements=2)))
    with pytest.raises(ConfigError, match="rtol"):
        sb.h2syn(P, rtol=rtol)
