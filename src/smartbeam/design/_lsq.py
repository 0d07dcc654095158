r"""Bounded Levenberg-Marquardt for small dense nonlinear least squares (the D fits).

Minimizes :math:`\tfrac12\|r(x)\|^2` subject to :math:`l \le x \le u` from an analytic
residual and Jacobian, for problems of a few parameters and a few hundred residuals, where
:func:`scipy.optimize.least_squares`' trust-region-reflective method spends most of its
time in per-iteration overhead (an SVD, scaling vectors and bookkeeping: about 0.6 ms per
iteration on the D fits, against 0.1 ms here). Each iteration solves the damped normal
equations :math:`(J^TJ + \lambda\,\mathrm{diag}(J^TJ)) \delta = -J^Tr` (Marquardt's
scaling) on the *free* variables -- those not at a bound with the gradient pushing outward
-- and projects the trial point onto the box; a trial that lowers the cost is accepted and
:math:`\lambda` decreases, else :math:`\lambda` grows. Stops on the relative cost decrease
(``ftol``) or the step (``xtol``) of a nearly undamped step, the projected gradient
(``gtol``) -- scipy's tests and defaults -- or after ``max_nfev`` evaluations (counts
only). One evaluation computes the residual and the Jacobian together.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["LsqResult", "bounded_lm"]


class LsqResult(NamedTuple):
    x: np.ndarray
    fun: np.ndarray     # residuals at x
    nfev: int
    status: int         # 0: max_nfev, 1: gtol, 2: ftol, 3: xtol (scipy's codes)


#: the small-step tests (ftol, xtol) apply to steps damped at most this much: a step taken
#: after rejections (large lambda) is short and decreases little however far the minimum is
_GN = 1e-2
#: the first damping (Marquardt-scaled): cautious steps until the model earns trust; on 120
#: random D-fit problems 1e-3 (nearly Gauss-Newton) ended in a worse local minimum than
#: scipy's TRF 21 times, 10 twice
_LAM0 = 10.0


def _free(x, g, lo, hi):
    return ~(((x <= lo) & (g > 0)) | ((x >= hi) & (g < 0)))


def bounded_lm(fun_jac, x0, lo, hi, *, max_nfev: int = 200, ftol: float = 1e-8,
               xtol: float = 1e-8, gtol: float = 1e-8) -> LsqResult:
    """Minimize ``0.5 |r(x)|^2`` on the box ``[lo, hi]``; ``fun_jac(x) -> (r, J)``.

    Examples
    --------
    Rosenbrock's function as least squares, the minimum (1, 1) inside the box, then cut off
    by the bound x[0] <= 0.5 (the bounded minimum has x[1] = 0.25):

    >>> import numpy as np
    >>> def fj(x):
    ...     r = np.array([10 * (x[1] - x[0] ** 2), 1 - x[0]])
    ...     return r, np.array([[-20 * x[0], 10.0], [-1.0, 0.0]])
    >>> bounded_lm(fj, np.array([-1.2, 1.0]), np.full(2, -2.0), np.full(2, 2.0)).x.round(6)
    array([1., 1.])
    >>> bounded_lm(fj, np.array([-1.2, 1.0]), np.full(2, -2.0), np.array([0.5, 2.0])).x.round(6)
    array([0.5 , 0.25])
    """
    x = np.clip(np.asarray(x0, float), lo, hi)
    r, J = fun_jac(x)
    nfev, cost = 1, float(r @ r)
    lam = None
    while True:
        g = J.T @ r
        free = _free(x, g, lo, hi)
        if not np.all(np.isfinite(g)) or np.abs(g[free]).max(initial=0.0) <= gtol * max(
                cost, 1e-300):
            return LsqResult(x, r, nfev, 1)
        Jf = J[:, free]
        A = Jf.T @ Jf
        scale = np.maximum(np.diag(A), 1e-12 * max(float(np.diag(A).max(initial=0.0)),
                                                   1e-300))
        lam = _LAM0 if lam is None else lam
        while True:
            if nfev >= max_nfev:
                return LsqResult(x, r, nfev, 0)
            try:
                step = np.linalg.solve(A + lam * np.diag(scale), -g[free])
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            trial = x.copy()
            trial[free] += step
            trial = np.clip(trial, lo, hi)
            rt, Jt = fun_jac(trial)
            nfev += 1
            ct = float(rt @ rt)
            if np.isfinite(ct) and ct < cost:
                break
            lam *= 4.0
            if lam > 1e16:
                return LsqResult(x, r, nfev, 3)
        dx = float(np.linalg.norm(trial - x))
        dcost = cost - ct
        near_gn = lam <= _GN       # a heavily damped step is short by construction: no test
        x, r, J, cost = trial, rt, Jt, ct
        lam = max(lam / 3.0, 1e-12)
        if near_gn and dcost <= ftol * max(cost + dcost, 1e-300):
            return LsqResult(x, r, nfev, 2)
        if near_gn and dx <= xtol * (xtol + float(np.linalg.norm(x))):
            return LsqResult(x, r, nfev, 3)
