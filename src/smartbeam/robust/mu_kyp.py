r"""The frequency interval on which one set of D-G scalings certifies a mu upper bound.

A grid certifies :math:`\mu(M(j\omega)) \le \beta` at its points only, and a real-parameter
mu can peak between them (a spike, even a discontinuity). For constant D-G scalings
:math:`(D_\ell, D_r, G)` that certify :math:`\beta` at :math:`\omega_k` (the LMI of
:class:`~smartbeam.MuScalings`), the frequency-dependent matrix

.. math:: \Phi(\omega) = M(j\omega)^* D_\ell M(j\omega)
          + j\,(G M(j\omega) - M(j\omega)^* G^*) - \beta^2 D_r
          = \begin{bmatrix} M \\ I \end{bmatrix}^*
            \begin{bmatrix} D_\ell & -jG^* \\ jG & -\beta^2 D_r \end{bmatrix}
            \begin{bmatrix} M \\ I \end{bmatrix}

is continuous in :math:`\omega`, so it stays negative definite until one of its eigenvalues
crosses zero, where :math:`\det\Phi(j\omega) = 0`. With :math:`M(s) = C(sI - A)^{-1}B + D`
those frequencies are the imaginary eigenvalues :math:`s = j\omega` of the pencil
(Kalman-Yakubovich-Popov; Boyd & Balakrishnan's Hamiltonian test for the H-infinity norm is
the special case :math:`D_\ell = I`, :math:`G = 0`)

.. math:: \left(\begin{bmatrix} A & 0 & B \\ -Q & -A^* & -S \\ S^* & B^* & R\end{bmatrix},\;
          \begin{bmatrix} I & & \\ & I & \\ & & 0\end{bmatrix}\right),\qquad
          \begin{bmatrix} Q & S \\ S^* & R \end{bmatrix}
          = \begin{bmatrix} C & D \\ 0 & I \end{bmatrix}^* \Pi
            \begin{bmatrix} C & D \\ 0 & I \end{bmatrix},

so the interval around :math:`\omega_k` on which the scalings certify :math:`\beta` is computed,
not sampled (:func:`certified_interval`); :func:`~smartbeam.robust.mu_interval.certify_axis`
covers the axis with such intervals.

References
----------
Young, Newlin & Doyle, "mu analysis with real parametric uncertainty", CDC 1991; Ferreres &
Biannic, "Reliable computation of the robustness margin for uncertain systems", IJC (2001).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..systems._ss import as_arrays
from ..systems.freqresp import freqresp
from .mu import MuScalings

__all__ = ["certified_interval", "lmi_crossings"]

#: a pencil eigenvalue with |Re s| below this (relative to 1 + |s|) counts as a crossing
#: (generous on purpose: a spurious crossing only shortens an interval)
CROSSING_TOL = 1e-6
#: interior points checked numerically in every interval (a safety net behind the pencil)
CHECK_POINTS = 8
#: crossing accuracy = ACCURACY * eps * ||pencil||_1 * eigenvalue condition number (rad/s)
ACCURACY = 1e2
#: smallest window around a possible crossing (relative to 1 + omega)
WINDOW = 1e-9
#: most sub-windows :func:`_no_crossing_near` checks before it keeps a possible crossing
MAX_SPLITS = 256


def _pencil(s, sc: MuScalings, beta: float):
    """The KYP pencil of the LMI, built in the congruence-scaled frame of
    :func:`_negative_on` when both D are positive definite (same crossings; a nearly
    singular D, common at the D-G optimum, otherwise makes every eigenvalue near the axis
    ill-conditioned)."""
    A, B, C, D = s.A, s.B, s.C, s.D
    frame = _scaled_frame(s, sc)
    if frame is not None:
        B, C, D, G = frame.B, frame.C, frame.D, frame.G
        Dl, Dr = np.eye(C.shape[0]), np.eye(B.shape[1])
    else:
        G, Dl, Dr = sc.G, sc.D_left, sc.D_right
    nx, n = A.shape[0], B.shape[1]
    Pi = np.block([[Dl, -1j * G.conj().T], [1j * G, -beta**2 * Dr]])
    Cc = np.vstack([C, np.zeros((n, nx))])
    Dc = np.vstack([D, np.eye(n)])
    Cch, Dch = Cc.conj().T, Dc.conj().T       # complex in the scaled frame
    Q = Cch @ Pi @ Cc
    S = Cch @ Pi @ Dc
    R = Dch @ Pi @ Dc
    Z = np.zeros((nx, nx))
    big = np.block([[A, Z, B], [-Q, -A.conj().T, -S], [S.conj().T, B.conj().T, R]])
    E = np.zeros_like(big, dtype=float)
    E[:2 * nx, :2 * nx] = np.eye(2 * nx)
    return big, E, R


def _crossings(s, scalings: MuScalings, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """(possible crossing frequencies, the accuracy of each in rad/s).

    The accuracy of eigenvalue ``i`` is ``ACCURACY * eps * ||pencil|| * kappa_i`` with the
    eigenvalue condition number ``kappa_i = ||y|| ||x|| / |y^* E x|`` from its left and right
    eigenvectors (first-order perturbation theory); an eigenvalue whose real part is within
    that accuracy (or ``CROSSING_TOL``) of the axis counts as a possible crossing.
    """
    big, E, _ = _pencil(s, scalings, float(beta))
    lam, vl, vr = sla.eig(big, E, left=True, right=True)
    finite = np.isfinite(lam)
    lam, vl, vr = lam[finite], vl[:, finite], vr[:, finite]
    yEx = np.abs(np.einsum("ij,ik,kj->j", vl.conj(), E, vr))
    kappa = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0) / np.maximum(yEx, 1e-300)
    acc = ACCURACY * np.finfo(float).eps * float(np.linalg.norm(big, 1)) * kappa
    on_axis = np.abs(lam.real) <= np.maximum(CROSSING_TOL * (1.0 + np.abs(lam)), acc)
    w, a = np.abs(lam[on_axis].imag), acc[on_axis]
    order = np.argsort(w)
    return w[order], a[order]


def lmi_crossings(sys, scalings: MuScalings, beta: float) -> np.ndarray:
    r"""Frequencies :math:`\omega \ge 0` (rad/s, ascending) where :math:`\Phi(j\omega)` of the
    scalings at level ``beta`` is singular: the only places its inertia can change.

    Examples
    --------
    One full complex block (D-G scalings = identity): the crossings are where
    :math:`|M(j\omega)| = \beta`, for :math:`M = 1/(s + 1)` and :math:`\beta = 1/\sqrt 2`
    at 1 rad/s.

    >>> import numpy as np, smartbeam as sb
    >>> from smartbeam.robust.mu_interval import lmi_crossings
    >>> I = np.eye(1, dtype=complex)
    >>> sc = sb.MuScalings(I, I, np.zeros((1, 1), complex))
    >>> w = lmi_crossings(([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), sc, 2 ** -0.5)
    >>> np.round(w, 9).tolist()
    [1.0]
    """
    s = as_arrays(sys)
    if s.A.size == 0:
        return np.zeros(0)
    return np.unique(np.round(_crossings(s, scalings, beta)[0], 12))


def certified_interval(sys, scalings: MuScalings, beta: float, omega: float
                       ) -> tuple[float, float, float] | None:
    """``(low, high, tol)``: ``scalings`` certify ``mu <= beta`` on ``[low, high]`` around
    ``omega`` (``high`` may be ``inf``). Each end is a possible crossing moved inwards by its
    window (its first-order accuracy from the eigenvalue's condition number, at least
    ``WINDOW`` relative); ``tol`` is the largest window. None when the scalings do not
    certify ``omega`` itself, or when a possible crossing's window contains ``omega`` (the
    certificate is numerically unresolvable there: very large G scalings near a real-mu
    discontinuity). A possible crossing is discarded only when the LMI provably stays
    negative on its whole window (:func:`_no_crossing_near`).

    Between consecutive crossings (:func:`lmi_crossings`) the inertia of the LMI cannot
    change; ``CHECK_POINTS`` interior frequencies are also checked numerically, and the
    interval is cut at any that fails (a safety net for a crossing the eigenvalue solver
    misplaced).
    """
    s = as_arrays(sys)
    M = freqresp(s, [omega])[..., 0]
    if not np.all(np.isfinite(M)) or scalings.residual(M, beta) >= 0:
        return None
    w, win = np.zeros(0), np.zeros(0)
    if s.A.size:
        w, acc = _crossings(s, scalings, beta)
        # the window of each possible crossing: its accuracy, at least WINDOW relative
        win = np.maximum(acc, WINDOW * (1.0 + w))
        keep = np.array([not _no_crossing_near(s, scalings, beta, x, d)
                         for x, d in zip(w, win, strict=True)], dtype=bool)
        w, win = w[keep], win[keep]
    if np.any(np.abs(w - omega) <= win):
        return None
    lo_ends, hi_ends = (w + win)[w < omega], (w - win)[w > omega]
    low = float(lo_ends.max()) if lo_ends.size else 0.0
    high = float(hi_ends.min()) if hi_ends.size else np.inf
    tol = float(win.max()) if win.size else 0.0
    if not (low < omega or low == omega == 0.0) or not omega < high:
        return None
    if high == np.inf:
        R = _lmi_at_infinity(s, scalings, beta)
        if R >= 0:        # the LMI tends to a singular/indefinite limit: stop short of inf
            high = max(2.0 * omega, 1.0) * 1e6
    # numeric safety net on interior points (log-spaced)
    lo_c = max(low, omega * 1e-6, 1e-12)
    hi_c = min(high, max(omega, 1.0) * 1e6)
    pts = np.geomspace(lo_c, hi_c, CHECK_POINTS + 2)[1:-1]
    G = freqresp(s, pts)
    for k, x in enumerate(pts):
        if scalings.residual(G[..., k], beta) >= 0:
            if x > omega:
                high = min(high, float(x))
            else:
                low = max(low, float(x))
    return low, high, tol


def _no_crossing_near(s, sc: MuScalings, beta: float, x: float, tol: float) -> bool:
    r"""Whether the LMI provably stays negative definite on :math:`[x - tol, x + tol]`.

    A pencil eigenvalue at :math:`jx` can be spurious (an uncontrollable or unobservable
    mode of the realization, e.g. a pole-zero pair at :math:`s = 0`, or an ill-conditioned
    pair next to the axis). It is dropped when every piece of the window passes
    :func:`_negative_on`: the window is halved where the bound is too coarse, up to
    :data:`MAX_SPLITS` pieces (a count, so the answer does not depend on the machine).
    """
    frame = _scaled_frame(s, sc)
    if frame is None:
        return False
    pieces, checked = [(float(x), float(tol))], 0
    while pieces:
        c, h = pieces.pop()
        checked += 1
        if checked > MAX_SPLITS:
            return False
        verdict = _negative_on(s, sc, frame, beta, c, h)
        if verdict is None:            # positive (or not definite) at c: a real crossing
            return False
        if not verdict:
            pieces += [(c - 0.5 * h, 0.5 * h), (c + 0.5 * h, 0.5 * h)]
    return True


def _negative_on(s, sc: MuScalings, frame, beta: float, x: float, tol: float
                 ) -> bool | None:
    r"""True if the LMI is provably negative definite on :math:`[x - tol, x + tol]`; False
    if the bound is too coarse to tell; None if it is not negative at ``x`` itself.

    In the scaled frame :math:`\hat M = D_\ell^{1/2} M D_r^{-1/2}`,
    :math:`\hat G = D_r^{-1/2} G D_\ell^{-1/2}` the LMI is
    :math:`\Psi = \hat M^*\hat M + j(\hat G\hat M - \hat M^*\hat G^*) - \beta^2 I`
    (congruent to :math:`\Phi`; ``frame`` from :func:`_scaled_frame`), whose largest
    eigenvalue at ``x`` is ``lam``. With the
    resolvent :math:`R(x) = (jxI - A)^{-1}`, :math:`\hat M' = -j\hat C R^2\hat B` and
    :math:`\|R(x')\| \le \|R(x)\|/(1 - h\|R(x)\|)` for :math:`|x' - x| \le h`, so on the
    window :math:`\|\hat M'\| \le d_1 = \|\hat C R\|\|R\hat B\| f^2` and
    :math:`\|\hat G\hat M'\| \le \|\hat G\hat C R\|\|R\hat B\| f^2`,
    :math:`f = 1/(1 - h\|R\|)`; ``lam`` plus ``tol`` times the resulting bound of
    :math:`\|d\Psi/d\omega\|` (plus round-off) must be negative.
    """
    M = freqresp(s, [x])[..., 0]
    lam = sc.residual(M, beta)
    if not lam < 0:
        return None
    Rx = np.linalg.inv(1j * x * np.eye(s.A.shape[0]) - s.A)
    nrm = np.linalg.norm
    r = nrm(Rx, 2)
    if tol * r >= 0.5:
        return False
    f2 = 1.0 / (1.0 - tol * r) ** 2
    CR = frame.C @ Rx
    rb = nrm(Rx @ frame.B, 2)
    d1 = nrm(CR, 2) * rb * f2
    gd = nrm(frame.G @ CR, 2) * rb * f2
    n0 = nrm(frame.L @ M @ frame.Ri, 2) + tol * d1
    # round-off of lambda_max itself (a true crossing computes as +-err, never "negative")
    err = (1e3 * np.finfo(float).eps * (n0**2 + 2 * nrm(frame.G, 2) * n0 + beta**2)
           + 1e-9 * beta**2)
    if not lam + err < 0:           # zero to round-off at x: no smaller window can help
        return None
    return bool(lam + 2.0 * tol * (n0 * d1 + gd) + err < 0)


@dataclass(frozen=True, eq=False)
class _Frame:
    """The system and G in the congruence-scaled frame: B D_r^{-1/2}, D_l^{1/2} C,
    D_l^{1/2} D D_r^{-1/2}, D_r^{-1/2} G D_l^{-1/2}, and the two half powers."""

    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    G: np.ndarray
    L: np.ndarray        # D_left^{1/2}
    Ri: np.ndarray       # D_right^{-1/2}


def _scaled_frame(s, sc: MuScalings) -> _Frame | None:
    """The scaled frame of ``sc``, or None if a D is not positive definite."""
    roots = []
    for D in (sc.D_left, sc.D_right):
        w, V = np.linalg.eigh(0.5 * (D + D.conj().T))
        if not w[0] > 0:
            return None
        roots.append((V, w))
    (Vl, wl), (Vr, wr) = roots
    L, Li = (Vl * np.sqrt(wl)) @ Vl.conj().T, (Vl / np.sqrt(wl)) @ Vl.conj().T
    Ri = (Vr / np.sqrt(wr)) @ Vr.conj().T
    return _Frame(s.B @ Ri, L @ s.C, L @ s.D @ Ri, Ri @ sc.G @ Li, L, Ri)


def _lmi_at_infinity(s, sc: MuScalings, beta: float) -> float:
    return sc.residual(s.D.astype(complex), beta)
