r"""mu upper bounds certified on whole frequency intervals, and on the whole axis.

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
not sampled. :func:`certify_axis` covers :math:`[0, \infty]` with such intervals, new scalings
where one ends, raising the level when a point needs it; the result says ``guaranteed`` only
when the cover is complete.

References
----------
Young, Newlin & Doyle, "mu analysis with real parametric uncertainty", CDC 1991; Ferreres &
Biannic, "Reliable computation of the robustness margin for uncertain systems", IJC (2001)
and Roos & Biannic's SMART library (interval certificates); MATLAB ``robstab`` (R2016b+).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .._threads import with_blas_threads
from ..errors import AssumptionError, ConfigError
from ..systems._ss import as_arrays
from ..systems.blocks import as_structure
from ..systems.closed_loop import max_real
from ..systems.freqresp import freqresp
from ._search import golden_max
from .mu import MuBounds, MuScalings, solve

__all__ = ["IntervalCertificate", "AxisCertificate", "certified_interval", "lmi_crossings",
           "certify_axis"]

#: a pencil eigenvalue with |Re s| below this (relative to 1 + |s|) counts as a crossing
#: (generous on purpose: a spurious crossing only shortens an interval)
CROSSING_TOL = 1e-6
#: interior points checked numerically in every interval (a safety net behind the pencil)
CHECK_POINTS = 8
#: crossing accuracy = ACCURACY * eps * ||pencil||_1 * eigenvalue condition number (rad/s)
ACCURACY = 1e2
#: smallest window around a possible crossing (relative to 1 + omega)
WINDOW = 1e-9
#: each point's scalings are optimized only until they certify TARGET * level
TARGET = 0.7
#: factors tried on G, smallest first (see _moderate)
G_SHRINK = (0.0, 1e-4, 1e-3, 1e-2, 0.1, 0.3)
#: identity fractions mixed into D, largest first (see _moderate)
D_MIX = (0.3, 0.1, 1e-2, 1e-3, 1e-4)
#: margin kept by a shrunk G (relative to level**2)
MARGIN = 1e-3
#: most sub-windows :func:`_no_crossing_near` checks before it keeps a possible crossing
MAX_SPLITS = 256


@dataclass(frozen=True, eq=False)
class IntervalCertificate:
    """The scalings computed at ``omega`` certify ``mu <= level`` on ``[low, high]``."""

    low: float
    high: float
    omega: float
    level: float
    scalings: MuScalings


@dataclass(frozen=True, eq=False)
class AxisCertificate:
    """Cover of the frequency axis by interval certificates.

    ``guaranteed``: ``mu(M(j omega)) <= level`` for every ``omega`` in ``[0, inf]`` (then
    ``intervals`` cover it); otherwise ``reason`` says why the cover is incomplete and
    ``covered`` how far it got (rad/s).
    """

    level: float
    guaranteed: bool
    intervals: tuple
    covered: float
    reason: str
    evaluations: int
    elapsed: float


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


def _response(s, omega: float) -> np.ndarray:
    return s.D.astype(complex) if not np.isfinite(omega) else freqresp(s, [omega])[..., 0]


def _bounds_at(M, structure, warm, rtol: float, target: float = 0.0) -> MuBounds:
    return solve(M, structure, lower=False, warm_start=warm, rtol=rtol, full=False,
                 target=target, centered=True)


def _interval_at(s, structure, omega: float, beta: float, warm, rtol: float):
    """(bounds, interval or None) at ``omega``. Scalings optimized only until they certify
    a little below ``beta`` keep G moderate (long, well-conditioned intervals); tried in
    turn: from the balanced start to 0.95 ``beta``, then to ``TARGET * beta`` from the
    previous point's and from the balanced start, and the fully optimized scalings last."""
    M = _response(s, omega)
    attempts = [(None, 0.95 * beta), (warm, TARGET * beta), (None, TARGET * beta),
                (warm, 0.0)]
    b = None
    for k, (w, target) in enumerate(attempts):
        if (w, target) in attempts[:k]:      # without a warm start two attempts coincide
            continue
        b = _bounds_at(M, structure, w, rtol, target)
        if b.upper < beta:
            sc = _moderate(b.scalings, M, beta)
            iv = certified_interval(s, sc, beta, omega)
            if iv is not None:
                return _with_scalings(b, sc), iv
    return b, None


def _moderate(sc: MuScalings, M: np.ndarray, beta: float) -> MuScalings:
    """Scalings with G scaled down, then D mixed with the identity, as far as the LMI at
    ``M`` keeps a margin of ``MARGIN * beta**2`` (generalized eigenvalue against
    ``D_right``): G grows without bound near a real-mu discontinuity, and a smaller G gives
    a longer, better-conditioned interval."""
    if np.any(sc.G):
        for t in G_SHRINK:
            cand = MuScalings(sc.D_left, sc.D_right, t * sc.G)
            if cand.residual(M, beta) <= -MARGIN * beta**2:
                sc = cand
                break
    # and D away from singular (degenerate corners of the D-G optimum): D + t I commutes
    # with every block; the largest t that keeps the margin
    scale = float(np.max(np.abs(np.diag(sc.D_right))))
    for t in D_MIX:
        cand = MuScalings(sc.D_left + t * scale * np.eye(sc.D_left.shape[0]),
                          sc.D_right + t * scale * np.eye(sc.D_right.shape[0]), sc.G)
        if cand.residual(M, beta) <= -MARGIN * beta**2:
            return cand
    return sc


