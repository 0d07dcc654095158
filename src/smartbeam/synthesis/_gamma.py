r"""Bounded gamma iteration for H-infinity synthesis (internal).

Feasibility is monotone in gamma, so the optimum gamma_opt is bracketed by an infeasible
``lo`` and a feasible ``hi``. The bracket starts from computed bounds: the Parrott bound on
D11 (no controller beats it at infinite frequency), and an estimate sqrt(rho(X2 Y2)) from the
gamma -> infinity (H2) Riccati solutions, expanded geometrically until it brackets. Every
infeasible evaluation is itself a lower bound; when X (resp. Y) fails, it is a lower bound on
the full-information (resp. output-estimation) gamma, which is <= gamma_opt.

Refinement uses the merits of the evaluations (< 0 feasible, smooth through each test's
boundary; ``_hinf_core``): when the lower end carries the merit of the test that failed there,
inverse quadratic interpolation through the ends and the latest other level (falling back to
an Illinois regula falsi); when it does not (Hamiltonian eigenvalues on the axis), a secant
from the two lowest feasible levels; a log-bisection when there is no estimate or the bracket
has not halved in two steps. An estimate next to an end is moved just across it so that the
bracket closes. The iteration stops when hi / lo - 1 <= rtol, or raises ConvergenceError at
its count or time bound.
"""

from __future__ import annotations

import math
import time

from ..errors import ConvergenceError, InfeasibleError

__all__ = ["Clock", "bracket", "refine"]

EXPAND = 4.0
MAX_EXPAND = 60
#: below ZERO_RTOL * (first guess) gamma_opt counts as 0 (perfect control is possible)
ZERO_RTOL = 1e-8


class Clock:
    def __init__(self, max_iter, max_time):
        self.t0 = time.perf_counter()
        self.max_iter, self.max_time, self.n = max_iter, max_time, 0

    def tick(self, lo, hi):
        self.n += 1
        if self.n > self.max_iter or time.perf_counter() - self.t0 > self.max_time:
            raise ConvergenceError(
                f"hinfsyn: gamma iteration stopped at its bound ({self.max_iter} evaluations "
                f"or {self.max_time} s) with gamma_opt in [{lo:.6g}, {hi:.6g}]; loosen rtol, "
                "raise max_iter/max_time, or pass gamma=<a value above the bracket>",
                iterations=self.n - 1, elapsed=time.perf_counter() - self.t0,
                last=(float(lo), float(hi)))


def bracket(prob, lo, hi, start, clock):
    """(lo, lo_eval, hi, hi_eval) with lo infeasible (or a proven bound) and hi feasible.

    ``lo``/``hi`` are the user's bounds (``hi`` may be None). ``start`` is the first guess.
    """
    lo_ev = None
    if hi is not None:
        clock.tick(lo, hi)
        ev = prob.evaluate(hi)
        if not ev.feasible:
            raise InfeasibleError(f"hinfsyn: gamma = {hi:.6g} (the upper end of the given "
                                  f"range) is not achievable: {ev.reason}", gamma=float(hi),
                                  lower_bound=float(lo), stage=ev.stage)
        return lo, lo_ev, hi, ev
    g = max(start, lo * 1.5, 1e-300)
    for _ in range(MAX_EXPAND):
        clock.tick(lo, math.inf)
        ev = prob.evaluate(g)
        if ev.feasible:
            break
        lo, lo_ev = g, ev
        g *= EXPAND
    else:
        raise InfeasibleError(f"hinfsyn: no gamma up to {g:.3g} is achievable ({ev.reason}); "
                              "check the plant (check_assumptions)", gamma=float(g),
                              lower_bound=float(lo), stage=ev.stage)
    hi, hi_ev = g, ev
    floor = ZERO_RTOL * start
    while lo < hi / EXPAND:  # step down until infeasible
        if hi < floor:  # gamma_opt is 0 to working accuracy: keep [0, hi]
            return 0.0, None, hi, hi_ev
        clock.tick(lo, hi)
        g = hi / EXPAND if lo == 0 else max(hi / EXPAND, math.sqrt(lo * hi))
        ev = prob.evaluate(g)
        if ev.feasible:
            hi, hi_ev = g, ev
        else:
            lo, lo_ev = g, ev
            break
    return lo, lo_ev, hi, hi_ev


