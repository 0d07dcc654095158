"""Frequency response against closed forms, a dense direct solve and python-control."""

from __future__ import annotations

from types import SimpleNamespace

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

import smartbeam as sb
from smartbeam.errors import AssumptionError, ConfigError
from smartbeam.systems.freqresp import sigma


def dense_reference(A, B, C, D, w):
    """G(jw) by one dense LU solve per frequency (the slow, direct definition)."""
    n = A.shape[0]
    return np.stack([C @ np.linalg.solve(1j * x * np.eye(n) - A, B) + D for x in w], -1)


def normwise_error(G, R):
    """max over frequencies of ||G - R||_2 / ||R||_2."""
    E = np.linalg.norm(np.moveaxis(G - R, -1, 0), 2, axis=(1, 2))
    return np.max(E / np.linalg.norm(np.moveaxis(R, -1, 0), 2, axis=(1, 2)))


def random_system(rng, n, m, p):
    """Stable, well-conditioned: poles at 0.1..10 rad/s, damping 0.05..1, orthogonal basis."""
    A = np.zeros((n, n))
    for i in range(0, n - 1, 2):
        wn, z = 10 ** rng.uniform(-1, 1), rng.uniform(0.05, 1)
        A[i:i + 2, i:i + 2] = [[-z * wn, wn * np.sqrt(1 - z * z)], [-wn * np.sqrt(1 - z * z),
                                                                   -z * wn]]
    if n % 2:
        A[-1, -1] = -rng.uniform(0.1, 10)
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return (Q.T @ A @ Q, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
            rng.standard_normal((p, m)))


def badly_scaled(sys, rng, decades=12):
    """Same transfer function, state coordinates scaled over ``decades`` decades."""
    A, B, C, D = sys
    d = np.logspace(-decades / 2, decades / 2, A.shape[0])
    rng.shuffle(d)
    return A * d[:, None] / d[None, :], B * d[:, None], C / d[None, :], D


def spring_mass_chain(N, kmin, kmax):
    """N unit masses in a fixed-free chain, springs kmin..kmax, damping 1e-2 M + 1e-4 K, in
    physical coordinates (x, v); forces at both ends, displacement and velocity outputs."""
    k = np.logspace(np.log10(kmin), np.log10(kmax), N)
    K = np.diag(k + np.append(k[1:], 0.0)) - np.diag(k[1:], 1) - np.diag(k[1:], -1)
    Cd = 1e-2 * np.eye(N) + 1e-4 * K
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-K, -Cd]])
    B = np.zeros((2 * N, 2))
    B[N, 0] = B[2 * N - 1, 1] = 1.0
    C = np.zeros((2, 2 * N))
    C[0, 0] = C[1, 2 * N - 1] = 1.0
    return A, B, C, np.zeros((2, 2))


def test_first_order_closed_form():
    w = np.array([0.0, 0.5, 1.0, 3.0, 1e6])
    g = sb.freqresp((np.array([[-2.0]]), [[3.0]], [[1.0]], [[0.5]]), w)
    assert_allclose(g[0, 0], 0.5 + 3 / (1j * w + 2), rtol=1e-14)


def test_lightly_damped_resonance_closed_form():
    wn, z = 50.0, 1e-6
    sys = (np.array([[0.0, wn], [-wn, -2 * z * wn]]), [[0.0], [wn]], [[1.0, 0.0]], [[0.0]])
    w = wn * np.array([0.5, 1 - 1e-6, 1.0, 1 + 1e-5, 2.0])
    s = 1j * w
    assert_allclose(sb.freqresp(sys, w)[0, 0], wn**2 / (s * s + 2 * z * wn * s + wn**2),
                    rtol=1e-9)


@pytest.mark.parametrize("n,m,p", [(1, 1, 1), (6, 2, 3), (30, 3, 2)])
def test_matches_dense_solve_and_python_control_on_well_conditioned(n, m, p):
    sys = random_system(np.random.default_rng(n), n, m, p)
    w = np.concatenate([[0.0], np.logspace(-2, 3, 200)])
    G = sb.freqresp(sys, w)
    assert G.shape == (p, m, w.size)
    assert normwise_error(G, dense_reference(*sys, w)) < 1e-12
    Gc = ct.frequency_response(ct.ss(*sys), w).complex.reshape(p, m, -1)
    assert normwise_error(G, Gc) < 1e-9


