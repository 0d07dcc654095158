"""sb.reduce: balanced truncation of controllers (issue #15 item 3)."""

from __future__ import annotations

import pickle
import time

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

import smartbeam as sb
from smartbeam.systems._ss import as_arrays
from smartbeam.systems.lft import lft


def _poles(rng, n, lo=0.1, hi=10.0):
    """A real block-diagonal matrix with n eigenvalues of real part in -[lo, hi]."""
    blocks, k = [], 0
    while k < n:
        re = -rng.uniform(lo, hi)
        if n - k >= 2 and rng.random() < 0.5:
            im = rng.uniform(0.2, 10.0)
            blocks.append(np.array([[re, im], [-im, re]]))
            k += 2
        else:
            blocks.append(np.array([[re]]))
            k += 1
    return sla.block_diag(*blocks)


def _mixer(rng, n):
    """A similarity transformation of condition number <= 3."""
    Q1 = np.linalg.qr(rng.standard_normal((n, n)))[0]
    Q2 = np.linalg.qr(rng.standard_normal((n, n)))[0]
    return Q1 @ np.diag(np.linspace(1.0, 3.0, n)) @ Q2


def _stable_system(seed, n, m, p):
    rng = np.random.default_rng(seed)
    T = _mixer(rng, n)
    A = T @ _poles(rng, n) @ np.linalg.inv(T)
    return (A, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
            rng.standard_normal((p, m)))


def _diff_norm(K, Kr):
    """||K - Kr||_oo of two stable systems (the difference realized by stacking)."""
    a, b = as_arrays(K), as_arrays(Kr)
    diff = (sla.block_diag(a.A, b.A), np.vstack([a.B, b.B]), np.hstack([a.C, -b.C]),
            a.D - b.D)
    return sb.hinfnorm(diff, rtol=1e-9)[0]


def _check_bounds(K, res):
    """sigma_{r+1} <= ||K - K_r||_oo <= 2 sum_{i>r} sigma_i."""
    err = _diff_norm(K, res.K)
    assert err <= res.error_bound * (1 + 1e-6) + 1e-9, (err, res.error_bound)
    discarded = res.hankel[res.order - res.n_unstable:]
    if discarded.size:
        assert err >= discarded[0] * (1 - 1e-6), (err, discarded[0])
        assert res.error_bound == pytest.approx(2 * discarded.sum(), rel=1e-12)
    return err


@settings(max_examples=25)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 10), m=st.integers(1, 3),
       p=st.integers(1, 3))
def test_error_bounds_random_stable(seed, n, m, p):
    K = _stable_system(seed, n, m, p)
    for order in range(n + 1):
        res = sb.reduce(K, order)
        assert res.n_unstable == 0
        assert res.order <= order
        assert as_arrays(res.K).nstates == res.order
        assert np.all(np.diff(res.hankel) <= 0) and res.hankel.size == n
        if order < n:
            assert np.max(np.linalg.eigvals(as_arrays(res.K).A).real, initial=-1.0) < 0
        _check_bounds(K, res)


