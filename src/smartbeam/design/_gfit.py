r"""Rational fits of the G scalings of D-G-K iteration, and their stable realization.

For a real scalar the pointwise D-G certificate gives :math:`h(\omega) = g(\omega)/d(\omega)`
(the LMI's G entry over its D entry; odd in :math:`\omega` for a real-rational loop). It is
fitted as :math:`h(\omega) = 2\,\mathrm{Im}\,\Gamma(j\omega)` with a stable, strictly proper
real-rational :math:`\Gamma = n/a` (real poles and complex pole pairs, so a sharp G at a
lightly damped mode can be followed). Then

.. math:: H(s) = \Gamma(s) - \Gamma(-s), \qquad H(j\omega) = j\,h(\omega),

is para-skew-Hermitian with poles at the poles of :math:`\Gamma` and their mirror images;
it cannot enter a plant. The all-pass :math:`\psi(s) = a(-s)/a(s)` makes

.. math:: \psi H = \frac{a(-s)\,n(s) - a(s)\,n(-s)}{a(s)^2}

stable (its zeros cancel H's right half-plane poles), and :math:`|\psi(j\omega)| = 1` leaves
every norm unchanged. :func:`skew_system` realizes the 1 x 2 stable system
:math:`\psi\,[1,\ -H]` (2r states for r poles of :math:`\Gamma`).

The fit is variable projection: for given poles the residues are a weighted linear least
squares; the poles (log frequency, and damping of the pairs) are optimized by
:func:`scipy.optimize.least_squares` (bounded evaluations). Residuals are in units of the K
step's level ``beta``, weighted by the mu weights (plus a floor of 0.05 of their mean) and
by :math:`(1 + h^2/\beta^2)^{-1/2}`
(the slope of asinh: absolute accuracy where :math:`|h| < \beta`, relative accuracy where
:math:`|h| \gg \beta`, which is what the input-side factor
:math:`(1 + h^2/\beta^2)^{-1/2}` needs).
The order is the smallest ``r <= max_order`` (over the real/complex splits of r) whose
weighted RMS error is below ``tol``, else the best; ``r = 0`` (G = 0) when h is negligible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ._dfit import section_system, series

__all__ = ["GFit", "fit_odd", "skew_system"]

_FLOOR = 0.05       # weight floor (relative to the mean): no wild G where mu is small
_ZMIN, _ZMAX = 0.01, 0.995     # damping range of the pole pairs (psi's zeros mirror them)


@dataclass(frozen=True)
class GFit:
    r""":math:`h(\omega) = 2\,\mathrm{Im}\,\Gamma(j\omega)`,
    :math:`\Gamma(s) = \sum_k \rho_k / (s - \lambda_k)` over ``poles`` (every pole listed,
    complex ones with their conjugates, residues conjugate too); ``error`` is the weighted
    RMS of :math:`(h_\mathrm{fit} - h)/\beta` on the fitted grid."""

    poles: tuple      # complex, Re < 0
    residues: tuple   # complex
    error: float

    @property
    def order(self) -> int:
        return len(self.poles)

    def value(self, omega) -> np.ndarray:
        """:math:`h(\\omega)` (odd in omega)."""
        jw = 1j * np.asarray(omega, float)
        g = np.zeros(jw.shape, complex)
        for lam, rho in zip(self.poles, self.residues, strict=True):
            g = g + rho / (jw - lam)
        return 2 * g.imag


def _poles(x, nr, npair):
    """Poles from parameters: nr log-frequencies of real poles, then per pair
    (log natural frequency, damping)."""
    lam = [-np.exp(v) for v in x[:nr]]
    for k in range(npair):
        wn, z = np.exp(x[nr + 2 * k]), x[nr + 2 * k + 1]
        lam.append(complex(-z * wn, wn * np.sqrt(1 - z * z)))
    return lam


def _basis(w, x, nr, npair):
    """Columns of h for unit (real) coefficients: one per real pole, two per pair."""
    jw = 1j * w
    lam = _poles(x, nr, npair)
    cols = [2 * (1.0 / (jw - lam[k])).imag for k in range(nr)]
    for k in range(npair):
        lm = lam[nr + k]
        a, b = 1.0 / (jw - lm), 1.0 / (jw - np.conj(lm))
        cols.append(2 * (a + b).imag)
        cols.append(2 * (1j * a - 1j * b).imag)
    return np.column_stack(cols) if cols else np.zeros((w.size, 0))


def _solve(w, x, nr, npair, target, sw):
    B = _basis(w, x, nr, npair) * sw[:, None]
    c, *_ = np.linalg.lstsq(B, sw * target, rcond=None)
    return c, sw * (_basis(w, x, nr, npair) @ c - target)


def _gfit(x, c, nr, npair, beta, err) -> GFit:
    lam = _poles(x, nr, npair)
    poles, res = [complex(v) for v in lam[:nr]], [complex(v) for v in beta * c[:nr]]
    for k in range(npair):
        lm = lam[nr + k]
        rho = beta * complex(c[nr + 2 * k], c[nr + 2 * k + 1])
        poles += [lm, np.conj(lm)]
        res += [rho, np.conj(rho)]
    return GFit(tuple(poles), tuple(res), float(err))


def fit_odd(omega, h, weight, beta: float, *, max_order: int = 2, tol: float = 0.01,
            max_nfev: int = 100) -> GFit:
    """Fit the odd function ``h`` (given on ``omega``; omega = 0 is ignored) by
    :class:`GFit` (module notes)."""
    from scipy.optimize import least_squares  # here: as in _dfit (import cost)

    w = np.asarray(omega, float).ravel()
    keep = w > 0                     # h(0) is not constrained by oddness: not fitted
    w = w[keep]
    target = np.asarray(h, float).ravel()[keep] / beta
    wt = np.maximum(np.asarray(weight, float).ravel()[keep], 0)
    wt = wt / max(float(wt.mean()), 1e-300) + _FLOOR
    sw = np.sqrt(wt / (1.0 + target ** 2))
    lo, hi = np.log(w.min()) - np.log(10.0), np.log(w.max()) + np.log(10.0)
    best = (float(np.sqrt(np.mean((sw * target) ** 2))), np.zeros(0), np.zeros(0), 0, 0)
    starts = {(0, 0): np.zeros(0)}
    for r in range(1, max_order + 1):
        if best[0] <= tol:
            break
        for npair in range(r // 2 + 1):
            nr = r - 2 * npair
            prev = starts.get((nr - 1, npair)) if nr >= 1 else starts.get((nr, npair - 1))
            if prev is None:
                continue
            pn, pp = (nr - 1, npair) if nr >= 1 else (nr, npair - 1)
            _, res = _solve(w, prev, pn, pp, target, sw)
            lk = np.log(w[int(np.argmax(np.abs(res)))])
            xr, xp = list(prev[:pn]), list(prev[pn:])
            if nr > pn:
                xr.append(lk)
            else:
                xp += [lk, 0.05]
            x0 = np.array(xr + xp)
            lb = np.array([lo] * nr + [lo, _ZMIN] * npair)
            ub = np.array([hi] * nr + [hi, _ZMAX] * npair)
            x0 = np.clip(x0, lb + 1e-9, ub - 1e-9)
            sol = least_squares(lambda x, nr=nr, npair=npair: _solve(
                w, x, nr, npair, target, sw)[1], x0, bounds=(lb, ub), max_nfev=max_nfev,
                method="trf")
            starts[(nr, npair)] = sol.x
            err = float(np.sqrt(np.mean(sol.fun ** 2)))
            if err < best[0] * (1 - 1e-3):
                best = (err, sol.x.copy(), _solve(w, sol.x, nr, npair, target, sw)[0],
                        nr, npair)
    err, x, c, nr, npair = best
    return _gfit(x, c, nr, npair, beta, err)


def _modal(lam, cols):
    """Real modal realization (A, B) of x' = diag(poles) x + 1 w and the real output rows for
    each list of residues in ``cols`` (a pair lambda, conj(lambda) becomes the 2 x 2 block
    [[Re, -Im], [Im, Re]] on (Re x, Im x), output 2 Re(rho x))."""
    A, B, C = [], [], [[] for _ in cols]
    k = 0
    while k < len(lam):
        lm = lam[k]
        if abs(lm.imag) > 0:
            A.append(np.array([[lm.real, -abs(lm.imag)], [abs(lm.imag), lm.real]]))
            B.append(np.array([1.0, 0.0]))
            for c, res in zip(C, cols, strict=True):
                rho = res[k] if lm.imag > 0 else np.conj(res[k])
                c += [2 * rho.real, -2 * rho.imag]
            k += 2
        else:
            A.append(np.array([[lm.real]]))
            B.append(np.array([1.0]))
            for c, res in zip(C, cols, strict=True):
                c.append(res[k].real)
            k += 1
    return sla.block_diag(*A), np.concatenate(B)[:, None], [np.array([c]) for c in C]


def _allpass(lam):
    """psi(s) = prod over poles of (-s - conj(lambda))/(s - lambda) as a cascade of
    first-order (p - s)/(s + p) and second-order sections."""
    sys = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)))
    for lm in lam:
        if lm.imag < 0:
            continue
        if lm.imag > 0:
            wn, z = abs(lm), -lm.real / abs(lm)
            sec = section_system(wn, -z, wn, z)
        else:
            p = -lm.real
            sec = (np.array([[-p]]), np.array([[1.0]]), np.array([[2 * p]]), -np.ones((1, 1)))
        sys = series(sys, sec)
    return sys


def skew_system(g: GFit):
    r"""(A, B, C, D) of the stable 1 x 2 system :math:`\psi(s)\,[1,\ -H(s)]` (module notes).

    With :math:`H = \Gamma(s) - \Gamma(-s)`:
    :math:`\psi [1, -H] = [\psi,\ -\psi\Gamma + n(-s)/a(s)]`, realized on 2r states:
    a real modal realization x of the poles driven by w (its outputs :math:`\Gamma w` and
    :math:`n(-s)/a(s)\, w`, whose residues at the poles are
    :math:`a(-\lambda_k)\Gamma(-\lambda_k)/a'(\lambda_k)`, distinct poles), and the all-pass
    :math:`\psi` (a cascade of first- and second-order sections) on
    :math:`z - \Gamma w`.
    """
    r = g.order
    if r == 0:
        return (np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.array([[1.0, 0.0]]))
    lam = np.asarray(g.poles, complex)
    rho = np.asarray(g.residues, complex)
    res2 = np.zeros(r, complex)
    for k in range(r):
        gm = np.sum(rho / (-lam[k] - lam))
        res2[k] = np.prod(-lam[k] - lam) * gm / np.prod(np.delete(lam[k] - lam, k))
    Ax, Bx, (Cg, Cn) = _modal(list(lam), [rho, res2])
    Ap, Bp, Cp, Dp = _allpass(list(lam))
    nx, npp = Ax.shape[0], Ap.shape[0]
    # states [x; xp]; inputs [z, w]; e = z - Cg x; y = Cp xp + Dp e + Cn x
    A = np.block([[Ax, np.zeros((nx, npp))], [-Bp @ Cg, Ap]])
    B = np.block([[np.zeros((nx, 1)), Bx], [Bp, np.zeros((npp, 1))]])
    C = np.hstack([-Dp @ Cg + Cn, Cp])
    D = np.hstack([Dp, np.zeros((1, 1))])
    return A, B, C, D
