r"""Stable, minimum-phase rational fits of D-scaling magnitudes (the D step of D-K iteration).

A scaling :math:`d(\omega) > 0` given on a frequency grid is fitted by

.. math:: D(s) = c \prod_{i=1}^{r} \frac{s + z_i}{s + p_i}, \qquad c, z_i, p_i > 0,

stable and minimum phase by construction (real poles and zeros in the open left half-plane,
parameterized by their logarithms), biproper, so :math:`D^{-1}` is stable too. The fit
minimizes the weighted least-squares error of :math:`\log|D(j\omega)| - \log d(\omega)`
(Gauss-Newton / trust region, :func:`scipy.optimize.least_squares`, analytic Jacobian); the
weights emphasize the frequencies where mu is large. The order is chosen automatically:
the smallest ``r <= max_order`` whose weighted RMS log error is below ``tol``, else the best
one. Each order starts from the previous order's solution plus one pole-zero pair at the
frequency of the largest residual. Everything is bounded by counts (orders, solver
evaluations).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

__all__ = ["ScalingFit", "fit_magnitude", "fit_system", "diag_system"]


@dataclass(frozen=True)
class ScalingFit:
    """:math:`D(s) = c \\prod (s + z_i) / (s + p_i)`; ``error`` is the weighted RMS of
    :math:`\\ln|D(j\\omega)| - \\ln d(\\omega)` on the fitted grid."""

    c: float
    zeros: tuple      # z_i > 0 (zeros at -z_i)
    poles: tuple      # p_i > 0 (poles at -p_i)
    error: float

    @property
    def order(self) -> int:
        return len(self.poles)

    def magnitude(self, omega) -> np.ndarray:
        """:math:`|D(j\\omega)|`."""
        w2 = np.asarray(omega, float) ** 2
        out = np.full(w2.shape, self.c)
        for z, p in zip(self.zeros, self.poles, strict=True):
            out = out * np.sqrt((w2 + z * z) / (w2 + p * p))
        return out


def _logmag(theta, w2, r):
    c0, lz, lp = theta[0], theta[1:1 + r], theta[1 + r:]
    z2, p2 = np.exp(2 * lz), np.exp(2 * lp)
    f = np.full(w2.shape, c0)
    J = np.zeros((w2.size, theta.size))
    J[:, 0] = 1.0
    for i in range(r):
        f = f + 0.5 * np.log(w2 + z2[i]) - 0.5 * np.log(w2 + p2[i])
        J[:, 1 + i] = z2[i] / (w2 + z2[i])
        J[:, 1 + r + i] = -p2[i] / (w2 + p2[i])
    return f, J


def _fit_order(theta0, w2, target, sw, r, bounds, max_nfev):
    def fun(t):
        return sw * (_logmag(t, w2, r)[0] - target)

    def jac(t):
        return sw[:, None] * _logmag(t, w2, r)[1]

    lo = np.r_[-np.inf, np.full(2 * r, bounds[0])]
    hi = np.r_[np.inf, np.full(2 * r, bounds[1])]
    t0 = np.clip(theta0, lo + 1e-9, hi - 1e-9)
    sol = least_squares(fun, t0, jac=jac, bounds=(lo, hi), max_nfev=max_nfev, method="trf")
    return sol.x, float(np.sqrt(np.mean(sol.fun ** 2)))


def fit_magnitude(omega, d, weight=None, *, max_order: int = 4, tol: float = 0.05,
                  max_nfev: int = 200) -> ScalingFit:
    """Fit ``d(omega) > 0`` by a stable minimum-phase biproper ``D(s)`` (module notes).

    ``weight`` (>= 0, one per frequency; default 1) weights the log-magnitude residuals;
    they are normalized to mean 1, so ``error`` is a weighted RMS in natural-log units
    (0.05: about 5 %).
    """
    w = np.asarray(omega, float).ravel()
    d = np.asarray(d, float).ravel()
    if w.size != d.size or w.size == 0 or np.any(~np.isfinite(d)) or np.any(d <= 0):
        raise ValueError("fit_magnitude: d must be positive and finite, one per frequency")
    wt = np.ones_like(w) if weight is None else np.maximum(np.asarray(weight, float), 0)
    wt = wt / max(float(wt.mean()), 1e-300)
    sw = np.sqrt(wt)
    target = np.log(d)
    w2 = w ** 2
    pos = w[w > 0]
    wlo, whi = (float(pos.min()), float(pos.max())) if pos.size else (1.0, 1.0)
    bounds = (np.log(wlo), np.log(whi) + np.log(10.0))
    c0 = float(np.sum(wt * target) / np.sum(wt))
    theta = np.array([c0])
    err = float(np.sqrt(np.mean(wt * (target - c0) ** 2)))
    best = (err, theta, 0)
    for r in range(1, max_order + 1):
        if best[0] <= tol:
            break
        f = _logmag(theta, w2, r - 1)[0]
        k = int(np.argmax(np.abs(sw * (target - f))))
        lw = np.log(max(w[k], wlo))
        up = target[k] > f[k]           # add gain there: zero below, pole above
        lz, lp = (lw - 0.3, lw + 0.3) if up else (lw + 0.3, lw - 0.3)
        th0 = np.r_[theta[0], theta[1:r], lz, theta[r:], lp]
        theta, err = _fit_order(th0, w2, target, sw, r, bounds, max_nfev)
        if err < best[0] * (1 - 1e-3):
            best = (err, theta, r)
    err, theta, r = best
    return ScalingFit(float(np.exp(theta[0])), tuple(np.exp(theta[1:1 + r]).tolist()),
                      tuple(np.exp(theta[1 + r:]).tolist()), float(err))


def fit_system(f: ScalingFit, inverse: bool = False):
    """(A, B, C, D) of ``D(s)`` (or of ``1/D(s)``): a series of first-order sections
    ``(s + z)/(s + p) = 1 + (z - p)/(s + p)``."""
    zs, ps, c = (f.poles, f.zeros, 1.0 / f.c) if inverse else (f.zeros, f.poles, f.c)
    r = len(ps)
    A = np.zeros((r, r))
    B = np.zeros((r, 1))
    C = np.zeros((1, r))
    # state i is driven by the output of sections 0..i-1
    for i, (z, p) in enumerate(zip(zs, ps, strict=True)):
        A[i, i] = -p
        B[i, 0] = 1.0
        for j in range(i):
            A[i, j] = zs[j] - ps[j]
        C[0, i] = z - p
    # y = u + sum_i (z_i - p_i) x_i, x_i' = -p_i x_i + u + sum_{j<i} (z_j - p_j) x_j
    return A, c * B, C, np.array([[c]])


def diag_system(systems):
    """Block-diagonal (A, B, C, D) of SISO systems."""
    import scipy.linalg as sla

    A = sla.block_diag(*[s[0] for s in systems]) if systems else np.zeros((0, 0))
    B = sla.block_diag(*[s[1] for s in systems])
    C = sla.block_diag(*[s[2] for s in systems])
    D = sla.block_diag(*[s[3] for s in systems])
    n = sum(s[0].shape[0] for s in systems)
    return (A.reshape(n, n), B.reshape(n, len(systems)), C.reshape(len(systems), n),
            D.reshape(len(systems), len(systems)))
