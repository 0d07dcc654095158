"""Batched D-scaling bounds by the ellipsoid method (smartbeam.robust._mu_ellipsoid)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from smartbeam.robust._mu_ellipsoid import MAX_GROUPS, d_scaling_bounds, eligible
from smartbeam.robust._mu_power import verify_perturbation
from smartbeam.robust.mu import CERT_TOL, solve
from smartbeam.systems.blocks import as_structure

STRUCTURES = ([[1, 1], [1, 1], [2, 2]], [[2, 2], [2, 2]], [[1, 1], [2, 3]],
              [[1, 1], [3, 2], [1, 1], [2, 3], [1, 1]], [[2, 0], [2, 2]])


def _stack(rng, s, K, spread=3.0):
    m, n = s.m_shape
    G = rng.standard_normal((m, n, K)) + 1j * rng.standard_normal((m, n, K))
    # rows and columns of very different sizes: the balancing and the scalings matter
    return G * np.exp(rng.uniform(-spread, spread, (m, 1, K))
                      + rng.uniform(-spread, spread, (1, n, K)))


def _check_certificates(G, s, bounds):
    for k, b in enumerate(bounds):
        M = G[:, :, k]
        assert b.residual <= CERT_TOL * b.sigma_max**2
        assert b.scalings.residual(M, b.upper) <= CERT_TOL * b.sigma_max**2   # recomputed
        assert b.lower <= b.upper <= b.sigma_max * (1 + 1e-9)
        if b.perturbation is not None:
            assert verify_perturbation(M, b.perturbation)
            assert b.lower == pytest.approx(1 / s.delta_norm(b.perturbation), rel=1e-12)


@pytest.mark.parametrize("blocks", STRUCTURES)
def test_agrees_with_the_barrier_method_and_is_certified(blocks):
    """The same optimum as the per-matrix barrier method (diagonal D scalings) to both
    methods' accuracy (1e-4 on beta^2), never above it by more, every bound certified."""
    s = as_structure(blocks)
    rng = np.random.default_rng(7)
    G = _stack(rng, s, 30)
    E = d_scaling_bounds(G, s)
    assert all(e is not None for e in E)
    _check_certificates(G, s, E)
    ref = np.array([solve(G[:, :, k], s, lower=False, full=False).upper
                    for k in range(G.shape[2])])
    ell = np.array([e.upper for e in E])
    assert np.all(ell <= ref * (1 + 1e-4))
    assert np.all(ell >= ref * (1 - 1e-4))


def test_two_blocks_match_an_independent_one_dimensional_minimization():
    """Two blocks: one free scaling, sigma_max(D M D^-1) minimized by Brent's method on a
    bracket (convex in log d); the ellipsoid method's bound is within its tolerance."""
    s = as_structure([[2, 2], [1, 1]])
    rng = np.random.default_rng(11)
    G = _stack(rng, s, 20)
    tol = 1e-8
    E = d_scaling_bounds(G, s, tol=tol)
    for k, e in enumerate(E):
        M = G[:, :, k]

        def f(y, M=M):
            t = np.exp(np.r_[y, y, 0.0])
            return np.linalg.norm(t[:, None] * M / t[None, :], 2)

        ref = minimize_scalar(f, bracket=(-20.0, 0.0, 20.0), tol=1e-12).fun
        assert e.upper == pytest.approx(ref, rel=2 * tol + 1e-9)


def test_the_singular_vectors_give_mu_for_up_to_three_full_blocks():
    """For at most three full blocks mu is the D-scaling bound (Doyle 1982); at a smooth
    optimum the perturbation built from the top singular vectors attains it: the verified
    lower bound meets the certified upper bound."""
    rng = np.random.default_rng(3)
    for blocks in ([[2, 2], [2, 2]], [[1, 1], [1, 1], [2, 2]], [[1, 1], [2, 3]]):
        s = as_structure(blocks)
        G = _stack(rng, s, 30, spread=1.0)
        E = d_scaling_bounds(G, s, tol=1e-11)
        _check_certificates(G, s, E)
        gaps = np.array([(e.upper - e.lower) / e.upper for e in E])
        assert np.median(gaps) < 1e-5 and gaps.max() < 1e-4


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), c=st.floats(-3.0, 3.0))
def test_invariant_under_block_scalings(seed, c):
    """mu and the D-scaling bound are invariant under M -> T M T^-1 with T commuting with
    Delta (a scalar per block)."""
    s = as_structure([[1, 1], [1, 1], [2, 2]])
    rng = np.random.default_rng(seed)
    G = _stack(rng, s, 1, spread=1.0)
    t = np.exp(np.r_[c, -0.5 * c, 0.0, 0.0])
    G2 = (t[:, None] * G[:, :, 0] / t[None, :])[:, :, None]
    a, b = d_scaling_bounds(G, s)[0], d_scaling_bounds(G2, s)[0]
    assert b.upper == pytest.approx(a.upper, rel=2e-4)
    _check_certificates(G2, s, [b])


def test_eligibility_and_counts():
    assert eligible(as_structure([[1, 1], [2, 2]]))
    assert not eligible(as_structure([[-1, 0], [2, 2]]))            # a real block
    assert not eligible(as_structure([[2, 2]]))                      # one group: closed form
    assert not eligible(as_structure([[1, 1]] * (MAX_GROUPS + 1)))
    assert not eligible(as_structure([[MAX_GROUPS, 0], [1, 1]]))     # repeated: 5 + 1 groups
    with pytest.raises(ValueError, match="complex blocks"):
        d_scaling_bounds(np.zeros((2, 2, 1)), as_structure([[-1, 0], [1, 1]]))
    s = as_structure([[1, 1], [1, 1], [2, 2]])
    G = _stack(np.random.default_rng(0), s, 4)
    # an iteration count too small to settle: None (the caller solves those), never a
    # silently looser bound
    assert d_scaling_bounds(G, s, max_iter=2) == [None] * 4
    G[:, :, 1] = 0.0
    out = d_scaling_bounds(G, s)
    assert out[1] is None and all(b is not None for i, b in enumerate(out) if i != 1)
    assert d_scaling_bounds(np.zeros((4, 4, 0), complex), s) == []
