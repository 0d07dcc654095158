r"""Worst-case gain over the uncertainty box (MATLAB's ``wcgain``) and the robust-performance
margin (MATLAB's ``musynperf``).

Upper bound (skewed mu). With the closed loop :math:`N` from :math:`[w_\Delta; w]` to
:math:`[z_\Delta; z]` and :math:`N_\beta = \mathrm{diag}(I, \beta^{-1} I) N`, the main loop
theorem gives: if :math:`\mu_{\mathrm{diag}(\Delta, \Delta_p)}(N_\beta(j\omega)) < 1` at every
frequency, then every perturbation of the box keeps the loop stable and
:math:`\|F_u(N, \Delta)\|_\infty < \beta`. ``upper`` is the smallest level of a bounded
bisection that the certified mu upper bounds of :func:`~smartbeam.mu_response` (pole-aware
grid, refinement at the peak) put below 1.

Lower bound (an actual perturbation). For an :class:`~smartbeam.UncertainPlant`: the box's
vertices and centre, the real parts of the mu lower bound's perturbation at the last
uncertified level (clipped to the box), then coordinate-wise golden-section refinement; each
candidate is rebuilt with :meth:`UncertainPlant.at`, closed with ``K`` and judged by
:func:`~smartbeam.hinfnorm`. ``lower`` is :math:`\bar\sigma(T_{zw}(j\omega^\star))` of the
best one at its peak frequency :math:`\omega^\star` (``delta``, ``critical_frequency``),
so that it can be reproduced from those two numbers. For a closed loop with blocks: the
perturbation of the mu lower bound, :math:`\bar\sigma(F_u(N(j\omega^\star), \Delta))`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._frozen import Frozen
from .._summary_repr import Summary, SummaryRepr, num
from .._threads import with_blas_threads
from ..errors import ConfigError
from ..robust.mu import solve
from ..robust.mu_response import mu_response
from ..systems._ss import as_arrays, held_system
from ..systems.blocks import ComplexFull, RealRepeated, Structure, as_structure
from ..systems.closed_loop import controller_arrays, max_real, stability_tol
from ..systems.freqresp import freqresp
from ..systems.lft import lft_arrays
from ..systems.norms import hinfnorm
from ..systems.uncertain import UncertainPlant
from ._dstep import response_error
from ._scaled import require_stable_strict

__all__ = ["WorstCaseGain", "wcgain", "perturbed_gain"]


@dataclass(frozen=True, eq=False, repr=False)
class WorstCaseGain(SummaryRepr, Frozen):
    """Bounds on :math:`\\max_{\\Delta} \\|T_{zw}(\\Delta)\\|_\\infty` over the box.

    Attributes
    ----------
    lower, upper : float
        ``lower`` is attained by ``delta`` at ``critical_frequency``; ``upper`` is certified
        by skewed mu (module notes). ``inf`` when a perturbation in the box destabilizes.
    delta : dict or ndarray
        UncertainPlant: {"mass": d, "damping": d, "stiffness": d} (each in [-1, 1]);
        closed loop: the (constant, complex) perturbation matrix.
    critical_frequency : float
        Where ``delta`` attains ``lower`` (rad/s).
    nominal : float
        ``||T_zw||_inf`` of the nominal loop (the nominal is in the box: ``lower >= nominal``).
    levels : tuple of (float, bool)
        The bisection: each level tried and whether it was certified.
    response_error : float
        Largest relative error of the nominal closed loop's frequency response (as the mu
        bounds read it) against dense LU solves at the worst frequencies of the bisection
        and ``critical_frequency``.
    converged : bool
        The bisection ended with ``upper <= (1 + tol)`` times the largest uncertified level
        (or the lower bound). False: stopped by its level count or ``max_time`` — ``upper``
        is still certified, only looser (a flagged result).
    elapsed : float
    """

    lower: float
    upper: float
    delta: object
    critical_frequency: float
    nominal: float
    levels: tuple
    response_error: float
    converged: bool
    elapsed: float

    def _summary(self) -> Summary:
        s = Summary(f"WorstCaseGain: [{num(self.lower)}, {num(self.upper)}] "
                    f"(nominal {num(self.nominal)})")
        d = self.delta
        s.row("delta", ", ".join(f"{k} {num(v)}" for k, v in d.items())
              if hasattr(d, "items") else f"array{np.shape(d)}")
        s.row("critical_frequency", f"{num(self.critical_frequency)} rad/s")
        if self.response_error > 1e-6:
            s.row("WARNING", f"frequency response error {num(self.response_error)} > 1e-6")
        s.row("levels", f"{len(self.levels)} tried" + (
            "" if self.converged else "; NOT converged (stopped by count or max_time)"))
        s.row("elapsed", f"{self.elapsed:.3g} s")
        return s


def _perturbed_loop(up: UncertainPlant, k, delta: dict):
    gp = up.rebuild(delta)     # the paper's dM/dL/dK or physical parameters (re-assembly)
    s = held_system(gp, "sys")
    return lft_arrays(s, (k.A, k.B, k.C, k.D), nu=up.nu, ny=up.ny)


def perturbed_gain(up: UncertainPlant, K, delta: dict, omega: float) -> float:
    """:math:`\\bar\\sigma(T_{zw}(j\\omega))` of the plant rebuilt at ``delta``
    (:meth:`UncertainPlant.at`) with ``K`` closed: the check of a lower bound."""
    k = controller_arrays(K, up.ny, up.nu)
    N = _perturbed_loop(up, k, delta)
    g = freqresp((N.A, N.B, N.C, N.D), [float(omega)])[:, :, 0]
    return float(np.linalg.norm(g, 2))


def _gain(up, k, delta):
    """(hinf norm, peak frequency) of the loop at delta; inf when unstable."""
    N = _perturbed_loop(up, k, delta)
    if max_real(N.A) >= -stability_tol(N.A):
        return np.inf, np.nan
    g, w = hinfnorm(N, rtol=1e-6)
    return float(g), float(w)


def _vertices(channels):
    n = len(channels)
    out = [dict.fromkeys(channels, 0.0)]
    for i in range(2 ** n):
        out.append({c: (1.0 if (i >> j) & 1 else -1.0) for j, c in enumerate(channels)})
    return out


def _refine_delta(up, k, best, iters: int):
    """Coordinate-wise golden-section maximization of the gain (bounded: ``iters`` per
    coordinate, two sweeps)."""
    gphi = (np.sqrt(5) - 1) / 2
    for _ in range(2):
        for c in up.channels:
            a, b = -1.0, 1.0
            x1, x2 = b - gphi * (b - a), a + gphi * (b - a)
            f1 = _gain(up, k, {**best[2], c: x1})[0]
            f2 = _gain(up, k, {**best[2], c: x2})[0]
            for _ in range(iters):
                if f1 > f2:
                    b, x2, f2 = x2, x1, f1
                    x1 = b - gphi * (b - a)
                    f1 = _gain(up, k, {**best[2], c: x1})[0]
                else:
                    a, x1, f1 = x1, x2, f2
                    x2 = a + gphi * (b - a)
                    f2 = _gain(up, k, {**best[2], c: x2})[0]
            for x in (x1, x2):
                d = {**best[2], c: x}
                g, w = _gain(up, k, d)
                if g > best[0]:
                    best = (g, w, d)
    return best


def _skewed(N, nz: int, beta: float):
    C, D = N.C.copy(), N.D.copy()
    C[-nz:] /= beta
    D[-nz:] /= beta
    return (N.A, N.B, C, D)


def _decide(N, st, nz, beta, rtol, t_end):
    """Is mu(N_beta) < 1 certified at 0, on the pole-aware grid (refined at its peak) and at
    infinity? (decision, (frequency of the largest upper bound, its bounds))."""
    sb = _skewed(N, nz, beta)
    for w, g in ((0.0, freqresp(sb, [0.0])[:, :, 0]), (np.inf, sb[3])):
        b = solve(g, st, lower=False, rtol=rtol, max_time=10.0)
        if b.upper >= 1.0:
            return False, (w, b)
    r = mu_response(sb, st, None, lower=False, refine=True, rtol=rtol,
                    max_time=max(t_end - time.monotonic(), 1.0))
    return r.peak_upper < 1.0, (r.peak_frequency, r.peak_bounds)


def _bisect(N, st, nz, start, rtol, tol, t_end, max_levels=40):
    """(certified level, last uncertified level's response, levels tried)."""
    levels = []
    lo, hi, r_lo = start, None, None
    beta_lo = start
    beta = start * (1 + tol)
    while hi is None and len(levels) < max_levels and time.monotonic() < t_end:
        ok, r = _decide(N, st, nz, beta, rtol, t_end)
        levels.append((beta, ok))
        if ok:
            hi = beta
        else:
            lo, r_lo, beta_lo, beta = beta, r, beta, beta * 1.5
    if hi is None:
        return np.inf, (beta_lo, r_lo), levels
    while hi > lo * (1 + tol) and len(levels) < max_levels and time.monotonic() < t_end:
        beta = np.sqrt(lo * hi)
        ok, r = _decide(N, st, nz, beta, rtol, t_end)
        levels.append((beta, ok))
        if ok:
            hi = beta
        else:
            lo, r_lo, beta_lo = beta, r, beta
    return hi, (beta_lo, r_lo), levels


def _mu_delta(N, nz, st: Structure, last):
    """The mu lower bound's perturbation at the worst frequency of the last uncertified
    level (scaled to norm 1), or None."""
    beta, found = last
    if found is None:
        return None, np.nan
    w, warm = found
    sb = _skewed(N, nz, beta)
    g = sb[3] if np.isinf(w) else freqresp(sb, [w])[:, :, 0]
    b = solve(g, st, upper=False, lower=True, warm_start=warm, lower_budget=4, max_time=10.0)
    if b.perturbation is None:
        return None, np.nan
    return b.perturbation * b.lower, w


def _setup(sys, K_or_blocks):
    if isinstance(sys, UncertainPlant):
        k = controller_arrays(K_or_blocks, sys.ny, sys.nu)
        N = lft_arrays(held_system(sys, "sys"), (k.A, k.B, k.C, k.D), nu=sys.nu, ny=sys.ny)
        return N, Structure(tuple(sys.blocks)), k
    N = as_arrays(sys, "closed_loop")
    su = as_structure(K_or_blocks)
    m, n = su.m_shape
    if N.noutputs <= m or N.ninputs <= n:
        raise ConfigError("blocks", su.to_matlab().tolist(),
                          f"the closed loop is {N.noutputs} x {N.ninputs}; the uncertainty "
                          f"structure takes {m} x {n} of it and leaves no performance "
                          "channels (outputs [z_Delta; z], inputs [w_Delta; w])")
    return N, su, None


@with_blas_threads
def wcgain(sys, K_or_blocks, *, rtol: float = 1e-3, tol: float = 1e-2,
           max_time: float = 600.0) -> WorstCaseGain:
    r"""Worst-case H-infinity gain of the performance channels over the uncertainty box.

    Parameters
    ----------
    sys : UncertainPlant or closed loop (control.StateSpace, (A, B, C, D))
        ``wcgain(up, K)``: the w -> z channels of ``up`` with ``K`` closed (positive
        feedback). ``wcgain(closed_loop, blocks)``: inputs [w_Delta; w], outputs
        [z_Delta; z], ``blocks`` the uncertainty structure (the rest is performance).
    K_or_blocks : controller or block structure
    rtol : float
        Accuracy of the mu bounds.
    tol : float
        Relative width at which the bisection of the upper bound stops.
    max_time : float
        Safety net (s): when reached, the certified level found so far is returned
        (``inf`` if none).

    Returns
    -------
    WorstCaseGain

    Examples
    --------
    >>> import numpy as np, smartbeam as sb
    >>> N = ([[-1.0]], [[1.0, 1.0]], [[0.5], [1.0]], [[0.0, 0.0], [0.0, 0.0]])
    >>> g = sb.wcgain(N, [sb.ComplexFull(1, 1)])       # T = 1/(s + 1 - 0.5 delta)
    >>> round(g.nominal, 6), round(g.lower, 3), bool(g.lower <= g.upper <= 2.0 * 1.011)
    (1.0, 2.0, True)
    """
    t0 = time.monotonic()
    for name, v in (("rtol", rtol), ("tol", tol), ("max_time", max_time)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not (
                np.isfinite(v) and v > 0):
            raise ConfigError(name, v, "must be a positive finite number")
    N, su, k = _setup(sys, K_or_blocks)
    require_stable_strict(N.A)
    m, n = su.m_shape
    nz, nw = N.noutputs - m, N.ninputs - n
    st = Structure((*su.blocks, ComplexFull(nw, nz)))
    perf = (N.A, N.B[:, n:], N.C[m:], N.D[m:, n:])
    nom, wn = hinfnorm(perf, rtol=1e-6)
    if isinstance(sys, UncertainPlant):
        best = max(((*_gain(sys, k, d), d) for d in _vertices(sys.channels)),
                   key=lambda t: t[0])
        if not np.isfinite(best[0]):
            return WorstCaseGain(np.inf, np.inf, best[2], np.nan, float(nom), (), 0.0,
                                 True, time.monotonic() - t0)
        best = _refine_delta(sys, k, best, iters=8)
    else:
        best = (float(nom), float(wn), np.zeros(su.delta_shape, dtype=complex))
    t_end = t0 + max_time
    upper, last, levels = _bisect(N, st, nz, best[0], rtol, tol, t_end)
    dm, wc = _mu_delta(N, nz, st, last)
    best = _candidate(sys, k, N, su, n, m, dm, wc, best)
    if isinstance(sys, UncertainPlant):
        lower = perturbed_gain(sys, k, best[2], best[1])
    else:
        lower = best[0]
    done = bool(np.isfinite(upper) and upper <= max(
        [best[0], *(b for b, ok in levels if not ok)]) * (1 + tol) * (1 + 1e-12))
    checks = [x for x in (wn, best[1], wc) if np.isfinite(x)]
    err = response_error(N, np.r_[0.0, checks])
    return WorstCaseGain(float(lower), float(max(upper, lower)), best[2], float(best[1]),
                         float(nom), tuple(levels), err, done, time.monotonic() - t0)


def _candidate(sys, k, N, su, n, m, dm, wc, best):
    """The mu lower bound's perturbation as a candidate for the lower bound."""
    if dm is None:
        return best
    if isinstance(sys, UncertainPlant):
        d, i = {}, 0
        for c, b in zip(sys.channels, su.blocks, strict=True):
            d[c] = float(np.clip(np.real(dm[i, i]), -1.0, 1.0))
            i += b.n if isinstance(b, RealRepeated) else 0
        g, w = _gain(sys, k, d)
        return (g, w, d) if g > best[0] else best
    Du = dm[:n, :m]
    g = N.D if np.isinf(wc) else freqresp((N.A, N.B, N.C, N.D), [wc])[:, :, 0]
    M11, M12, M21, M22 = g[:m, :n], g[:m, n:], g[m:, :n], g[m:, n:]
    T = M22 + M21 @ Du @ np.linalg.solve(np.eye(m) - M11 @ Du, M12)
    val = float(np.linalg.norm(T, 2))
    return (val, float(wc), Du) if val > best[0] else best
