"""Parameter-space search for destabilizing real parameters (robust/_ray.py)."""

from __future__ import annotations

import time

import numpy as np
import pytest

import smartbeam as sb
from smartbeam.robust._mu_lower import verify_perturbation
from smartbeam.robust._ray import _WELL_POSED, _first_crossing, _Loop, _near_singular, ray_search
from smartbeam.systems._ss import as_arrays
from smartbeam.systems.freqresp import freqresp
from smartbeam.systems.lft import lft
from test_robstab import BOX, exact_margin, filtered_velocity_feedback


def _loop_system(up, K):
    k = as_arrays(K)
    N = lft(up, (k.A, k.B, k.C, k.D))
    nd = up.n_delta
    return (N.A, N.B[:, :nd], N.C[:nd], N.D[:nd, :nd]), [b.n for b in up.blocks]


@pytest.fixture(scope="module")
def paper_loop():
    model = sb.assemble(sb.paper_beam())
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3,
                                                            stiffness=0.1))
    return up, *_loop_system(up, sb.h2syn(sb.plant(model)).K)


def test_one_mode_exact_margin():
    """The analytic margin of test_robstab's one-mode loop (three parameters)."""
    model = sb.assemble(sb.paper_beam()).reduced(1)
    K, g, wf, zf = filtered_velocity_feedback(model)
    up = sb.uncertain_plant(model, BOX)
    sys, sizes = _loop_system(up, K)
    r = ray_search(sys, sizes)
    a_star, w_star = exact_margin(model, (g, wf, zf))
    assert r.t == pytest.approx(a_star, rel=1e-8)
    assert r.omega == pytest.approx(w_star, rel=1e-6)


def test_beats_random_directions_and_is_verified(paper_loop):
    up, sys, sizes = paper_loop
    r = ray_search(sys, sizes)
    loop = _Loop(*sys, sizes)
    rng = np.random.default_rng(3)
    sampled = []
    for _ in range(150):
        d = rng.uniform(-1, 1, 3)
        sampled.append(_first_crossing(loop, d / np.abs(d).max(), 100.0))
    assert r.t <= min(sampled) * (1 + 1e-9)
    assert np.max(np.abs(r.delta)) == pytest.approx(r.t, rel=1e-12)
    Mw = freqresp(sys, [r.omega])[..., 0]
    assert verify_perturbation(Mw, r.perturbation)
    # the physical model rebuilt at these values has a closed-loop pole at j omega
    T = lft(up.at(*r.delta), sb.h2syn(sb.plant(up.model)).K)
    poles = np.linalg.eigvals(T.A)
    assert np.min(np.abs(poles - 1j * r.omega)) <= 1e-6 * r.omega


def test_margin_bounds_are_ordered(paper_loop):
    """The certified (mu upper bound) margin never exceeds the attained one."""
    up, sys, sizes = paper_loop
    r = ray_search(sys, sizes)
    m = sb.robstab(up, sb.h2syn(sb.plant(up.model)).K)
    assert m.margin[0] <= r.t * (1 + 1e-9)
    assert m.margin[1] == pytest.approx(r.t, rel=1e-9)
    assert m.margin[0] >= 0.99 * m.margin[1]          # tight on the paper model


def test_nothing_destabilizes_returns_none():
    A = np.diag([-1.0, -2.0])
    sys = (A, np.zeros((2, 2)), np.eye(2), np.zeros((2, 2)))
    assert ray_search(sys, [1, 1]) is None


def test_time_bound(paper_loop):
    _, sys, sizes = paper_loop
    t = time.monotonic()
    ray_search(sys, sizes, max_time=0.05)
    assert time.monotonic() - t < 1.0


def test_well_posedness_test_is_exact_with_its_shortcut(paper_loop):
    """The closed loop skips the SVD of I - D Delta where |D| max|delta| <= 1/2 (then
    sigma_min >= 1/2): the same matrices as the SVD path there, and still None where the
    loop is not well posed (a mass factor 1 + p_M delta_M = 0: delta_M = -1/p_M)."""
    up, sys, sizes = paper_loop
    loop = _Loop(*sys, sizes)
    assert loop.d_norm > 0
    small = np.array([0.4, -0.2, 0.3]) * (0.5 / (loop.d_norm * 0.4))
    dl = small[loop.rep]
    E = np.eye(loop.n) - loop.D * dl[None, :]
    assert np.linalg.svd(E, compute_uv=False)[-1] >= 0.5
    np.testing.assert_array_equal(loop.closed(small),
                                  loop.A + (loop.B * dl[None, :]) @ np.linalg.solve(E, loop.C))
    assert loop.closed(np.array([-1.0 / 0.1, 0.0, 0.0])) is None       # p_M = 0.1


@pytest.mark.parametrize("sigma", [0.0, 1e-14, 1e-11, 0.9e-10, 1.1e-10, 1e-9, 1e-4, 0.3])
def test_near_singular_decides_as_the_svd_does(sigma):
    """The inverse's Frobenius norm only proves sigma_min >= the threshold; where it cannot,
    the SVD decides: the same answer as the SVD alone, on matrices with a prescribed
    sigma_min on both sides of the threshold."""
    rng = np.random.default_rng(int(sigma * 1e15) % 2**32)
    for _ in range(5):
        U, _ = np.linalg.qr(rng.standard_normal((24, 24)))
        V, _ = np.linalg.qr(rng.standard_normal((24, 24)))
        s = np.sort(rng.uniform(0.5, 3.0, 24))[::-1]
        s[-1] = sigma
        E = (U * s) @ V.T
        want = np.linalg.svd(E, compute_uv=False)[-1] < _WELL_POSED
        assert _near_singular(E) == want
