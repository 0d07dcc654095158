"""The bounded Levenberg-Marquardt of the D fits (smartbeam.design._lsq)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from smartbeam.design._dfit import _logmag, fit_magnitude
from smartbeam.design._lsq import bounded_lm


def test_linear_problem_is_solved_exactly():
    rng = np.random.default_rng(0)
    A, b = rng.standard_normal((30, 4)), rng.standard_normal(30)
    sol = bounded_lm(lambda x: (A @ x - b, A), np.zeros(4), np.full(4, -np.inf),
                     np.full(4, np.inf))
    assert np.allclose(sol.x, np.linalg.lstsq(A, b, rcond=None)[0], atol=1e-7)


def _fit_problem(seed, r):
    rng = np.random.default_rng(seed)
    w = np.logspace(-2, 2, 60)
    w2 = w**2
    true = np.r_[rng.normal(), rng.uniform(-3, 3, 2 * r)]
    target = _logmag(true, w2, r)[0] + 0.05 * rng.standard_normal(w.size)
    sw = np.sqrt(rng.uniform(0.1, 2.0, w.size))
    lo = np.r_[-np.inf, np.full(2 * r, np.log(w[0]))]
    hi = np.r_[np.inf, np.full(2 * r, np.log(w[-1]) + np.log(10.0))]
    x0 = np.clip(np.r_[0.0, rng.uniform(-2, 2, 2 * r)], lo + 1e-9, hi - 1e-9)

    def fun_jac(t):
        f, J = _logmag(t, w2, r)
        return sw * (f - target), sw[:, None] * J

    return fun_jac, x0, lo, hi


def test_d_fit_problems_match_scipy_trust_region_reflective():
    """60 random log-magnitude fits of the D step's form (bounded pole and zero positions),
    orders 1-3: the solution is inside the box, and its cost is at most 1e-6 above scipy's
    TRF from the same start on all but at most 3 (both are local methods: where a problem
    has two basins they may end in different ones; then neither is far worse)."""
    worse, ratios = 0, []
    for seed in range(20):
        for r in (1, 2, 3):
            fun_jac, x0, lo, hi = _fit_problem(seed, r)
            ours = bounded_lm(fun_jac, x0, lo, hi, max_nfev=400)
            ref = least_squares(lambda t, f=fun_jac: f(t)[0], x0,
                                jac=lambda t, f=fun_jac: f(t)[1], bounds=(lo, hi),
                                method="trf", max_nfev=400)
            c_ours, c_ref = float(ours.fun @ ours.fun), float(ref.fun @ ref.fun)
            assert np.all(ours.x >= lo) and np.all(ours.x <= hi) and ours.nfev <= 400
            worse += c_ours > c_ref * (1 + 1e-6) + 1e-12
            ratios.append(c_ours / c_ref)
    assert worse <= 3, sorted(ratios)[-5:]
    assert max(ratios) < 1.1


def test_evaluation_count_is_a_hard_bound():
    calls = []

    def fj(x):
        calls.append(1)
        return np.array([10 * (x[1] - x[0] ** 2), 1 - x[0]]), np.array(
            [[-20 * x[0], 10.0], [-1.0, 0.0]])

    sol = bounded_lm(fj, np.array([-1.2, 1.0]), np.full(2, -5.0), np.full(2, 5.0),
                     max_nfev=5)
    assert sol.status == 0 and sol.nfev == len(calls) == 5


def test_fit_magnitude_recovers_a_rational_scaling():
    """A magnitude of the fitted class is recovered (error ~ 0), as before the solver
    change."""
    w = np.logspace(-2, 3, 80)
    d = 2.0 * np.sqrt((w**2 + 0.5**2) / (w**2 + 20.0**2))
    f = fit_magnitude(w, d, max_order=2, tol=1e-6)
    assert f.error < 1e-6 and f.order == 1
    assert f.zeros[0] == pytest.approx(0.5, rel=1e-5)
    assert f.poles[0] == pytest.approx(20.0, rel=1e-5)
