r"""mu upper bounds certified on whole frequency intervals, and on the whole axis.

A grid certifies :math:`\mu(M(j\omega)) \le \beta` at its points only, and a real-parameter
mu can peak between them (a spike, even a discontinuity). For constant D-G scalings
that certify :math:`\mu \le \beta` at :math:`\omega_k`, the interval around :math:`\omega_k`
on which they still certify it is computed from the imaginary eigenvalues of a KYP pencil
(:mod:`smartbeam.robust.mu_kyp`), not sampled. :func:`certify_axis` covers
:math:`[0, \infty]` with such intervals, new scalings where one ends, raising the level when
a point needs it; the result says ``guaranteed`` only when the cover is complete.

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

from .._threads import with_blas_threads
from ..errors import AssumptionError, ConfigError
from ..systems._ss import as_arrays
from ..systems.blocks import as_structure
from ..systems.closed_loop import max_real
from ..systems.freqresp import freqresp
from ._search import golden_max
from .mu import MuBounds, MuScalings, solve
from .mu_kyp import certified_interval, lmi_crossings

__all__ = ["IntervalCertificate", "AxisCertificate", "certified_interval", "lmi_crossings",
           "certify_axis"]

#: each point's scalings are optimized only until they certify TARGET * level
TARGET = 0.7
#: factors tried on G, smallest first (see _moderate)
G_SHRINK = (0.0, 1e-4, 1e-3, 1e-2, 0.1, 0.3)
#: identity fractions mixed into D, largest first (see _moderate)
D_MIX = (0.3, 0.1, 1e-2, 1e-3, 1e-4)
#: margin kept by a shrunk G (relative to level**2)
MARGIN = 1e-3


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