@pytest.mark.parametrize("method", ["eig", "schur"])
def test_badly_scaled_coordinates_where_python_control_fails(method):
    # a diagonal similarity over 12 decades leaves G unchanged; the reference is the dense
    # solve in the original, well-conditioned coordinates
    rng = np.random.default_rng(7)
    sys = random_system(rng, 60, 3, 3)
    bad = badly_scaled(sys, rng)
    w = np.logspace(-2, 3, 300)
    ref = dense_reference(*sys, w)
    assert normwise_error(sb.freqresp(bad, w, method=method), ref) < 1e-9
    # python-control 0.10.2 on the same scaled system (documents the failure we fix)
    Gc = ct.frequency_response(ct.ss(*bad), w).complex.reshape(3, 3, -1)
    assert normwise_error(Gc, ref) > 1e-3


@pytest.mark.parametrize("decades", [2, 6])
def test_spring_mass_chain_in_physical_coordinates_is_as_accurate_as_dense_solves(decades):
    # stiffnesses over several decades: badly scaled, structurally sparse. The problem itself
    # is ill-conditioned (two direct solves, first- and second-order form, disagree by ~1e-8
    # at 6 decades), so the bar is: no further from the first-order solve than the
    # second-order solve is (Schur: or 1e-10, its backward error eps ||A|| reaches every mode)
    N = 40
    sys = spring_mass_chain(N, 1.0, 10.0**decades)
    A, B = sys[0], sys[1]
    K, Cd = -A[N:, :N], -A[N:, N:]
    w = np.logspace(-2, 4, 400)
    ref = dense_reference(*sys, w)
    X = [np.linalg.solve(K + 1j * x * Cd - x * x * np.eye(N), B[N:]) for x in w]
    second = np.stack([np.vstack([x[0], 1j * f * x[-1]]) for x, f in zip(X, w, strict=True)], -1)
    spread = normwise_error(second, ref)
    assert normwise_error(sb.freqresp(sys, w, "eig"), ref) < 5 * spread + 1e-12
    assert normwise_error(sb.freqresp(sys, w, "schur"), ref) < max(5 * spread, 1e-10)


