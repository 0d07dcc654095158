"""The mu frequency sweep shared by robstab and robust_performance."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._frozen import Frozen
from ..errors import ConfigError, ConvergenceError, SmartBeamError
from ..systems._ss import as_arrays
from ..systems.blocks import RealRepeated, as_structure
from ..systems.freqresp import freqresp
from ..systems.norms import hinfnorm
from ._polish import polish as polish_upper
from ._search import golden_max
from ._svd import svd
from .mu import MuBounds, mussv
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
    real_jump: bool = False    # upper peak raised to a verified lower bound (see result)



def _local_peaks(y: np.ndarray, k: int, within: float = 0.9) -> list[int]:
    """Indices of the ``k`` largest local maxima of ``y`` (the global one first) that are at
    least ``within`` times the global maximum."""
    y = np.asarray(y)
    i = [j for j in range(y.size) if (j == 0 or y[j] >= y[j - 1])
         and (j == y.size - 1 or y[j] >= y[j + 1]) and y[j] >= within * y.max()]
    return sorted(i, key=lambda j: -y[j])[:k]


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


class _Candidate(NamedTuple):
    """A verified lower bound on the peak of mu: its value, frequency and bounds."""

    lower: float
    omega: float
    bounds: MuBounds


class _Sweeper:
    """The state of :func:`sweep_system` after :func:`mu_response`, one method per phase.

    Holds the warm starts of the upper-bound (``upper_warm``) and lower-bound (``lower_warm``)
    solves, the floor (the best verified lower bound on the peak: no upper bound is refined
    below it), the lower-bound candidates, the per-frequency upper bounds that
    :func:`~smartbeam.robust._polish.polish` may lower (``ups``), the curve points (``pts``:
    omega -> (upper, lower)) and the best refined upper value with its frequency (``refined_u``).
    """

    def __init__(self, s, blocks, r, *, rtol: float, floor: float, refine: bool,
                 refine_iters: int, refine_lower_iters: int):
        self.s, self.blocks, self.r, self.rtol = s, blocks, r, rtol
        self.floor = floor
        self.refine, self.refine_iters = refine, refine_iters
        self.refine_lower_iters = refine_lower_iters
        self.w = np.asarray(r.omega)
        self.upper_warm = r.peak_bounds
        self.lower_warm = r.peak_bounds
        self.candidates: list[_Candidate] = []
        self.refined_u = (0.0, np.nan)
        self.diag: dict[float, MuBounds] = {}   # at_upper's solves: the polish resumes them

    def _g(self, x):
        return freqresp(self.s, [x])[..., 0]

    def solve_ends(self) -> None:
        """Bounds at 0 and infinity; the ends get their (costly, cold) lower-bound search only
        if they can set the peak."""
        s, blocks, rtol = self.s, self.blocks, self.rtol
        self.ends = ends = freqresp(s, [0.0, np.inf])
        top = max(float(np.max(self.r.upper)), self.floor)
        b0, binf = (mu_solve(ends[..., k], blocks, rtol=rtol, lower=False, full=False)
                    for k in (0, 1))
        self.b0, self.binf = (mu_solve(ends[..., k], blocks, rtol=rtol, warm_start=b)
                              if b.upper > top * (1 - rtol) else b
                              for k, b in ((0, b0), (1, binf)))

    def start_points(self, full_curves: bool, critical) -> None:
        """The curves (filled with full bounds with ``full_curves``), their points, the
        upper bounds to polish and the candidates at the ends and at ``critical``."""
        r, b0, binf = self.r, self.b0, self.binf
        upper, lower = np.asarray(r.upper), np.asarray(r.lower)
        if full_curves:
            upper, lower = _fill(self.s, self.blocks, r.omega, upper, lower, self.rtol)
        self.upper, self.lower = upper, lower
        self.pts = {float(x): (float(u), float(lo)) for x, u, lo in zip(r.omega, upper, lower,
                                                                        strict=True)}
        self.pts[0.0] = (b0.upper, b0.lower)
        self.candidates = [_Candidate(b0.lower, 0.0, b0), _Candidate(binf.lower, np.inf, binf)]
        self.critical_omega = None if critical is None else float(critical[0])
        if critical is not None:
            self.candidates.append(_Candidate(self.floor, float(critical[0]), critical[1]))
            if np.isfinite(critical[0]):
                self.pts[float(critical[0])] = (critical[1].upper, self.floor)
        self.ups = {float(x): float(u) for x, u in zip(r.omega, upper, strict=True)}

    def add_known(self, omega: float, b: MuBounds) -> None:
        """A verified lower bound found elsewhere: a candidate, a point and a value the
        polish may lower (its upper bound there is certified too)."""
        x = float(omega)
        self.candidates.append(_Candidate(float(b.lower), x, b))
        if np.isfinite(x):
            u, lo = self.pts.get(x, (np.inf, 0.0))
            self.pts[x] = (min(u, float(b.upper)), max(lo, float(b.lower)))
            self.ups[x] = min(float(b.upper), self.ups.get(x, np.inf))

    def at_upper(self, x):
        # warm-started diagonal-scaling solves: the golden search only locates the peak; each
        # value is still a certified upper bound at x (mu.solve verifies the certificate)
        b = mu_solve(self._g(x), self.blocks, rtol=self.rtol, lower=False, full=False,
                     warm_start=self.upper_warm, max_newton=60, target=self.floor)
        if b.upper <= self.upper_warm.upper:   # chain warm starts only through good values
            self.upper_warm = b
        if b.upper < self.ups.get(float(x), np.inf):
            self.ups[float(x)] = b.upper
            self.diag[float(x)] = b
        return b.upper, b

    def at_lower(self, x, polish=False):
        b = mu_solve(self._g(x), self.blocks, rtol=self.rtol, upper=False,
                     warm_start=self.lower_warm, lower_polish=polish)
        if b.lower >= self.lower_warm.lower:
            self.lower_warm = b
        return b.lower, b

    def search_lower(self) -> None:
        """Lower-bound search where the lower bound peaks and at the three largest local
        peaks of the upper bound (the sweep computes lower bounds near its peak only, its
        upper bound is loose elsewhere, and a real-mu search can fail)."""
        r, w = self.r, self.w
        starts = set(_local_peaks(self.upper, 3)) | ({int(np.argmax(self.lower))}
                                                     if self.lower.max() > 0 else set())
        best = max([c.lower for c in self.candidates] + [float(self.lower.max())])
        for j in sorted(starts, key=lambda j: (-self.upper[j], j)):
            if self.upper[max(j - 1, 0):j + 2].max() <= best:
                continue   # mu <= upper around w[j]: no lower bound above the best one there
            b = (r.peak_bounds if w[j] == r.peak_frequency
                 else mussv(self._g(w[j]), self.blocks, rtol=self.rtol, upper=False,
                            warm_start=r.peak_bounds))
            self.candidates.append(_Candidate(b.lower, float(w[j]), b))
            if self.refine and w.size >= 2:
                self.lower_warm = b
                x, (val, b) = golden_max(self.at_lower, *_neighbours(w, j),
                                         self.refine_lower_iters)
                self.candidates.append(_Candidate(val, float(x), b))
                self.lower_warm = b
                val, b = self.at_lower(x, polish=True)   # polish the search's final point only
                self.candidates.append(_Candidate(val, float(x), b))
            best = max(best, max(c.lower for c in self.candidates))

    def raise_floor(self) -> None:
        """The best verified lower bound is the floor below which no upper bound needs
        refining."""
        self.floor = max(self.floor, float(self.lower.max()),
                         max(c.lower for c in self.candidates))

    def refine_upper_peaks(self) -> None:
        """Real mu peaks are kinks and the sweep's off-peak upper bounds are loose, so scan a
        few grid intervals on each side of the largest local peaks before the golden search."""
        if not (self.refine and self.w.size >= 2):
            return
        for i in _local_peaks(self.upper, 3):
            x, val = _scan_then_golden(self.at_upper, self.w, i, self.refine_iters,
                                       flat=self.floor * (1 + self.rtol))
            self.refined_u = max(self.refined_u, (val, x))

    def refine_at_critical(self) -> None:
        """The upper bound must be refined where the destabilizing set lives, too: otherwise
        a peak between grid points can leave peak_upper below peak_lower."""
        self.best = max(self.candidates, key=lambda c: c.lower)
        f_l, w = self.best.omega, self.w
        if not (self.refine and 0 < f_l < np.inf and w.size >= 2):
            return
        j = int(np.searchsorted(w, f_l))
        a, b = float(w[max(j - 1, 0)]), float(w[min(j, w.size - 1)])
        a, b = (a, b) if a < b else _neighbours(w, min(j, w.size - 1))
        cand = [(self.at_upper(f_l)[0], f_l)]
        x, (val, _) = golden_max(self.at_upper, min(a, f_l), max(b, f_l), self.refine_iters)
        cand.append((float(val), float(x)))
        self.refined_u = max(self.refined_u, *cand)

    def polish(self) -> None:
        """Loose values must not set the peak: polish the per-frequency upper bounds
        (:func:`~smartbeam.robust._polish.polish`), which then bound the curve's points."""
        ups, pts = self.ups, self.pts
        if not ups:
            return
        polish_upper(self.s, self.blocks, ups, self.rtol, floor=self.floor, seeds=self.diag)
        self.refined_u = max(((u, x) for x, u in ups.items()), default=(0.0, np.nan))
        for x, (u, lo_x) in list(pts.items()):
            pts[x] = (min(u, ups.get(x, u)), lo_x)

    def result(self, t0: float) -> Sweep:
        """The :class:`Sweep` of the points, the peaks and sigma_max."""
        pts, b0, binf = self.pts, self.b0, self.binf
        ws = np.array(sorted(pts))
        up = np.array([pts[x][0] for x in ws])
        lo = np.array([pts[x][1] for x in ws])
        G = freqresp(self.s, ws)
        sig = svd(np.moveaxis(G, -1, 0), compute_uv=False)[:, 0]
        i = int(np.argmax(up))
        peak_u, f_u = max((float(up[i]), float(ws[i])), self.refined_u, (binf.upper, np.inf))
        if self.ups:   # the polished per-frequency minima (grid points included) set the peak
            peak_u, f_u = max(self.refined_u, (b0.upper, 0.0), (binf.upper, np.inf))
        lo_peak, f_l, bnd = self.best
        peak_lower = max(lo_peak, float(lo.max()))
        jump = False
        if peak_u < peak_lower * (1 - 1e-6):
            # purely real mu (e.g. one real repeated block: mu(M(jw)) = 0 unless M(jw) has a
            # real eigenvalue) is non-zero at isolated frequencies only; the parameter-space
            # search's destabilizing set (a closed-loop eigenvalue on the axis) is then above
            # every upper bound of the floating-point M(jw) and sets the peak
            # (a lower bound of a purely real structure found elsewhere in the sweep is as
            # verified, and meets the same discontinuity)
            real = all(isinstance(b, RealRepeated) for b in as_structure(self.blocks).blocks)
            if not (real or (self.critical_omega is not None and f_l == self.critical_omega)):
                raise AssertionError(    # pragma: no cover - each lower point has its upper
                    f"internal: mu upper peak {peak_u} < lower peak {peak_lower}")
            peak_u, f_u, jump = peak_lower, f_l, True
        peak_u = max(peak_u, peak_lower)       # round-off of the certificate's tolerance
        sig_inf = float(np.linalg.norm(self.ends[..., 1], 2))
        # the peak of sigma_max is the H-infinity norm (level-set iteration), not a grid max
        # (the grid's maximum if the iteration fails: it only reports, it certifies nothing)
        try:
            hinf = hinfnorm(self.s)[0]
        except SmartBeamError:
            hinf = 0.0
        sig_peak = max(float(sig.max()), sig_inf, hinf)
        return Sweep(ws, up, lo, sig, float(peak_u), float(f_u), float(peak_lower),
                     float(f_l), bnd if bnd.perturbation is not None else None,
                     sig_peak, time.monotonic() - t0, jump)