def refine(prob, lo, lo_ev, hi, hi_ev, rtol, clock):
    """Shrink [lo, hi] to hi / lo - 1 <= rtol. Returns (lo, hi, hi_eval, lower_bounds)."""
    bounds = {}
    _note(bounds, lo_ev)
    if lo <= 0:
        return 0.0, hi, hi_ev, bounds
    feas = [hi_ev]  # feasible evaluations, latest (lowest gamma) last
    scale = {"lo": 1.0, "hi": 1.0}  # Illinois factors on the merit values at the ends
    widths, history = [], []
    last = ""
    while hi / lo - 1 > rtol:
        clock.tick(lo, hi)
        widths.append(math.log(hi / lo))
        r = _interpolate(lo, lo_ev, hi, hi_ev, history, scale)
        if r is not None:
            g = _safeguard(r, lo, hi, rtol, widths)
        else:  # an extrapolation from above tends to fall short: keep it off the lower end
            r = _secant(lo, hi, feas)
            g = _safeguard(r and max(r, lo * (hi / lo) ** 0.25), lo, hi, rtol, widths)
        ev = prob.evaluate(g)
        history.append(ev)
        side = "hi" if ev.feasible else "lo"
        if side == last:  # the other end stayed twice in a row: halve its merit (Illinois)
            other = "lo" if side == "hi" else "hi"
            scale[other] *= 0.5
        scale[side] = 1.0
        last = side
        if ev.feasible:
            hi, hi_ev = g, ev
            feas.append(ev)
        else:
            lo, lo_ev = g, ev
            _note(bounds, ev)
    return lo, hi, hi_ev, bounds


def _interpolate(lo, lo_ev, hi, hi_ev, history, scale):
    """Root of the merit that failed at ``lo``: inverse quadratic interpolation through the
    two ends and the latest other level with that merit when it lands inside the bracket,
    else the (Illinois) regula falsi; None if the ends carry no such merit."""
    r = _regula_falsi(lo, lo_ev, hi, hi_ev, scale)
    if r is None:
        return None
    key = lo_ev.stage
    pts = [(lo, lo_ev.merit[key]), (hi, hi_ev.merit[key])]
    for ev in reversed(history):
        m = (ev.merit or {}).get(key)
        if ev is not lo_ev and ev is not hi_ev and m is not None and math.isfinite(m):
            pts.append((ev.gamma, m))
            break
    if len(pts) == 3 and len({m for _, m in pts}) == 3:
        q = sum(g * math.prod(-mj / (m - mj) for j, (_, mj) in enumerate(pts) if j != i)
                for i, (g, m) in enumerate(pts))
        if lo < q < hi:
            return q
    return r


def _regula_falsi(lo, lo_ev, hi, hi_ev, scale):
    """Root of the merit that failed at ``lo``, linear between the ends (None if unknown)."""
    a, b = _merits(lo_ev, hi_ev)
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
        return None
    a, b = a * scale["lo"], b * scale["hi"]
    if not a > 0 > b:
        return None
    return lo + (hi - lo) * a / (a - b)


def _secant(lo, hi, feas):
    """Largest root, in (lo, hi), of a line through the merits of the two lowest feasible
    levels (each merit's root estimates the level where its test fails; the optimum is
    where the first one fails). None if there is no such estimate."""
    if len(feas) < 2:
        return None
    e1, e2 = feas[-1], feas[-2]  # e1.gamma < e2.gamma
    best = None
    for key, m1 in (e1.merit or {}).items():
        m2 = (e2.merit or {}).get(key)
        if m2 is None or not (math.isfinite(m1) and math.isfinite(m2)) or not m1 > m2:
            continue  # the merit must increase towards the boundary
        r = e1.gamma - m1 * (e1.gamma - e2.gamma) / (m1 - m2)
        if lo < r < hi and (best is None or r > best):
            best = r
    return best


def _safeguard(r, lo, hi, rtol, widths):
    """Next level: the estimate ``r`` kept inside the bracket, moved just across an end it
    is next to (so that the bracket can close), or the log-midpoint when there is no
    estimate or the bracket has not halved over the last two steps."""
    tlo, thi = math.log(lo), math.log(hi)
    w = thi - tlo
    mid = 0.5 * (tlo + thi)
    slow = len(widths) >= 3 and widths[-1] > 0.5 * widths[-3]
    if r is None or not lo < r < hi or (slow and w > 4 * rtol):
        return math.exp(mid)
    t = math.log(r)
    if thi - t < 0.5 * rtol:
        t = max(thi - 0.75 * rtol, mid)
    elif t - tlo < 0.5 * rtol:
        t = min(tlo + 0.75 * rtol, mid)
    return math.exp(t)


def _merits(lo_ev, hi_ev):
    """Values at both ends of the merit of the test that failed at the lower end."""
    if lo_ev is None or not lo_ev.merit or lo_ev.stage not in lo_ev.merit:
        return None, None
    m_hi = hi_ev.merit.get(lo_ev.stage) if hi_ev.merit else None
    return lo_ev.merit[lo_ev.stage], m_hi


def _note(bounds, ev):
    if ev is None:
        return
    key = {"X": "full_information", "Y": "output_estimation", "XY": "coupling",
           "parrott": "parrott"}.get(ev.stage, ev.stage)
    bounds[key] = max(bounds.get(key, 0.0), ev.gamma)
