"""The mu frequency sweep shared by robstab and robust_performance."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._frozen import Frozen
from ..errors import ConvergenceError
from ..systems._ss import as_arrays
from ..systems.blocks import as_structure
from ..systems.freqresp import freqresp
from ._search import golden_max
from ._svd import svd
from .mu import MuBounds, mussv, recertify
from .mu import solve as mu_solve
from .mu_response import mu_response

__all__ = ["Sweep", "sweep_system", "sweep_response"]


@dataclass(frozen=True, eq=False)
class Sweep(Frozen):
    """mu bounds and sigma_max over frequency, with the points at 0 and infinity."""

    omega: np.ndarray          # rad/s, ascending, starts at 0
    upper: np.ndarray
    lower: np.ndarray
    sigma: np.ndarray
    peak_upper: float
    peak_frequency: float      # of the upper bound (may be inf)
    peak_lower: float
    critical_frequency: float  # of the lower bound (may be inf)
    critical: MuBounds | None  # bounds (with perturbation) at critical_frequency
    sigma_peak: float
    elapsed: float


def _local_peaks(y: np.ndarray, k: int, within: float = 0.9) -> list[int]:
    """Indices of the ``k`` largest local maxima of ``y`` (the global one first) that are at
    least ``within`` times the global maximum."""
    y = np.asarray(y)
    i = [j for j in range(y.size) if (j == 0 or y[j] >= y[j - 1])
         and (j == y.size - 1 or y[j] >= y[j + 1]) and y[j] >= within * y.max()]
    return sorted(i, key=lambda j: -y[j])[:k]


def _polish(s, blocks, ups: dict, rtol: float, floor: float = 0.0, max_diag: int = 150,
            max_full: int = 3, max_time: float = 120.0) -> None:
    """Re-solve the largest upper bounds from scratch, keeping the smaller value.

    A warm-started or budget-limited solve can return a certified but loose upper bound; the
    smaller of two certified bounds at one frequency is certified, so the peak is the
    largest of the per-frequency minima. Frequencies are polished largest first until the
    largest value is a polished one (or at ``floor``, a known lower bound on the peak); each
    solve stops once it is below the largest polished value so far. First with diagonal
    scalings (at most ``max_diag`` solves), then with full Hermitian ones warm-started from
    them (at most ``max_full``); after that the remaining values stay as they are (certified,
    possibly loose). Before a solve, the scalings of the two nearest polished frequencies
    are tried at ``x`` (one generalized eigenproblem each): when they certify a value at or
    below the polished peak, that certified value is kept and no solve runs (a solve there
    could not raise the peak). Counts bound the work so that results do not depend on the
    machine's load; ``max_time`` is only a safety net.
    """
    warm: dict = {}
    structure = as_structure(blocks)
    t_end = time.monotonic() + max_time
    for full, count in ((False, max_diag), (True, max_full)):
        done: set = set()
        peak = floor
        while len(done) < count and time.monotonic() < t_end:
            x = max(ups, key=ups.get)
            if x in done or ups[x] <= peak * (1 + rtol):
                break
            g = freqresp(s, [x])[..., 0]
            if _recertified(g, structure, x, warm, ups, peak):
                continue
            done.add(x)
            b = mu_solve(g, blocks, rtol=rtol, lower=False, target=peak, full=full,
                         warm_start=warm.get(x))
            warm[x] = b
            ups[x] = min(ups[x], b.upper)
            peak = max(peak, ups[x])


def _distance(x: float, y: float) -> float:
    return abs(np.log(y / x)) if x > 0 and y > 0 else abs(y - x)


def _recertified(g, structure, x: float, solved: dict, ups: dict, peak: float) -> bool:
    """Whether the scalings of the two nearest polished frequencies certify mu <= ``peak``
    at ``x`` (then ``ups[x]`` takes that certified value and no solve is needed: a solve
    there could not raise the peak). Cheap: one generalized eigenvalue problem each."""
    if not solved or peak <= 0:
        return False
    for y in sorted(solved, key=lambda y: _distance(x, y))[:2]:
        b = recertify(g, structure, solved[y])
        if b is not None and b.upper <= peak:
            ups[x] = min(ups[x], b.upper)
            return True
    return False


def _scan_then_golden(f, w: np.ndarray, i: int, iters: int, k: int = 3, n: int = 15,
                      flat: float = 0.0):
    """Maximize f(x)[0] near grid index i: n-point scan of [w[i-k], w[i+k]] (at least
    +-3 % of w[i]), then golden search around the best scanned point."""
    lo = min(float(w[max(i - k, 0)]), 0.97 * float(w[i]))     # at least +-3 % around w[i]
    hi = max(float(w[min(i + k, w.size - 1)]), 1.03 * float(w[i]))
    xs = np.linspace(lo, hi, n)
    vals = [f(x)[0] for x in xs]
    j = int(np.argmax(vals))
    if vals[j] <= flat:
        return float(xs[j]), float(vals[j])      # at or below a known lower bound: flat
    a, b = float(xs[max(j - 1, 0)]), float(xs[min(j + 1, n - 1)])
    x, fx = golden_max(f, a, b, iters)
    return (float(x), float(fx[0])) if fx[0] >= vals[j] else (float(xs[j]), float(vals[j]))


def _neighbours(w: np.ndarray, i: int) -> tuple[float, float]:
    return float(w[max(i - 1, 0)]), float(w[min(i + 1, w.size - 1)])


def _fill(s, blocks, omega, res_upper, res_lower, rtol):
    """Full bounds (tight upper, lower with perturbation) at every frequency of a sweep."""
    G = freqresp(s, omega)
    up, lo, prev = np.array(res_upper, float), np.array(res_lower, float), None
    for k in range(len(omega)):
        prev = mussv(G[..., k], blocks, rtol=rtol, warm_start=prev)
        up[k] = min(up[k], prev.upper)
        lo[k] = max(lo[k], prev.lower)
    return up, lo


def sweep_system(sys, blocks, omega=None, *, rtol: float = 1e-3, max_time: float = 600.0,
                 refine: bool = True, full_curves: bool = False, refine_iters: int = 16,
                 refine_lower_iters: int = 8, critical: tuple | None = None) -> Sweep:
    """mu over frequency of a stable state-space system.

    :func:`mu_response` on ``omega`` (or its automatic grid), plus the points 0 and infinity;
    with ``refine``, golden-section searches between the grid neighbours of the upper-bound
    peak (when ``omega`` was given; :func:`mu_response` refines its own grid) and of the
    lower-bound peak, whose perturbation becomes ``critical``. Refined values enter the
    peaks, not the curves. :func:`mu_response` computes tight bounds near the peak only
    (elsewhere a cheap certified upper bound and lower = 0); ``full_curves`` computes both
    bounds at every frequency. ``critical = (omega_c, bounds)``: a verified lower bound with
    its perturbation found by other means (e.g. :func:`ray_search`); then no per-frequency
    lower-bound search runs and upper bounds are not refined below ``bounds.lower``.
    """
    t0 = time.monotonic()
    s = as_arrays(sys)
    floor = 0.0 if critical is None else float(critical[1].lower)
    given = omega is not None
    if given:
        omega = np.asarray(omega, dtype=float).ravel()
        omega = np.unique(omega[np.isfinite(omega) & (omega > 0)])
    r = mu_response(s, blocks, omega, rtol=rtol, max_time=max_time, lower=critical is None,
                    floor=floor)
    ends = freqresp(s, [0.0, np.inf])
    # the ends get their (costly, cold) lower-bound search only if they can set the peak
    top = max(float(np.max(r.upper)), floor)
    b0, binf = (mu_solve(ends[..., k], blocks, rtol=rtol, lower=False, full=False)
                for k in (0, 1))
    b0, binf = (mu_solve(ends[..., k], blocks, rtol=rtol, warm_start=b)
                if b.upper > top * (1 - rtol) else b for k, b in ((0, b0), (1, binf)))
    upper, lower = np.asarray(r.upper), np.asarray(r.lower)
    if full_curves:
        upper, lower = _fill(s, blocks, r.omega, upper, lower, rtol)
    pts = {float(x): (float(u), float(lo)) for x, u, lo in zip(r.omega, upper, lower,
                                                               strict=True)}
    pts[0.0] = (b0.upper, b0.lower)
    crit = [(b0.lower, 0.0, b0), (binf.lower, np.inf, binf)]
    if critical is not None:
        crit.append((floor, float(critical[0]), critical[1]))
        if np.isfinite(critical[0]):
            pts[float(critical[0])] = (critical[1].upper, floor)

    upper_warm = [r.peak_bounds]
    floor_box = [floor]
    ups = {float(x): float(u) for x, u in zip(r.omega, upper, strict=True)}

    def at_upper(x):
        # warm-started diagonal-scaling solves: the golden search only locates the peak; each
        # value is still a certified upper bound at x (mu.solve verifies the certificate)
        b = mu_solve(freqresp(s, [x])[..., 0], blocks, rtol=rtol, lower=False, full=False,
                     warm_start=upper_warm[0], max_newton=60, target=floor_box[0])
        if b.upper <= upper_warm[0].upper:   # chain warm starts only through good values
            upper_warm[0] = b
        ups[float(x)] = min(ups.get(float(x), np.inf), b.upper)
        return b.upper, b

    warm = [r.peak_bounds]

    def at_lower(x, polish=False):
        b = mu_solve(freqresp(s, [x])[..., 0], blocks, rtol=rtol, upper=False,
                     warm_start=warm[0], lower_polish=polish)
        if b.lower >= warm[0].lower:
            warm[0] = b
        return b.lower, b

    w = np.asarray(r.omega)
    refined_u = (0.0, np.nan)
    # lower-bound search first, where the lower bound peaks and at the three largest local
    # peaks of the upper bound (the sweep computes lower bounds near its peak only, its upper
    # bound is loose elsewhere, and a real-mu search can fail): the best verified lower
    # bound is the floor below which no upper bound needs refining
    starts = set(_local_peaks(upper, 3)) | ({int(np.argmax(lower))} if lower.max() > 0
                                            else set())
    if critical is not None:
        starts = set()                     # the lower bound is given
    for j in sorted(starts):
        g = freqresp(s, [w[j]])[..., 0]
        b = (r.peak_bounds if w[j] == r.peak_frequency
             else mussv(g, blocks, rtol=rtol, upper=False, warm_start=r.peak_bounds))
        crit.append((b.lower, float(w[j]), b))
        if refine and w.size >= 2:
            warm[0] = b
            x, (val, b) = golden_max(at_lower, *_neighbours(w, j), refine_lower_iters)
            crit.append((val, float(x), b))
            warm[0] = b
            val, b = at_lower(x, polish=True)      # polish the search's final point only
            crit.append((val, float(x), b))
    floor_box[0] = max(floor_box[0], float(lower.max()), max(c[0] for c in crit))
    if refine and w.size >= 2:
        # real mu peaks are kinks and the sweep's off-peak upper bounds are loose, so scan a
        # few grid intervals on each side of the largest local peaks before the golden search
        for i in _local_peaks(upper, 3):
            x, val = _scan_then_golden(at_upper, w, i, refine_iters,
                                       flat=floor_box[0] * (1 + rtol))
            refined_u = max(refined_u, (val, x))
    lo_peak, f_l, bnd = max(crit, key=lambda c: c[0])
    if refine and 0 < f_l < np.inf and w.size >= 2:
        # the upper bound must be refined where the destabilizing set lives, too: otherwise
        # a peak between grid points can leave peak_upper below peak_lower
        j = int(np.searchsorted(w, f_l))
        a, b = float(w[max(j - 1, 0)]), float(w[min(j, w.size - 1)])
        a, b = (a, b) if a < b else _neighbours(w, min(j, w.size - 1))
        cand = [(at_upper(f_l)[0], f_l)]
        x, (val, _) = golden_max(at_upper, min(a, f_l), max(b, f_l), refine_iters)
        cand.append((float(val), float(x)))
        refined_u = max(refined_u, *cand)
    if ups:
        _polish(s, blocks, ups, rtol, floor=floor_box[0])   # loose values must not set the peak
        refined_u = max(((u, x) for x, u in ups.items()), default=(0.0, np.nan))
        for x, (u, lo_x) in list(pts.items()):
            pts[x] = (min(u, ups.get(x, u)), lo_x)
    ws = np.array(sorted(pts))
    up = np.array([pts[x][0] for x in ws])
    lo = np.array([pts[x][1] for x in ws])
    G = freqresp(s, ws)
    sig = svd(np.moveaxis(G, -1, 0), compute_uv=False)[:, 0]
    i = int(np.argmax(up))
    peak_u, f_u = max((float(up[i]), float(ws[i])), refined_u, (binf.upper, np.inf))
    if ups:   # the polished per-frequency minima (grid points included) set the peak
        peak_u, f_u = max(refined_u, (b0.upper, 0.0), (binf.upper, np.inf))
    peak_lower = max(lo_peak, float(lo.max()))
    if peak_u < peak_lower * (1 - 1e-6):   # pragma: no cover - each lower point has its
        raise AssertionError(                # upper evaluated at the same frequency
            f"internal: mu upper peak {peak_u} < lower peak {peak_lower}")
    peak_u = max(peak_u, peak_lower)       # round-off of the certificate's tolerance
    sig_inf = float(np.linalg.norm(ends[..., 1], 2))
    return Sweep(ws, up, lo, sig, float(peak_u), float(f_u), float(peak_lower), float(f_l),
                 bnd if bnd.perturbation is not None else None,
                 float(max(sig.max(), sig_inf)), time.monotonic() - t0)


def sweep_response(resp, blocks, omega, *, rtol: float = 1e-3,
                   max_time: float = 600.0) -> Sweep:
    """mu over a fixed grid from a response function ``resp(omega) -> (m, n, k)``."""
    t0 = time.monotonic()
    w = np.unique(np.concatenate([[0.0], np.asarray(omega, float).ravel()]))
    w = w[np.isfinite(w) & (w >= 0)]
    G = resp(w)
    res, prev = [], None
    for k in range(w.size):
        left = max_time - (time.monotonic() - t0)
        if left <= 0:
            raise ConvergenceError(f"mu sweep: {max_time} s spent after {k} of {w.size} "
                                   "frequencies; raise max_time or pass fewer frequencies",
                                   iterations=k, elapsed=time.monotonic() - t0)
        prev = mussv(G[:, :, k], blocks, warm_start=prev, rtol=rtol, max_time=min(60.0, left))
        res.append(prev)
    up = np.array([b.upper for b in res])
    lo = np.array([b.lower for b in res])
    sig = np.array([b.sigma_max for b in res])
    i, j = int(np.argmax(up)), int(np.argmax(lo))
    crit = res[j] if res[j].perturbation is not None else None
    return Sweep(w, up, lo, sig, float(up[i]), float(w[i]), float(lo[j]), float(w[j]), crit,
                 float(sig.max()), time.monotonic() - t0)