def test_schur_and_eig_methods_agree_and_auto_handles_a_jordan_block():
    rng = np.random.default_rng(1)
    sys = random_system(rng, 12, 2, 2)
    w = np.logspace(-2, 2, 50)
    assert normwise_error(sb.freqresp(sys, w, "eig"), sb.freqresp(sys, w, "schur")) < 1e-12
    # defective A: eigenvectors are parallel, auto falls back to Schur; G = 1/(s+1)^2
    J = (np.array([[-1.0, 1.0], [0.0, -1.0]]), [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    assert_allclose(sb.freqresp(J, w)[0, 0], 1 / (1j * w + 1) ** 2, rtol=1e-12)


def test_scalar_and_infinite_frequency_and_shapes():
    sys = random_system(np.random.default_rng(2), 5, 2, 3)
    g = sb.freqresp(sys, 2.0)
    assert g.shape == (3, 2, 1)
    assert_allclose(g[:, :, 0], dense_reference(*sys, [2.0])[:, :, 0], rtol=1e-12)
    assert_allclose(sb.freqresp(sys, [np.inf])[:, :, 0], sys[3])
    assert_allclose(sb.freqresp(sys, [-2.0]), np.conj(g), rtol=1e-12)
    assert sb.freqresp(sys, []).shape == (3, 2, 0)


def test_accepts_statespace_and_generalized_plant_like_objects():
    sys = random_system(np.random.default_rng(3), 4, 1, 2)
    w = [0.1, 1.0]
    ref = sb.freqresp(sys, w)
    assert_allclose(sb.freqresp(ct.ss(*sys), w), ref, rtol=1e-13)
    # a GeneralizedPlant carries its StateSpace as .sys
    assert_allclose(sb.freqresp(SimpleNamespace(sys=ct.ss(*sys)), w), ref, rtol=1e-13)


def test_sigma_are_descending_singular_values():
    sys = random_system(np.random.default_rng(4), 8, 3, 2)
    w = np.logspace(-1, 1, 7)
    s = sigma(sys, w)
    assert s.shape == (2, 7)
    ref = [np.linalg.svd(dense_reference(*sys, [x])[:, :, 0], compute_uv=False) for x in w]
    assert_allclose(s, np.array(ref).T, rtol=1e-12)


def test_bad_input_is_rejected_clearly():
    sys = random_system(np.random.default_rng(5), 3, 1, 1)
    with pytest.raises(ConfigError, match="NaN"):
        sb.freqresp(sys, [1.0, np.nan])
    with pytest.raises(ConfigError, match="1-D"):
        sb.freqresp(sys, np.ones((2, 2)))
    with pytest.raises(ConfigError, match="method"):
        sb.freqresp(sys, [1.0], method="dense")
    with pytest.raises(AssumptionError, match="discrete"):
        sb.freqresp(ct.ss([[0.5]], [[1]], [[1]], [[0]], 0.1), [1.0])
    A = sys[0].copy()
    A[0, 0] = np.nan
    with pytest.raises(AssumptionError, match="NaN"):
        sb.freqresp((A, *sys[1:]), [1.0])


def test_stiff_beam_in_physical_coordinates_beats_a_dense_solve():
    # 50-element smart beam, x = (q, dq/dt) with M^-1 K formed explicitly: eigenvalues from
    # ~14 to ~5e8 rad/s. Truth: the modal sum from scipy.linalg.eigh(K, M), exact for the
    # model's proportional (Rayleigh) damping. Default refinement makes freqresp more
    # accurate than one dense LU solve per frequency; python-control is ~1000x worse.
    import scipy.linalg as sla
    import scipy.sparse as sps

    model = sb.assemble(sb.paper_beam(n_elements=50))
    M, K, D = (x.toarray() if sps.issparse(x) else np.asarray(x)
               for x in (model.M, model.K, model.D))
    N = M.shape[0]
    F = np.zeros((N, 2))
    F[-2, 0] = F[N // 2, 1] = 1.0  # two point loads; outputs: the collocated velocities
    lam, Phi = sla.eigh(K, M)
    d = np.diag(Phi.T @ D @ Phi)
    assert np.abs(Phi.T @ D @ Phi - np.diag(d)).max() < 1e-12 * d.max()  # proportional
    Mi = np.linalg.inv(M)
    sys = (np.block([[np.zeros((N, N)), np.eye(N)], [-Mi @ K, -Mi @ D]]),
           np.vstack([np.zeros((N, 2)), Mi @ F]), np.hstack([np.zeros((2, N)), F.T]),
           np.zeros((2, 2)))
    w = np.logspace(1, 4, 60)
    s = 1j * w
    modal = s[None, :] / (s[None, :] ** 2 + d[:, None] * s[None, :] + lam[:, None])
    truth = np.einsum("in,nk,nj->ijk", F.T @ Phi, modal, Phi.T @ F)
    e_sb = normwise_error(sb.freqresp(sys, w), truth)
    assert e_sb < normwise_error(dense_reference(*sys, w), truth)
    assert e_sb < 1e-6
    e_ct = normwise_error(ct.frequency_response(ct.ss(*sys), w).complex, truth)
    assert e_ct > 100 * e_sb


def test_cached_factorization_gives_the_same_numbers_and_sees_edits():
    """freqresp reuses the factorization of a system it saw (the mu sweeps evaluate one
    system at many single frequencies): the numbers are those of a fresh factorization, and
    an array edited in place after a call is a new system."""
    from smartbeam.systems.freqresp import Evaluator

    rng = np.random.default_rng(3)
    A = rng.standard_normal((6, 6)) - 4 * np.eye(6)
    B, C, D = rng.standard_normal((6, 2)), rng.standard_normal((3, 6)), np.zeros((3, 2))
    w = [0.3, 2.0]
    first = sb.freqresp((A, B, C, D), w)
    again = sb.freqresp((A, B, C, D), w)
    fresh = Evaluator(A, B, C, D)(np.array(w))
    assert np.array_equal(first, fresh) and np.array_equal(again, fresh)
    D[0, 0] = 5.0                       # in place: the cache must not return the old D
    C[1, 2] += 1.0
    edited = sb.freqresp((A, B, C, D), w)
    assert np.array_equal(edited, Evaluator(A, B, C, D)(np.array(w)))
    assert not np.array_equal(edited, first)


def test_balanced_poles_are_the_evaluators_poles():
    """balanced_poles (no eigenvectors, for stability tests) gives the poles the evaluator
    computes, on a badly scaled state matrix."""
    from smartbeam.systems.freqresp import Evaluator, balanced_poles

    rng = np.random.default_rng(3)
    T = np.diag(10.0 ** rng.uniform(-4, 4, 12))
    A = T @ (rng.standard_normal((12, 12)) - 3 * np.eye(12)) @ np.linalg.inv(T)
    B, C = rng.standard_normal((12, 2)), rng.standard_normal((2, 12))
    ev = Evaluator(A, B, C, np.zeros((2, 2)))
    key = lambda z: (round(z.real, 6), round(z.imag, 6))  # noqa: E731
    np.testing.assert_allclose(sorted(balanced_poles(A), key=key), sorted(ev.poles, key=key),
                               rtol=1e-10, atol=1e-10)
    assert balanced_poles(np.zeros((0, 0))).size == 0
