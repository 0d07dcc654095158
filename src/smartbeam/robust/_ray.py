r"""Destabilizing real parameters found directly in parameter space (few repeated real blocks).

For :math:`M_\Delta(s) = D + C(sI - A)^{-1}B` and :math:`\Delta = \mathrm{diag}(\delta_i I_{n_i})`
the closed loop is :math:`A(\delta) = A + B\Delta(I - D\Delta)^{-1}C`. Along a ray
:math:`\delta = t d` with :math:`\|d\|_\infty = 1` the loop first loses stability at
:math:`t^*(d)`, and the real stability margin is :math:`k_{\max} = \min_d t^*(d)`
(Zhou, Doyle & Glover 1996, 10.1; Barmish 1994). With two or three parameters (the paper's
mass, damping and stiffness) the directions form the surface of a small cube, so a scan of
its faces plus a compass search finds the minimizer at the cost of a few thousand small
eigenvalue problems, where a per-frequency real-mu lower-bound search is far more expensive
and can miss the critical frequency. At :math:`t^*` a closed-loop pole sits on the imaginary
axis at :math:`\pm j\omega_c`, so :math:`\Delta = t^* \mathrm{diag}(d_i I)` makes
:math:`I - M_\Delta(j\omega_c)\Delta` singular: a mu lower bound :math:`1/t^*` at
:math:`\omega_c`, verified like any other (``verify_perturbation``). Loss of well-posedness
(:math:`\det(I - D\Delta) = 0`, e.g. a mass factor reaching zero) is a crossing at
:math:`\omega_c = \infty`.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, replace

import numpy as np

from .._frozen import Frozen
from ..systems.freqresp import freqresp
from ._mu_lower import verify_perturbation
from ._svd import svd
from .mu import MuBounds, solve

__all__ = ["RayResult", "ray_search", "unit_eigenvalue", "perturbation_bounds"]

_SCAN = np.array([0.01, 0.1, 0.3, 0.5, 0.7, 0.85, 1.0])
_WELL_POSED = 1e-10       # sigma_min(I - D Delta) below this: not well posed (omega = inf)


@dataclass(frozen=True)
class RayResult(Frozen):
    """Smallest destabilizing ``t * d`` found: ``delta = t d`` (one value per block)."""

    t: float
    delta: np.ndarray           # per block, max |delta| = t
    omega: float                # rad/s of the imaginary-axis pole (inf: well-posedness lost)
    perturbation: np.ndarray    # the block-diagonal Delta
    evaluations: int


class _Loop:
    def __init__(self, A, B, C, D, sizes):
        self.A, self.B, self.C, self.D = (np.asarray(x, dtype=float) for x in (A, B, C, D))
        self.rep = np.repeat(np.arange(len(sizes)), sizes)
        self.n = len(self.rep)
        self.evals = 0
        self.tol = 1e3 * np.finfo(float).eps * max(1.0, float(np.abs(self.A).max()))
        self.d_norm = float(svd(self.D, compute_uv=False)[0]) if self.D.size else 0.0

    def closed(self, delta):
        """A(delta), or None if I - D Delta is (numerically) singular."""
        dl = np.asarray(delta, dtype=float)[self.rep]
        E = np.eye(self.n) - self.D * dl[None, :]
        # sigma_min(I - D Delta) >= 1 - |D| max|delta|: the SVD only where that can be small
        if self.d_norm * float(np.abs(dl).max(initial=0.0)) > 0.5 and _near_singular(E):
            return None
        return self.A + (self.B * dl[None, :]) @ np.linalg.solve(E, self.C)

    def growth(self, delta) -> float:
        """Real part of the rightmost closed-loop pole plus the stability tolerance (>= 0:
        unstable); +inf when the loop is not well posed."""
        self.evals += 1
        Acl = self.closed(delta)
        if Acl is None:
            return np.inf
        if not Acl.size:
            return -np.inf
        return float(np.linalg.eigvals(Acl).real.max()) + self.tol


def _near_singular(E: np.ndarray) -> bool:
    """sigma_min(E) < :data:`_WELL_POSED`, the SVD only where a cheaper proof fails:
    sigma_min(E) = 1 / ||E^-1||_2 >= 1 / ||E^-1||_F (an inverse costs a fraction of an SVD,
    and the loops the ray search meets are far from singular: sigma_min ~ 1e-4 on the
    paper's)."""
    try:
        if np.linalg.norm(np.linalg.inv(E)) * _WELL_POSED < 1.0:
            return False
    except np.linalg.LinAlgError:
        pass
    return bool(svd(E, compute_uv=False)[-1] < _WELL_POSED)


def _first_crossing(loop: _Loop, d, t_hi: float, rtol: float = 1e-12) -> float:
    """Smallest t <= t_hi with the loop unstable at t d (scan, then Brent's method on the
    rightmost closed-loop eigenvalue's real part); inf if the scan finds none."""
    lo = 0.0
    for t in t_hi * _SCAN:
        if loop.growth(t * d) >= 0:
            return _bracketed(loop, d, lo, t, rtol)
        lo = t
    return np.inf


def _bracketed(loop: _Loop, d, lo: float, hi: float, rtol: float = 1e-12) -> float:
    """The crossing in [lo, hi] (stable at lo, unstable at hi), returned on the unstable side."""
    from scipy.optimize import brentq

    f_hi = loop.growth(hi * d)
    if not np.isfinite(f_hi):            # well-posedness is lost: bisect on it
        for _ in range(60):
            if hi - lo <= rtol * hi:
                break
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if loop.growth(mid * d) >= 0 else (mid, hi)
        return hi
    t = brentq(lambda x: loop.growth(x * d), lo, hi, xtol=1e-300, rtol=max(rtol, 1e-15),
               maxiter=100)
    step = rtol * hi
    while loop.growth(t * d) < 0 and t < hi:   # land on the unstable side of the root
        t = min(t + step, hi)
        step *= 2
    return t


#: most directions scanned when there are more than three blocks (physical parameters)
MAX_DIRECTIONS = 300


def _directions(k: int, per_edge: int) -> list[np.ndarray]:
    """Vertices of the k-cube first, then a ``per_edge``-point grid on each of its faces.

    With more than three blocks the face grid is coarsened (``per_edge`` down to 3) to stay
    within :data:`MAX_DIRECTIONS`; if even that is too many, the faces get their centres and
    seeded uniform random points instead (deterministic), up to :data:`MAX_DIRECTIONS`
    directions after the vertices.
    """
    out = {tuple(v): np.array(v) for v in itertools.product((1.0, -1.0), repeat=k)}
    if k > 3:
        while per_edge > 3 and 2 * k * per_edge ** (k - 1) > MAX_DIRECTIONS:
            per_edge -= 1
        if 2 * k * per_edge ** (k - 1) > MAX_DIRECTIONS:
            rng = np.random.default_rng(0)
            for axis, sign in itertools.product(range(k), (1.0, -1.0)):
                d = np.zeros(k)
                d[axis] = sign
                out.setdefault(tuple(d), d)
            while len(out) < 2**k + MAX_DIRECTIONS:
                d = rng.uniform(-1.0, 1.0, k)
                d[rng.integers(k)] = rng.choice((-1.0, 1.0))
                out.setdefault(tuple(np.round(d, 12)), d)
            return list(out.values())
    grid = np.linspace(-1.0, 1.0, per_edge)
    for axis, sign in itertools.product(range(k), (1.0, -1.0)):
        for rest in itertools.product(grid, repeat=k - 1):
            d = np.insert(np.array(rest), axis, sign)
            out.setdefault(tuple(np.round(d, 12)), d)
    return list(out.values())


def _compass(loop: _Loop, v, t, deadline, iters: int = 80):
    """Pattern search on v (direction v / max|v|) for a smaller first crossing: a neighbour
    improves when the loop is already unstable at the current t along it."""
    h = 0.25
    k = v.size
    for _ in range(iters):
        if h < 1e-6 or time.monotonic() > deadline:
            break
        moved = False
        for i, s in itertools.product(range(k), (1.0, -1.0)):
            w = v.copy()
            w[i] = np.clip(w[i] + s * h, -1.0, 1.0)
            if np.max(np.abs(w)) == 0 or np.array_equal(w, v):
                continue
            w = w / np.max(np.abs(w))
            if loop.growth(t * w) < 0:
                continue
            lo = 0.9 * t
            tw = (_bracketed(loop, w, lo, t) if loop.growth(lo * w) < 0
                  else _first_crossing(loop, w, t))
            if tw < t:
                v, t, moved = w, tw, True
                break
        if not moved:
            h *= 0.5
    return v, t


def ray_search(sys, sizes, *, t_max: float = 100.0, per_edge: int = 5, refine: int = 3,
               max_time: float = 10.0) -> RayResult | None:
    """Smallest destabilizing real perturbation ``diag(delta_i I_{sizes[i]})`` of a stable loop.

    ``sys = (A, B, C, D)`` is :math:`M_\\Delta` (the loop seen by the uncertainty); the
    nominal loop (``A``) must be stable. Directions: the cube's vertices and a
    ``per_edge``-point grid on each face; the ``refine`` best are improved by a compass
    search. Returns None when nothing up to ``t_max`` destabilizes the loop (or the time
    bound is hit before anything is found). The result's perturbation is verified:
    :math:`I - M_\\Delta(j\\omega)\\Delta` is singular to round-off.
    """
    deadline = time.monotonic() + max_time
    loop = _Loop(*sys, sizes)
    k = len(sizes)
    found = []
    best = t_max
    for d in _directions(k, per_edge):
        if time.monotonic() > deadline:
            break
        t = _first_crossing(loop, d, best * 1.05 if found else best)
        if np.isfinite(t):
            found.append((t, d))
            best = min(best, t)
    if not found:
        return None
    found.sort(key=lambda c: c[0])
    cands = [_compass(loop, d.copy(), t, deadline) for t, d in found[:refine]]
    d, t = min(cands, key=lambda c: c[1])
    return _certify(loop, sys, sizes, d, t)


def _certify(loop: _Loop, sys, sizes, d, t) -> RayResult | None:
    """The crossing pole's frequency and the verified perturbation at it."""
    delta = t * d
    Acl = loop.closed(delta)
    if Acl is None:
        omega = np.inf
    else:
        ev = np.linalg.eigvals(Acl)
        omega = float(abs(ev[np.argmax(ev.real)].imag))
    Delta = np.diag(np.repeat(delta, sizes)).astype(complex)
    Mw = (np.asarray(sys[3], complex) if not np.isfinite(omega)
          else freqresp(sys, [omega])[..., 0])
    c = unit_eigenvalue(Mw, Delta)
    Delta, delta = Delta / c, delta / c
    if not verify_perturbation(Mw, Delta):
        return None
    return RayResult(float(np.max(np.abs(delta))), delta, omega, Delta, loop.evals)


def unit_eigenvalue(M: np.ndarray, Delta: np.ndarray) -> float:
    """The real eigenvalue of ``M Delta`` nearest 1, by which ``Delta`` is divided to put it
    exactly at 1 (the size of the perturbation absorbs the tiny offset); 1.0 when the nearest
    one is not real and positive."""
    lam = np.linalg.eigvals(M @ Delta)
    j = int(np.argmin(np.abs(lam - 1.0)))
    return float(lam[j].real) if abs(lam[j].imag) < 1e-6 and lam[j].real > 0 else 1.0


def perturbation_bounds(M: np.ndarray, blocks, Delta: np.ndarray, lo: float, rtol: float,
                        how: str) -> MuBounds:
    """Bounds at ``M`` from a verified destabilizing ``Delta`` of norm ``1 / lo``: lower =
    ``lo`` with that perturbation, upper certified at ``M`` (a diagonal D-G solve stopped at
    the lower bound, and never below it); ``how`` names where the perturbation came from."""
    b = solve(M, blocks, lower=False, rtol=rtol, target=lo)
    return replace(b, upper=max(b.upper, lo), lower=lo, perturbation=Delta,
                   method=f"{b.method}; lower bound: {how}",
                   _state=(b._state[0], Delta * b.sigma_max))
