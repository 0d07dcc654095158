r"""mu-synthesis by D-K iteration (MATLAB's ``musyn``), with certified progress.

Each iteration: (K step) an H-infinity controller for the D-scaled plant
:math:`\mathrm{diag}(D(s), I)\,P\,\mathrm{diag}(D(s)^{-1}, I)` by :func:`~smartbeam.hinfsyn`;
(analysis) the mu upper and lower bounds of the *unscaled* closed loop
:math:`F_\ell(P, K)` with the structure as given (real blocks as real) by
:func:`~smartbeam.mu_response` on the design grid; (D step) pointwise D scalings of the
closed loop with real blocks treated as complex, fitted per scalar by stable minimum-phase
rational :math:`D(s)` (:mod:`smartbeam.design._dfit`). The controller with the smallest
certified peak is kept; the returned peak is recomputed by the package's full mu sweep
(:func:`smartbeam.robust.mu_sweep.sweep_system`: pole-aware grid, refinement, polish).
With ``mixed_mu=True`` (D-G-K) the D step keeps real blocks real: pointwise D and G of the
mixed-mu bound, fitted and turned into an H-infinity problem (:mod:`smartbeam.design._dgk`,
:mod:`smartbeam.design._gstep`, :mod:`smartbeam.design._gfit`). See ``docs/musyn.md``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._threads import with_blas_threads
from ..errors import ConfigError, ConvergenceError, SmartBeamError
from ..robust._mu_ellipsoid import d_scaling_bound
from ..robust.mu import solve
from ..robust.mu_response import mu_response
from ..synthesis.hinf import hinfsyn
from ..synthesis.reduce import reduce as reduce_controller
from ..systems._ss import as_arrays, held_system
from ..systems.blocks import ComplexFull, ComplexRepeated
from ..systems.closed_loop import max_real, stability_tol
from ..systems.freqresp import freqresp
from ..systems.lft import lft_arrays
from ..systems.uncertain import UncertainPlant
from ._dgk import DGStep, dg_k_step, dg_step
from ._dstep import end_bounds, fit_scalings, pointwise_bounds, pointwise_scalings, response_error
from ._gstep import DGScaling
from ._scaled import check_problem, complexified, design_grid, scaled_plant
from .result import IterationRecord, MusynResult, ReducedMusyn

__all__ = ["musyn"]

_PROGRESS = 2e-3    # an iteration makes progress when the certified peak drops by 0.2 %


@dataclass
class _Problem:
    s: object          # normalized plant arrays (performance outputs divided by level)
    st: object
    nmeas: int
    ncon: int
    level: float


def _positive(name, v, allow_none=False):
    if v is None and allow_none:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float | np.floating) or not (
            np.isfinite(v) and v > 0):
        raise ConfigError(name, v, "must be a positive finite number")
    return float(v)


def _problem(P, blocks, nmeas, ncon, level) -> _Problem:
    level = _positive("level", level)
    if isinstance(P, UncertainPlant):
        if blocks is not None:
            raise ConfigError("blocks", blocks, "musyn(up) takes the structure from the "
                              "UncertainPlant (its blocks plus the performance block)")
        blocks = [*P.blocks, ComplexFull(P.nw, P.nz)]
        nmeas = P.ny if nmeas is None else nmeas
        ncon = P.nu if ncon is None else ncon
    elif blocks is None:
        raise ConfigError("blocks", None, "give the block structure (uncertainty blocks, "
                          "then the full complex performance block)")
    s, st, nmeas, ncon = check_problem(P, blocks, nmeas, ncon)
    C, D = s.C.copy(), s.D.copy()
    perf = st.col_slices[-1]
    C[perf] /= level
    D[perf] /= level
    return _Problem(as_arrays((s.A, s.B, C, D)), st, nmeas, ncon, level)


def _options(max_iter, max_order, fit_tol, backoff, order, max_time):
    for name, v, lo in (("max_iter", max_iter, 1), ("max_order", max_order, 0)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or not lo <= v <= 50:
            raise ConfigError(name, v, f"must be an integer from {lo} to 50")
    _positive("fit_tol", fit_tol)
    _positive("max_time", max_time)
    if _positive("backoff", backoff) < 1:
        raise ConfigError("backoff", backoff, "must be >= 1 (1 = optimal K step)")
    if order is not None and (isinstance(order, bool) or not isinstance(order, int | np.integer)
                              or order < 0):
        raise ConfigError("order", order, "must be a non-negative integer or None")


def _k_step(Ps, pb: _Problem, backoff: float, t_end: float):
    left = t_end - time.monotonic()
    if left <= 0:
        raise ConvergenceError("musyn: time limit reached before a K step; raise max_time")
    r = hinfsyn(Ps, pb.nmeas, pb.ncon, rtol=1e-3, backoff=backoff, max_time=left)
    return r, held_system(r, "K")


def _closed(pb: _Problem, K):
    k = as_arrays(K, "K")
    return k, lft_arrays((pb.s.A, pb.s.B, pb.s.C, pb.s.D), (k.A, k.B, k.C, k.D),
                         nu=pb.ncon, ny=pb.nmeas)


class _GridPeak(NamedTuple):
    """The peak of converged per-frequency bounds (what :func:`peak_lower` reads)."""

    peak_upper: float
    peak_frequency: float
    peak_bounds: object


def _pointwise_is_exact(st) -> bool:
    """Whether the D step's converged diagonal-scaling bounds are the certified analysis
    itself: no real blocks (they are complexified there) and no repeated ones (full
    Hermitian scalings are tighter there)."""
    return all(isinstance(b, ComplexFull) or (isinstance(b, ComplexRepeated) and b.n == 1)
               for b in st.blocks)


def _analysis(N, pb: _Problem, grid, rtol, t_end):
    """(omega, peak, verified lower bound, the D step's pointwise bounds or None)."""
    w = np.union1d(np.r_[0.0, grid], design_grid(N.A, n_log=0, per_pole=5))
    left = t_end - time.monotonic()
    if left <= 0:
        raise ConvergenceError("musyn: time limit reached before an analysis; raise max_time")
    if _pointwise_is_exact(pb.st):
        # complex scalars and full blocks: the converged per-frequency D-scaling bounds that
        # the D step needs anyway are certified upper bounds on the same grid, as tight as
        # the sweep's refined ones (no real or repeated block to do better on), so they
        # are the analysis: computed once, used twice
        bounds = pointwise_bounds(N, pb.st, w, rtol)
        i = int(np.argmax([b.upper for b in bounds]))
        r = _GridPeak(float(bounds[i].upper), float(w[i]), bounds[i])
        # complex blocks only: the power iteration's point is tight (its local refinement,
        # two thirds of the cost, is kept for the final certification)
        return w, r, peak_lower(N, pb.st, r, budget=1, polish=False), bounds
    r = mu_response(N, pb.st, w, refine=False, lower=False, rtol=rtol, max_time=left)
    return w, r, peak_lower(N, pb.st, r, budget=1), None


def peak_lower(N, st, r, budget: int = 4, polish: bool = True) -> float:
    """A verified lower bound on the peak: the lower-bound search at the upper bound's
    peak frequency (a few starts; its perturbation is verified by :func:`mussv`);
    ``polish=False``: the power iteration's point without the local refinement. For a
    complex structure of a few blocks the search starts from the perturbation of the
    optimal D scaling's singular vectors (exact at a smooth optimum,
    :func:`~smartbeam.robust._mu_ellipsoid.d_scaling_bounds`) when the peak's bounds carry
    none."""
    g = freqresp((N.A, N.B, N.C, N.D), [r.peak_frequency])[:, :, 0]
    warm, found = r.peak_bounds, 0.0
    if warm is None or warm.perturbation is None:
        e = d_scaling_bound(g, st, tol=1e-9)
        if e is not None and e.perturbation is not None:
            # mu at this frequency to 1e-4 (the iterations' quick analysis) or 1e-6
            if e.lower >= e.upper * (1 - (1e-6 if polish else 1e-4)):
                return min(e.lower, r.peak_upper)
            warm, found = e, e.lower
    b = solve(g, st, upper=False, lower=True, warm_start=warm, lower_budget=budget,
              max_time=10.0, lower_polish=polish)
    return min(max(b.lower, found), r.peak_upper)


def _start_plant(pb: _Problem, start: float):
    """The first K step's plant: the uncertainty channels (w_Delta in, z_Delta out) weighted
    by ``start`` (1: the unscaled plant, MATLAB's D = I start; small: close to the nominal
    design, with the uncertainty channels kept as a regularization)."""
    m, n = pb.st.m_shape
    nd_out = m - pb.st.blocks[-1].shape[1]
    nd_in = n - pb.st.blocks[-1].shape[0]
    B, C, D = pb.s.B.copy(), pb.s.C.copy(), pb.s.D.copy()
    B[:, :nd_in] *= start
    D[:, :nd_in] *= start
    C[:nd_out] *= start
    D[:nd_out] *= start
    return (pb.s.A, B, C, D)


def _d_step(N, k, pb, w, rtol, opts, mixed, bounds=None):
    """(fits, plant of the next K step): D-K's complexified D step, or with ``mixed`` the
    D-G step (:mod:`smartbeam.design._dgk`; real blocks real) and, in place of the plant,
    the :class:`~smartbeam.design._dgk.DGStep` its K step takes (D-K's step when the D-G
    fits do not represent the scalings; that iteration's log then has no G entries)."""
    max_order, fit_tol = opts[1], opts[2]
    if mixed:
        fits, step = dg_step(N, as_arrays(k, "K"), pb.s, pb.st, pb.nmeas, pb.ncon, w, rtol,
                             max_order=max_order, max_g_order=opts[6], tol=fit_tol)
        if fits is not None:
            return fits, step
    mu_c, d = pointwise_scalings(N, pb.st, w, rtol, bounds)
    fits = fit_scalings(w, mu_c, d, max_order=max_order, tol=fit_tol)
    return fits, scaled_plant(pb.s, pb.st, fits, pb.nmeas, pb.ncon)


def _fit_log(fits):
    """(D orders, D errors, G orders, G errors) of the iteration log; for D-G fits the
    D entries are the d fits and, for real scalars, the G entries the h fits (0 and 0.0
    where G was fitted as zero; complex scalars have none)."""
    if not fits:
        return (), (), (), ()
    if not isinstance(fits[0], DGScaling):
        return tuple(f.order for f in fits), tuple(f.error for f in fits), (), ()
    gs = [f.g for f in fits if f.g is not None]
    return (tuple(f.d.order for f in fits), tuple(f.d.error for f in fits),
            tuple(g.order for g in gs), tuple(g.error for g in gs))


def _iterate(pb, grid, opts, t0, t_end, mixed=False):
    """The D-K (or D-G-K) loop; (records, best (index, K, N, fits), stop reason)."""
    max_iter, max_order, fit_tol, backoff, rtol, start = opts[:6]
    Ps, fits = _start_plant(pb, start), None
    records, best, stall, reason = [], None, 0, f"iteration count ({max_iter}) reached"
    for it in range(max_iter):
        ti = time.monotonic()
        try:
            if isinstance(Ps, DGStep):
                hres, K = dg_k_step(Ps, pb.s, pb.st, pb.nmeas, pb.ncon, backoff, t_end,
                                    lambda P: _k_step(P, pb, backoff, t_end))
                fits = Ps.fits
            else:
                hres, K = _k_step(Ps, pb, backoff, t_end)
        except ConvergenceError:
            raise
        except SmartBeamError as e:
            if it == 0:
                raise
            reason = f"K step failed on the scaled plant: {e}"
            break
        k, N = _closed(pb, K)
        w, r, lo, bounds = _analysis(N, pb, grid, rtol, t_end)
        do, de, go, ge = _fit_log(fits)
        records.append(IterationRecord(
            it, r.peak_upper, lo, r.peak_frequency, hres.gamma, k.nstates, do, de,
            time.monotonic() - ti, go, ge))
        prev = np.inf if best is None else records[best[0]].mu_upper
        stall = 0 if r.peak_upper < prev * (1 - _PROGRESS) else stall + 1
        if r.peak_upper < prev:
            best = (it, K, N, fits)
        if stall >= 2:
            reason = f"no progress in two iterations (certified peak not {_PROGRESS:.1%} lower)"
            break
        if it == max_iter - 1:
            break
        fits, Ps = _d_step(N, k, pb, w, rtol, opts, mixed, bounds)
    return records, best, reason


def _certified(N, st, rtol, t_end):
    """(upper, lower, peak frequency, response) of the returned closed loop: the upper
    bound of :func:`~smartbeam.mu_response` on its own pole-aware grid with golden-section
    refinement at the peak, and at 0 and infinity; the lower bound from the perturbation
    search at those points."""
    left = t_end - time.monotonic()
    if left <= 0:
        raise ConvergenceError("musyn: time limit reached before the final certification")
    return certified_peak(N, st, rtol, left)


def certified_peak(N, st, rtol: float, max_time: float):
    """(upper, lower, peak frequency, MuResponse) of mu over the whole axis of the stable
    system ``N``: :func:`~smartbeam.mu_response` on its pole-aware grid with golden-section
    refinement, then the bounds at 0 and infinity; the lower bound is verified
    (:func:`peak_lower`, and the ends' own perturbations)."""
    r = mu_response(N, st, None, lower=False, refine=True, rtol=rtol, max_time=max_time)
    up, lo, wpk = r.peak_upper, peak_lower(N, st, r), r.peak_frequency
    for w, b in end_bounds(N, st, rtol):
        lo = max(lo, b.lower)
        if b.upper > up:
            up, wpk = b.upper, w
    return up, lo, wpk, r


def _reduced(pb, K, order, rtol, t_end):
    red = reduce_controller(K, min(int(order), as_arrays(K).nstates))
    Kr = held_system(red, "K")
    _, Nr = _closed(pb, Kr)
    if max_real(Nr.A) >= -stability_tol(Nr.A):
        return ReducedMusyn(Kr, red.order, red.error_bound, False, np.inf, np.inf, np.nan)
    up, lo, wpk, _ = _certified(Nr, pb.st, rtol, t_end)
    return ReducedMusyn(Kr, red.order, red.error_bound, True, up, lo, wpk)


def _d_fits(fits):
    if not fits:
        return ()
    return tuple(f.d if isinstance(f, DGScaling) else f for f in fits)


def _g_fits(fits):
    if not fits or not isinstance(fits[0], DGScaling):
        return ()
    return tuple((f.g, f.f) if f.g is not None else None for f in fits)


@with_blas_threads
def musyn(P, blocks=None, *, nmeas=None, ncon=None, level: float = 1.0, max_iter: int = 10,
          max_order: int = 4, fit_tol: float = 0.01, backoff: float = 1.0, order=None,
          omega=None, start: float = 1.0, rtol: float = 1e-3, mixed_mu: bool = False,
          max_g_order: int = 2, max_time: float = 600.0) -> MusynResult:
    r"""Robust-performance controller by D-K iteration (MATLAB's ``musyn``).

    Parameters
    ----------
    P : control.StateSpace, (A, B, C, D) or UncertainPlant
        Inputs [w_Delta; w; u], outputs [z_Delta; z; y]. An :class:`~smartbeam.UncertainPlant`
        brings its structure; the performance block is added on its w -> z channels.
    blocks : block structure
        Any form :func:`~smartbeam.mussv` takes: the uncertainty blocks first, the full
        complex performance block (``nw x nz``) last. Not with an UncertainPlant.
    nmeas, ncon : int
        Numbers of measurements y and controls u (default: those of an UncertainPlant).
    level : float
        The performance outputs are divided by ``level``: a certified peak mu < 1 means
        :math:`\|T_{zw}\|_\infty < ` ``level`` for every perturbation in the box.
    max_iter : int
        Number of K steps at most (the first is on the unscaled plant).
    max_order, fit_tol : int, float
        Order bound and weighted RMS log-magnitude tolerance of each scalar D fit.
    backoff : float
        Each K step designs at ``backoff`` times its optimal gamma.
    order : int, optional
        Also return the controller reduced to this order (balanced truncation,
        :func:`~smartbeam.reduce`), its mu re-certified (``result.reduced``).
    omega : array_like, optional
        Design grid (rad/s); default: a log grid over the plant's poles plus points at its
        lightly damped poles (and each closed loop's).
    start : float
        The first K step weights the uncertainty channels by ``start`` (1: the unscaled
        plant, i.e. D = I; e.g. 0.01: close to the nominal H-infinity design).
    rtol : float
        Relative accuracy of the mu bounds.
    mixed_mu : bool
        D-G-K iteration (MATLAB's ``musynOptions('MixedMU', 'on')``): the D step keeps the
        real blocks real (D and G scalings of the mixed-mu bound, G fitted too; see
        ``docs/musyn.md``). Default False (MATLAB's default 'off'): D-K with real blocks
        treated as complex in the D step. Without real blocks both are the same. The
        certified analysis of every iteration is the real-mu bound either way.
    max_g_order : int
        Order bound of each G fit (number of pole pairs; 2 r states), with ``mixed_mu``.
    max_time : float
        Wall-time limit (s); reaching it raises ConvergenceError (never a different result).

    Returns
    -------
    MusynResult

    Raises
    ------
    ConfigError
        Structure not matching the plant, nmeas/ncon out of range, bad options.
    AssumptionError
        The plant violates the H-infinity synthesis assumptions (first K step).
    ConvergenceError
        Time limit reached.

    Examples
    --------
    One full complex uncertainty block on a first-order plant:

    >>> import numpy as np, smartbeam as sb
    >>> A, B = [[-1.0]], [[1.0, 1.0, 1.0]]
    >>> C, D = [[1.0], [1.0], [1.0]], [[0, 0, 0.5], [0, 0, 1.0], [0, 1.0, 0]]
    >>> r = sb.musyn((A, B, C, D), [[1, 1], [1, 1]], nmeas=1, ncon=1, max_iter=3)
    >>> bool(r.mu_lower <= r.mu_upper < 1.0)
    True
    >>> r.best_iteration == int(np.argmin([i.mu_upper for i in r.iterations]))
    True
    """
    t0 = time.monotonic()
    _options(max_iter, max_order, fit_tol, backoff, order, max_time)
    rtol = _positive("rtol", rtol)
    pb = _problem(P, blocks, nmeas, ncon, level)
    t_end = t0 + float(max_time)
    grid = (design_grid(pb.s.A) if omega is None
            else np.unique(np.asarray(omega, float).ravel()))
    if grid.size == 0 or np.any(~np.isfinite(grid)) or np.any(grid <= 0):
        raise ConfigError("omega", omega, "must be positive finite frequencies (rad/s)")
    if not isinstance(mixed_mu, bool | np.bool_):
        raise ConfigError("mixed_mu", mixed_mu, "must be True or False")
    if isinstance(max_g_order, bool) or not isinstance(max_g_order, int | np.integer) or not (
            0 <= max_g_order <= 8):
        raise ConfigError("max_g_order", max_g_order, "must be an integer from 0 to 8")
    mixed = bool(mixed_mu) and pb.st.has_real
    records, best, reason = _iterate(pb, grid, (max_iter, max_order, fit_tol, backoff, rtol,
                                                _positive("start", start), int(max_g_order)),
                                     t0, t_end, mixed)
    it, K, N, fits = best
    up, lo, wpk, sw = _certified(N, pb.st, rtol, t_end)
    check = np.r_[wpk, sw.omega[:: max(sw.omega.size // 24, 1)]]
    resp_err = response_error(N, check)
    cplx = None
    if pb.st.has_real:
        cplx = float(mu_response(N, complexified(pb.st), sw.omega, refine=False,
                                 lower=False, rtol=rtol,
                                 max_time=max(t_end - time.monotonic(), 1.0)).peak_upper)
    red = None if order is None else _reduced(pb, K, order, rtol, t_end)
    return MusynResult(K=K, closed_loop=N, mu_upper=up, mu_lower=lo,
                       peak_frequency=wpk, iterations=tuple(records),
                       best_iteration=it, scalings=_d_fits(fits),
                       g_scalings=_g_fits(fits), mixed_mu=mixed,
                       structure=pb.st, level=pb.level, complex_mu_upper=cplx,
                       stop_reason=reason, reduced=red, omega=grid, response_error=resp_err,
                       elapsed=time.monotonic() - t0)