def check_omega(omega) -> np.ndarray | None:
    """A user's frequency grid for a sweep that adds 0 and infinity itself: the sorted
    distinct frequencies in (0, inf) of ``omega`` (None stays None: the automatic grid).
    ConfigError, naming the value given, for a negative or NaN frequency, for a non-number,
    or when no frequency in (0, inf) is left."""
    if omega is None:
        return None
    try:
        w = np.asarray(omega, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ConfigError("omega", omega, "must be frequencies in rad/s") from None
    if np.isnan(w).any() or (w < 0).any():
        raise ConfigError("omega", omega, "must be frequencies >= 0 in rad/s (no NaN)")
    w = np.unique(w[np.isfinite(w) & (w > 0)])
    if w.size == 0:
        raise ConfigError("omega", omega, "needs at least one frequency in (0, inf) rad/s "
                          "(0 and infinity are always evaluated)")
    return w


def sweep_system(sys, blocks, omega=None, *, rtol: float = 1e-3, max_time: float = 600.0,
                 refine: bool = True, full_curves: bool = False, refine_iters: int = 16,
                 refine_lower_iters: int = 12, critical: tuple | None = None,
                 known: tuple | None = None) -> Sweep:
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
    ``known = (omega_k, bounds)``: a verified lower bound found elsewhere that need not be
    the peak (e.g. a destabilizing perturbation of the uncertainty channels alone in a
    robust-performance sweep): it joins the candidates, its frequency the points, and the
    lower-bound search still runs.
    """
    t0 = time.monotonic()
    s = as_arrays(sys)
    floor = 0.0 if critical is None else float(critical[1].lower)
    if known is not None:
        floor = max(floor, float(known[1].lower))
    omega = check_omega(omega)
    r = mu_response(s, blocks, omega, rtol=rtol, max_time=max_time, lower=critical is None,
                    floor=floor)
    sw = _Sweeper(s, blocks, r, rtol=rtol, floor=floor, refine=refine,
                  refine_iters=refine_iters, refine_lower_iters=refine_lower_iters)
    sw.solve_ends()
    sw.start_points(full_curves, critical)
    if known is not None:
        sw.add_known(*known)
    if critical is None:                   # else the lower bound is given
        sw.search_lower()
    sw.raise_floor()
    sw.refine_upper_peaks()
    sw.refine_at_critical()
    sw.polish()
    return sw.result(t0)


def sweep_response(resp, blocks, omega, *, rtol: float = 1e-3,
                   max_time: float = 600.0, known: tuple | None = None) -> Sweep:
    """mu over a fixed grid from a response function ``resp(omega) -> (m, n, k)``;
    ``known = (omega_k, bounds)``, a verified lower bound found elsewhere (see
    :func:`sweep_system`), adds its frequency to the grid and its bounds there."""
    t0 = time.monotonic()
    at = [] if known is None or not np.isfinite(known[0]) else [float(known[0])]
    w = np.unique(np.concatenate([[0.0], np.asarray(omega, float).ravel(), at]))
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
    if at:
        k = int(np.searchsorted(w, at[0]))
        kb = known[1]
        if kb.lower > res[k].lower:
            res[k] = dataclasses.replace(kb, upper=min(kb.upper, res[k].upper))
    up = np.array([b.upper for b in res])
    lo = np.array([b.lower for b in res])
    sig = np.array([b.sigma_max for b in res])
    i, j = int(np.argmax(up)), int(np.argmax(lo))
    crit = res[j] if res[j].perturbation is not None else None
    return Sweep(w, up, lo, sig, float(up[i]), float(w[i]), float(lo[j]), float(w[j]), crit,
                 float(sig.max()), time.monotonic() - t0)