def test_unstable_poles_kept_exactly():
    rng = np.random.default_rng(7)
    ns, m, p = 6, 2, 2
    As = _poles(rng, ns)
    Au = np.array([[0.5, 2.0], [0.0, 2.0]])       # unstable poles 0.5 and 2 rad/s
    nu = Au.shape[0]
    Bs, Bu = rng.standard_normal((ns, m)), rng.standard_normal((nu, m))
    Cs, Cu = rng.standard_normal((p, ns)), rng.standard_normal((p, nu))
    D = rng.standard_normal((p, m))
    T = _mixer(rng, ns + nu)
    Ti = np.linalg.inv(T)
    K = (T @ sla.block_diag(As, Au) @ Ti, T @ np.vstack([Bs, Bu]), np.hstack([Cs, Cu]) @ Ti, D)
    poles_u = np.sort_complex(np.linalg.eigvals(Au))
    for order in range(nu, ns + nu + 1):
        res = sb.reduce(K, order)
        assert res.n_unstable == nu and res.order == order
        Kr = as_arrays(res.K)
        ev = np.linalg.eigvals(Kr.A)
        got = np.sort_complex(ev[ev.real > 0])
        assert got.size == nu
        np.testing.assert_allclose(got, poles_u, rtol=1e-9)
        if order == ns + nu:            # K itself, not block diagonalized
            assert res.error_bound == 0.0
            continue
        # the unstable parts cancel: K - K_r = K_s - K_{s,r}
        rs = order - nu
        Ksr = (Kr.A[:rs, :rs], Kr.B[:rs], Kr.C[:, :rs], Kr.D)
        assert np.max(np.linalg.eigvals(Ksr[0]).real, initial=-1.0) < 0
        err = _diff_norm((As, Bs, Cs, D), Ksr)
        assert err <= res.error_bound * (1 + 1e-6) + 1e-9
        if rs < ns:
            assert err >= res.hankel[rs] * (1 - 1e-6)
    with pytest.raises(sb.ConfigError) as e:
        sb.reduce(K, nu - 1)
    assert e.value.field == "order" and f"from {nu} to {ns + nu}" in e.value.reason


@pytest.mark.parametrize("order", [-1, 7, 2.5, True, "3"])
def test_bad_order(order):
    K = _stable_system(1, 6, 1, 1)
    t = time.perf_counter()
    with pytest.raises(sb.ConfigError) as e:
        sb.reduce(K, order)
    assert time.perf_counter() - t < 1.0
    assert e.value.field == "order" and "6" in e.value.reason


def test_bad_method():
    with pytest.raises(sb.ConfigError) as e:
        sb.reduce(_stable_system(1, 3, 1, 1), 1, method="hankel")
    assert e.value.field == "method"


def test_full_order_returns_K_itself_and_result_is_frozen():
    import control as ct

    K = ct.ss(*_stable_system(3, 4, 2, 1))
    res = sb.reduce(K, 4)
    assert res.K is K and res.error_bound == 0.0 and res.order == 4
    with pytest.raises(ValueError):
        res.hankel[0] = 1.0
    assert len(repr(sb.reduce(K, 2)).splitlines()) <= 20


def test_non_minimal_stable_part():
    """Uncontrollable and unobservable copies have zero Hankel singular values: they are
    dropped safely even when more states are asked for."""
    A, B, C, D = _stable_system(5, 3, 1, 1)
    A2 = sla.block_diag(A, [[-2.0]], [[-3.0]])
    B2 = np.vstack([B, [[0.0]], [[1.0]]])      # state 4 uncontrollable
    C2 = np.hstack([C, [[1.0]], [[0.0]]])      # state 5 unobservable
    K = (A2, B2, C2, D)
    res = sb.reduce(K, 4)
    assert res.order == 3 and res.hankel[3:].max() < 1e-8 * res.hankel[0]
    assert np.all(np.isfinite(as_arrays(res.K).A))
    assert _check_bounds(K, res) < 1e-7


def test_paper_beam_controller():
    P = sb.plant(sb.assemble(sb.paper_beam(n_elements=4)))
    h = sb.hinfsyn(P, backoff=1.05)
    assert h.K.nstates == 16
    res = sb.reduce(h.K, 8)
    assert res.order == 8 and res.K.nstates == 8
    assert res.K.input_labels == h.K.input_labels
    for K in (h.K, res.K):
        cl = lft(P, K)
        assert np.max(np.linalg.eigvals(cl.A).real) < 0
    gam_full = sb.hinfnorm(lft(P, h.K))[0]
    gam_red = sb.hinfnorm(lft(P, res.K))[0]
    assert gam_red <= 1.1 * gam_full        # the reduced controller performs as well
    assert _diff_norm(h.K, res.K) <= res.error_bound * (1 + 1e-6)
    # a synthesis result stands for its controller; the result pickles (recipe, not system)
    again = pickle.loads(pickle.dumps(sb.reduce(h, 8)))
    np.testing.assert_allclose(again.K.A, res.K.A)
    assert again.hankel.flags.writeable is False
