r"""Stable, minimum-phase rational fits of D-scaling magnitudes (the D step of D-K iteration).

A scaling :math:`d(\omega) > 0` given on a frequency grid is fitted by

.. math:: D(s) = c \prod_{i=1}^{r} \frac{s + z_i}{s + p_i}, \qquad c, z_i, p_i > 0,

stable and minimum phase by construction (real poles and zeros in the open left half-plane,
parameterized by their logarithms), biproper, so :math:`D^{-1}` is stable too. The fit
minimizes the weighted least-squares error of :math:`\log|D(j\omega)| - \log d(\omega)`
(bounded Levenberg-Marquardt, :func:`~smartbeam.design._lsq.bounded_lm`, analytic Jacobian;
on the distillation's 70 fits the same errors as scipy's trust-region-reflective
``least_squares`` to 1e-6, in a sixth of the time); the
weights emphasize the frequencies where mu is large. The order is chosen automatically:
the smallest ``r <= max_order`` whose weighted RMS log error is below ``tol``, else the best
one. Each order starts from the previous order's solution plus one pole-zero pair at the
frequency of the largest residual. Everything is bounded by counts (orders, solver
evaluations).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._lsq import bounded_lm

__all__ = ["ScalingFit", "fit_magnitude", "fit_system", "diag_system", "series",
           "section_system"]


@dataclass(frozen=True)
class ScalingFit:
    """:math:`D(s) = c \\prod (s + z_i) / (s + p_i)`; ``error`` is the weighted RMS of
    :math:`\\ln|D(j\\omega)| - \\ln d(\\omega)` on the fitted grid."""

    c: float
    zeros: tuple      # z_i > 0 (zeros at -z_i)
    poles: tuple      # p_i > 0 (poles at -p_i)
    error: float
    sections: tuple = ()   # (w_z, zeta_z, w_p, zeta_p): second-order factors (D-G-K fits)

    @property
    def order(self) -> int:
        return len(self.poles) + 2 * len(self.sections)

    def magnitude(self, omega) -> np.ndarray:
        """:math:`|D(j\\omega)|`."""
        w2 = np.asarray(omega, float) ** 2
        out = np.full(w2.shape, self.c)
        for z, p in zip(self.zeros, self.poles, strict=True):
            out = out * np.sqrt((w2 + z * z) / (w2 + p * p))
        for wz, zz, wp, zp in self.sections:
            out = out * np.sqrt(((wz * wz - w2) ** 2 + 4 * zz * zz * wz * wz * w2)
                                / ((wp * wp - w2) ** 2 + 4 * zp * zp * wp * wp * w2))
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
    def fun_jac(t):
        f, J = _logmag(t, w2, r)
        return sw * (f - target), sw[:, None] * J

    lo = np.r_[-np.inf, np.full(2 * r, bounds[0])]
    hi = np.r_[np.inf, np.full(2 * r, bounds[1])]
    t0 = np.clip(theta0, lo + 1e-9, hi - 1e-9)
    sol = bounded_lm(fun_jac, t0, lo, hi, max_nfev=max_nfev)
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


def section_system(wz, zz, wp, zp):
    """(s^2 + 2 zz wz s + wz^2) / (s^2 + 2 zp wp s + wp^2) = 1 + (a1 s + a0) / den, with
    the states scaled by wp."""
    a1, a0 = 2 * zz * wz - 2 * zp * wp, wz * wz - wp * wp
    A = np.array([[0.0, wp], [-wp, -2 * zp * wp]])
    return A, np.array([[0.0], [1.0]]), np.array([[a0 / wp, a1]]), np.array([[1.0]])


def series(G1, G2):
    """y = G2(G1(u)) as (A, B, C, D)."""
    A1, B1, C1, D1 = G1
    A2, B2, C2, D2 = G2
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.block([[A1, np.zeros((n1, n2))], [B2 @ C1, A2]])
    return A, np.vstack([B1, B2 @ D1]), np.hstack([D2 @ C1, C2]), D2 @ D1


def fit_system(f: ScalingFit, inverse: bool = False):
    """(A, B, C, D) of ``D(s)`` (or of ``1/D(s)``): a series of first-order sections
    ``(s + z)/(s + p) = 1 + (z - p)/(s + p)``, then the second-order ones."""
    if f.sections:
        base = fit_system(ScalingFit(f.c, f.zeros, f.poles, f.error), inverse)
        for wz, zz, wp, zp in f.sections:
            sec = (wp, zp, wz, zz) if inverse else (wz, zz, wp, zp)
            base = series(base, section_system(*sec))
        return base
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


_FLOOR = 0.05     # weight floor of the section fits (relative to the mean weight)
_ZETA_MIN = 0.01  # smallest damping of a section's zeros and poles


def _log_section_mag(x, w2, r, ns):
    """ln|D| for the parameter vector [ln c, ln z (r), ln p (r), per section
    (ln wz, ln zz, ln wp, ln zp)]."""
    f = np.full(w2.shape, x[0])
    for i in range(r):
        f = f + 0.5 * np.log(w2 + np.exp(2 * x[1 + i])) - 0.5 * np.log(
            w2 + np.exp(2 * x[1 + r + i]))
    for k in range(ns):
        wz, zz, wp, zp = np.exp(x[1 + 2 * r + 4 * k: 5 + 2 * r + 4 * k])
        f = f + 0.5 * np.log((wz * wz - w2) ** 2 + 4 * zz * zz * wz * wz * w2) - 0.5 * np.log(
            (wp * wp - w2) ** 2 + 4 * zp * zp * wp * wp * w2)
    return f


def fit_magnitude_sections(omega, d, weight, base: ScalingFit, *, max_sections: int = 2,
                           tol: float = 0.05, max_nfev: int = 200) -> ScalingFit:
    """:func:`fit_magnitude`'s result ``base`` refined with up to ``max_sections``
    second-order factors :math:`(s^2 + 2\\zeta_z w_z s + w_z^2)/(s^2 + 2\\zeta_p w_p s +
    w_p^2)` (complex zeros and poles, damping in [0.01, 1], so every zero and pole lies at
    or above the grid's lowest frequency and the fit stays bounded off the grid; stable,
    minimum phase, and
    no zero close to the axis, which would make the K step's Riccati equations singular; the
    weights get a floor of 0.05 of their mean), each
    started at the largest residual as a notch or a peak, all parameters optimized jointly
    (bounded evaluations). Used by D-G-K, whose D scalings dip sharply at lightly damped
    modes; the result is ``base`` unless the error drops below 0.999 of it."""
    from scipy.optimize import least_squares  # here: a module-level import would cost
    # every process that unpickles a worst-case gain (wcgain imports this module) ~0.2 s

    w = np.asarray(omega, float).ravel()
    target = np.log(np.asarray(d, float).ravel())
    wt = np.maximum(np.asarray(weight, float), 0)
    wt = wt / max(float(wt.mean()), 1e-300)
    # a floor on the weights: lightly damped sections must not run wild where mu is small
    sw = np.sqrt(wt + _FLOOR)
    w2 = w ** 2
    pos = w[w > 0]
    flo, fhi = np.log(float(pos.min())), np.log(float(pos.max())) + np.log(10.0)
    r = base.order
    x = np.r_[np.log(base.c), np.log(base.zeros), np.log(base.poles)]
    best = base
    for ns in range(1, max_sections + 1):
        if best.error <= tol:
            break
        res = target - _log_section_mag(x, w2, r, ns - 1)
        k = int(np.argmax(np.abs(sw * res)))
        lw = np.log(max(w[k], float(pos.min())))
        zp = 0.3
        zz = float(np.clip(zp * np.exp(res[k]), 2 * _ZETA_MIN, 0.99))
        x0 = np.r_[x, lw, np.log(zz), lw, np.log(zp)]
        lb = np.r_[-np.inf, np.full(2 * r, flo), np.tile([flo, np.log(_ZETA_MIN)] * 2, ns)]
        ub = np.r_[np.inf, np.full(2 * r, fhi), np.tile([fhi, 0.0] * 2, ns)]
        x0 = np.clip(x0, lb + 1e-9, ub - 1e-9)
        sol = least_squares(lambda v, ns=ns: sw * (_log_section_mag(v, w2, r, ns) - target),
                            x0, bounds=(lb, ub), max_nfev=max_nfev, method="trf")
        x = sol.x
        err = float(np.sqrt(np.mean(sol.fun ** 2)))
        if err < best.error * (1 - 1e-3):
            secs = tuple(tuple(np.exp(x[1 + 2 * r + 4 * i: 5 + 2 * r + 4 * i]).tolist())
                         for i in range(ns))
            best = ScalingFit(float(np.exp(x[0])), tuple(np.exp(x[1:1 + r]).tolist()),
                              tuple(np.exp(x[1 + r:1 + 2 * r]).tolist()), err, secs)
    return best
