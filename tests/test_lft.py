"""LFTs and star products: closed-form matrix formulas, python-control, frequency responses."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import smartbeam as sb
from smartbeam.errors import AssumptionError, ConfigError


def _random_ss(rng, n, p, m, stable=True):
    A = rng.standard_normal((n, n))
    if stable:
        A -= (np.abs(np.linalg.eigvals(A)).max() + 0.5) * np.eye(n)
    return ct.ss(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
                 0.3 * rng.standard_normal((p, m)))


def _resp(sys, w):
    return sb.freqresp(sys, w)


def _cmat(rng, p, m):
    return rng.standard_normal((p, m)) + 1j * rng.standard_normal((p, m))


def test_lower_lft_of_matrices_is_the_textbook_formula():
    rng = np.random.default_rng(0)
    P = _cmat(rng, 5, 6)          # w: 4, u: 2; z: 3, y: 2
    K = 0.3 * _cmat(rng, 2, 2)
    P11, P12, P21, P22 = P[:3, :4], P[:3, 4:], P[3:, :4], P[3:, 4:]
    ref = P11 + P12 @ K @ np.linalg.solve(np.eye(2) - P22 @ K, P21)
    assert_allclose(sb.lft(P, K), ref, rtol=1e-12, atol=1e-12)


def test_upper_lft_of_matrices_is_the_textbook_formula():
    rng = np.random.default_rng(1)
    P = _cmat(rng, 5, 4)          # u_Delta: 3, w: 1; y_Delta: 2, z: 3
    Delta = 0.3 * _cmat(rng, 3, 2)
    P11, P12, P21, P22 = P[:2, :3], P[:2, 3:], P[2:, :3], P[2:, 3:]
    ref = P22 + P21 @ Delta @ np.linalg.solve(np.eye(2) - P11 @ Delta, P12)
    assert_allclose(sb.lft(P, Delta, kind="upper"), ref, rtol=1e-12, atol=1e-12)


def test_lower_lft_matches_python_control_and_frequency_pointwise_lft():
    rng = np.random.default_rng(2)
    P = _random_ss(rng, 5, 4, 5)   # 3 w, 2 u; 2 z, 2 y
    K = _random_ss(rng, 3, 2, 2)
    T = sb.lft(P, K)
    T_ct = P.lft(K, nu=2, ny=2)
    w = np.logspace(-2, 2, 30)
    assert_allclose(_resp(T, w), _resp(T_ct, w), rtol=1e-10, atol=1e-12)
    Pw, Kw = _resp(P, w), _resp(K, w)
    pointwise = np.stack([sb.lft(Pw[..., k], Kw[..., k]) for k in range(w.size)], axis=-1)
    assert_allclose(_resp(T, w), pointwise, rtol=1e-10, atol=1e-12)


def test_upper_lft_equals_pointwise_upper_lft():
    rng = np.random.default_rng(3)
    P = _random_ss(rng, 4, 5, 4)   # u_Delta 2, w 2; y_Delta 3, z 2
    Delta = 0.2 * rng.standard_normal((2, 3))
    T = sb.lft(P, Delta, kind="upper")
    w = np.logspace(-2, 2, 20)
    Pw = _resp(P, w)
    pointwise = np.stack([sb.lft(Pw[..., k], Delta, kind="upper") for k in range(w.size)],
                         axis=-1)
    assert_allclose(_resp(T, w), pointwise, rtol=1e-10, atol=1e-12)


@given(st.integers(0, 10_000), st.integers(0, 3), st.integers(0, 3))
def test_star_matches_python_control_and_keeps_external_channels(seed, ext1, ext2):
    rng = np.random.default_rng(seed)
    ny, nu = 2, 1
    P1 = _random_ss(rng, 3, ext1 + ny, 1 + nu)
    P2 = _random_ss(rng, 2, nu + ext2, ny + 1)
    S = sb.star(P1, P2, ny=ny, nu=nu)
    assert (S.ninputs, S.noutputs, S.nstates) == (2, ext1 + ext2, 5)
    w = np.logspace(-1, 1, 7)
    assert_allclose(_resp(S, w), _resp(P1.lft(P2, nu=nu, ny=ny), w), rtol=1e-9, atol=1e-11)


def test_star_with_an_identity_loop_is_associative_with_lft():
    """lft(P, K) = star(P, K) when K has no external channels."""
    rng = np.random.default_rng(4)
    P = _random_ss(rng, 4, 3, 3)
    K = _random_ss(rng, 2, 1, 1)
    w = np.logspace(-1, 1, 9)
    assert_allclose(_resp(sb.lft(P, K), w), _resp(sb.star(P, K, ny=1, nu=1), w), rtol=1e-12)


def test_lft_keeps_signal_names_and_states():
    P = sb.plant(sb.assemble(sb.paper_beam()))
    K = ct.ss(-np.eye(4), np.eye(4), np.eye(4), np.zeros((4, 4)))
    T = sb.lft(P, K)
    assert T.input_labels == [f"w[{i}]" for i in range(P.nw)]
    assert T.output_labels == [f"z[{i}]" for i in range(P.nz)]
    assert T.nstates == P.sys.nstates + 4


def test_transfer_function_and_scalar_arguments():
    G = ct.tf([1.0], [1.0, 1.0])
    P = ct.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 0.0], [0.0, 0.0]])
    T = sb.lft(P, ct.tf([-3.0], [1.0]))
    assert_allclose(np.sort(T.poles().real), [-4.0], rtol=1e-12)
    E = sb.lft(G, np.zeros((0, 0)))   # an empty loop leaves G unchanged
    assert_allclose(_resp(E, [0.0, 1.0]), _resp(ct.ss(G), [0.0, 1.0]), rtol=1e-14)


def test_dimension_errors_name_the_partition():
    P = sb.plant(sb.assemble(sb.paper_beam()))            # nu = ny = 4
    with pytest.raises(ConfigError, match=r"K.inputs.*one input per y output of P: ny = 4"):
        sb.lft(P, np.zeros((4, 3)))
    with pytest.raises(ConfigError, match=r"K.outputs.*one output per u input of P: nu = 4"):
        sb.lft(P, np.zeros((3, 4)))
    M = np.zeros((3, 3))
    with pytest.raises(ConfigError, match=r"P.inputs \(u_Delta\).*fewer than the 4"):
        sb.lft(M, np.zeros((4, 2)), kind="upper")
    with pytest.raises(ConfigError, match=r"P.outputs \(y\).*fewer than the 5"):
        sb.lft(M, np.zeros((1, 5)))
    with pytest.raises(ConfigError, match=r"ny = 4: too large: P1 has 3 outputs"):
        sb.star(M, np.zeros((5, 5)), ny=4, nu=1)
    with pytest.raises(ConfigError, match=r"nu = 6: too large: P2 has 5 outputs"):
        sb.star(np.zeros((7, 7)), np.zeros((5, 5)), ny=1, nu=6)
    with pytest.raises(ConfigError, match="kind"):
        sb.lft(M, M, kind="middle")


def test_ill_posed_loop_is_reported():
    P = np.array([[0.0, 1.0], [1.0, 1.0]])       # D22 = 1
    with pytest.raises(AssumptionError, match="not well posed"):
        sb.lft(P, 1.0)


@pytest.mark.parametrize("gain", [1e6, 1e7, 1e9])
def test_high_gain_loop_on_a_strictly_proper_channel_is_well_posed(gain):
    """I - D22 K = I whatever the gain when D22 = 0: the loop closes (the well-posedness
    test used to read the condition number of the whole loop matrix, ~gain^2) to the
    textbook formulas A + B2 K C2, B1 + B2 K D21, C1 + D12 K C2, D11 + D12 K D21, and as
    python-control closes it where it accepts the loop (its own test refuses 1e9)."""
    rng = np.random.default_rng(7)
    n = 3
    A = -np.eye(n) + 0.1 * rng.standard_normal((n, n))
    B, C = rng.standard_normal((n, 2)), rng.standard_normal((2, n))
    D = np.array([[0.3, 0.7], [0.2, 0.0]])                       # D22 = 0
    K = np.array([[-gain]])
    cl = sb.lft(ct.ss(A, B, C, D), K)
    exact = (A + B[:, 1:] @ K @ C[1:], B[:, :1] + B[:, 1:] @ K @ D[1:, :1],
             C[:1] + D[:1, 1:] @ K @ C[1:], D[:1, :1] + D[:1, 1:] @ K @ D[1:, :1])
    for a, b in zip((cl.A, cl.B, cl.C, cl.D), exact, strict=True):
        assert_allclose(a, b, rtol=1e-15, atol=0)
    if gain < 1e8:
        ref = ct.ss(A, B, C, D).lft(ct.ss([], [], [], K), 1, 1)
        assert_allclose(cl.A, ref.A, rtol=1e-12)


@given(st.integers(0, 2**32 - 1))
def test_loop_with_feedthrough_both_ways_matches_python_control(seed):
    """D22 and the controller's D both nonzero (the Schur-complement solve of the loop)."""
    rng = np.random.default_rng(seed)
    P = _random_ss(rng, 3, 3, 3)
    K = _random_ss(rng, 2, 1, 1)
    cl = sb.lft(P, K)
    ref = P.lft(K, 1, 1)
    w = np.logspace(-1, 2, 7)
    assert_allclose(_resp(cl, w), _resp(ref, w), rtol=1e-9, atol=1e-12)


def test_complex_matrix_cannot_close_a_state_space_system():
    P = ct.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 0.0], [0.0, 0.0]])
    with pytest.raises(ConfigError, match="real matrix"):
        sb.lft(P, 1j)