def _with_scalings(b: MuBounds, sc: MuScalings) -> MuBounds:
    if sc is b.scalings:
        return b
    return dataclasses.replace(b, scalings=sc)


def _local_peak(s, structure, omega: float, warm, rtol: float, iters: int = 24):
    """(largest upper bound found, solves) on the way up from ``omega``: doubling steps to
    the right until the bound decreases, then a golden-section search of the bracket."""
    seen = [warm.upper]

    def f(x):
        seen.append(_bounds_at(_response(s, x), structure, warm, rtol).upper)
        return (seen[-1],)

    h = max(1e-4 * omega, 1e-6)
    xs = [omega]
    for _ in range(60):
        xs.append(xs[-1] + h)
        f(xs[-1])
        if seen[-1] < seen[-2]:
            break
        h *= 2.0
    if len(xs) >= 3:
        golden_max(f, xs[-3], xs[-1], iters)
    return max(seen), len(seen) - 1


@with_blas_threads
def certify_axis(sys, blocks, level: float, *, rtol: float = 1e-3,
                 max_intervals: int = 2000, max_time: float = 600.0) -> AxisCertificate:
    r"""Certify :math:`\mu(M(j\omega)) \le \beta` on the whole axis :math:`[0, \infty]`.

    Starting at :math:`\omega = 0`: the D-G upper bound at the current frequency gives
    scalings, :func:`certified_interval` the interval they certify, and the next frequency
    is the interval's end. Where the upper bound at a point exceeds the level, the level is
    raised to that bound times ``1 + rtol`` (intervals certified at a lower level stay
    certified at a higher one). Bounded by ``max_intervals`` (a count: the answer does not
    depend on the machine's load) and by ``max_time`` (a safety net that ends the cover with
    ``guaranteed=False``, never a different level).

    Parameters
    ----------
    sys : control.StateSpace or (A, B, C, D)
        Stable; its frequency response is the matrix of ``blocks``.
    blocks : block structure
        As for :func:`~smartbeam.mussv`.
    level : float
        Starting level (e.g. the largest upper bound of a grid sweep).
    rtol : float
        Relative accuracy of each upper-bound solve and of a raised level.

    Returns
    -------
    AxisCertificate

    Examples
    --------
    >>> import numpy as np, smartbeam as sb
    >>> from smartbeam.robust.mu_interval import certify_axis

    One full block on a lightly damped mode (zeta = 0.01): mu = |M| peaks at 50.0025 at
    0.9999 rad/s. Started below it, the cover raises the level past the peak (each raise
    adds ``rtol``) and certifies it on the whole axis:

    >>> A = np.array([[0.0, 1.0], [-1.0, -0.02]])
    >>> c = certify_axis((A, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]), [sb.ComplexFull(1, 1)],
    ...                  level=40.0)
    >>> c.guaranteed, round(c.level, 1), len(c.intervals)
    (True, 50.1, 3)
    """
    t0 = time.monotonic()
    s = as_arrays(sys)
    structure = as_structure(blocks)
    if max_real(s.A) >= 0:
        raise AssumptionError("certify_axis needs a stable system: mu over frequency bounds "
                              "robustness only around a nominally stable loop")
    if not (np.isfinite(level) and level > 0):
        raise ConfigError("level", level, "must be a positive finite number")
    beta = float(level)
    omega, warm, intervals, evals = 0.0, None, [], 0
    reason = ""
    while len(intervals) < max_intervals:
        if time.monotonic() - t0 > max_time:
            reason = f"time limit of {max_time} s reached"
            break
        b, iv = _interval_at(s, structure, omega, beta, warm, rtol)
        evals += 1
        if iv is None and b.upper >= beta / (1 + 0.1 * rtol):
            # the level must rise: to just above the local peak of the upper bound (to the
            # right: everything left of omega is certified at the current level)
            peak, n = _local_peak(s, structure, omega, b, rtol)
            evals += n
            beta = max(beta, peak) * (1 + rtol)
            b, iv = _interval_at(s, structure, omega, beta, b, rtol)
        warm = b
        if iv is None:
            reason = (f"the certificate is numerically unresolvable at {omega:.9g} rad/s "
                      f"(level {beta:.6g}): mu is likely discontinuous there (a narrow "
                      "real-parameter peak); a lower bound at that frequency or a higher "
                      "level settles it")
            break
        low, high, _ = iv
        if intervals and low > intervals[-1].high:
            reason = f"gap between certified intervals at {omega:.9g} rad/s"
            break
        intervals.append(IntervalCertificate(low, high, omega, beta, b.scalings))
        if high == np.inf:
            break
        if high <= omega:
            reason = (f"intervals shrink to a point at {omega:.9g} rad/s: mu is likely "
                      "discontinuous there (a real-parameter peak)")
            break
        omega = high     # already inside this interval by the crossings' accuracy
    else:
        reason = (f"{max_intervals} intervals did not cover the axis (up to {omega:.6g} "
                  "rad/s)")
    done = bool(intervals) and intervals[-1].high == np.inf and not reason
    if done:
        b_inf = _bounds_at(_response(s, np.inf), structure, warm, rtol)
        evals += 1
        if b_inf.upper >= beta:
            beta = b_inf.upper * (1 + rtol)
    covered = intervals[-1].high if intervals else 0.0
    return AxisCertificate(float(beta), done, tuple(intervals), float(covered), reason,
                           evals, time.monotonic() - t0)
