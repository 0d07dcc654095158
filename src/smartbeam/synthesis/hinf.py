r"""H-infinity output-feedback synthesis with a bounded gamma iteration and a certificate.

General plants are reduced to the textbook case by transformations whose inverse maps
controllers back (``_normalize``): D22 is removed, D12 and D21 are scaled to orthonormal
columns / rows, and D11 is removed at each gamma by a Parrott loop shift followed by the
unitary scattering transformation of Safonov, Limebeer & Chiang (1989). The Riccati solutions
are those of the general Hamiltonians of Glover & Doyle (1988) for the plant as given.

Every returned controller has been checked on a closed loop formed independently from the
plant and the controller (:func:`smartbeam.systems.lft.lft_arrays`): its eigenvalues are in
the open left half-plane and its H-infinity norm, computed by :func:`smartbeam.hinfnorm`, is
at most ``gamma * (1 + rtol)``.
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._frozen import Frozen
from .._summary_repr import (
    Summary,
    SummaryRepr,
    array_text,
    num,
    order_of,
    peek_system,
    system_text,
)
from .._threads import with_blas_threads
from ..beam.spec import check_number
from ..errors import ConfigError, ConvergenceError, InfeasibleError
from ..systems._ss import as_arrays, lazy_statespace, partition
from ..systems.norms import hinfnorm
from . import _normalize as norm_
from ._certify import closed_loop, controller_ss, spectral_abscissa
from ._gamma import Clock, bracket, refine
from ._hinf_core import GammaProblem, riccatis
from ._regularize import regularize_parts
from .assumptions import check_assumptions

if TYPE_CHECKING:
    from control import StateSpace

__all__ = ["HinfResult", "hinfsyn"]

_STAGE_TEXT = {
    "parrott": "no controller can do better at infinite frequency, where Tzw = D11 + D12 "
               "K(oo) D21",
    "X": "even a controller that measured every state and disturbance (full information) "
         "could not reach it",
    "Y": "even an ideal estimator of the regulated output (output estimation) could not "
         "reach it",
    "XY": "the state-feedback and estimation parts cannot be combined at this level",
}


@lazy_statespace("K", "closed_loop", system="K")
@dataclass(frozen=True, eq=False, repr=False)
class HinfResult(SummaryRepr, Frozen):
    """Outcome of :func:`hinfsyn`; every field was verified before it was returned.

    Attributes
    ----------
    K : control.StateSpace
        Controller, positive feedback u = K y (python-control's ``P.lft(K)``); built on
        first access (python-control is imported then, not by the design).
    gamma : float
        Design level; ``achieved <= gamma * (1 + rtol)``.
    gamma_bracket : tuple of float
        (infeasible or proven lower bound, feasible) levels around gamma_opt.
    gamma_opt : float
        Estimate of the optimal level (upper end of the final bracket; nan for a fixed gamma).
    lower_bounds : dict
        Largest gamma proven infeasible by each test: "parrott", "full_information",
        "output_estimation", "coupling".
    achieved : float
        H-infinity norm of ``closed_loop`` by :func:`smartbeam.hinfnorm`.
    peak_frequency : float
        Where the closed-loop gain peaks (rad/s).
    closed_loop : control.StateSpace
        ``P.lft(K)`` for the plant as given (states [x_P; x_K]); built on first access.
    X, Y : ndarray
        Stabilizing solutions of the general (Glover-Doyle) X and Y Riccati equations at
        ``gamma`` (for the regularized plant if ``regularization``).
    iterations : int
        Number of gamma levels evaluated.
    regularization : dict
        What ``regularize=True`` added: {"D12": eps} and/or {"D21": eps}; empty if nothing.
    spectral_abscissa : float
        Largest real part of the closed-loop eigenvalues (< 0).
    """

    K: StateSpace
    gamma: float
    gamma_bracket: tuple[float, float]
    gamma_opt: float
    lower_bounds: dict
    achieved: float
    peak_frequency: float
    closed_loop: StateSpace
    X: np.ndarray
    Y: np.ndarray
    iterations: int
    regularization: dict
    spectral_abscissa: float
    rtol: float

    def _summary(self) -> Summary:
        K = peek_system(self, "K")
        n = order_of(K)
        order = (f"controller order {n}" if n is not None else
                 f"controller order {np.shape(self.X)[0]} (central controller)")
        s = Summary(f"HinfResult: gamma = {num(self.gamma)}, achieved ||Tzw||_inf = "
                    f"{num(self.achieved)}, {order}")
        lo, hi = self.gamma_bracket
        if np.isfinite(self.gamma_opt):
            lead = (f"gamma_opt bracket [{num(lo, 6)}, {num(hi, 6)}] after {self.iterations} "
                    f"gamma iterations (rtol {self.rtol:g}); designed at "
                    f"{num(self.gamma / self.gamma_opt)} x gamma_opt")
        else:
            lead = (f"fixed gamma (no iteration), bracket [{num(lo, 6)}, {num(hi, 6)}], "
                    f"{self.iterations} evaluation(s)")
        s.text(f"{lead}; the closed-loop gain peaks at {num(self.peak_frequency)} rad/s.")
        s.row("lower bounds", ", ".join(f"{k} {num(v)}" for k, v in self.lower_bounds.items())
              or "none")
        s.row("K", f"{system_text(K)} (positive feedback u = K y)")
        s.row("closed_loop", system_text(peek_system(self, "closed_loop")))
        s.row("spectral_abscissa", f"{num(self.spectral_abscissa)} 1/s (closed loop stable)"
              if self.spectral_abscissa < 0 else f"{num(self.spectral_abscissa)} 1/s")
        s.row("X, Y", f"{array_text(self.X)}, {array_text(self.Y)}")
        s.row("regularization", ", ".join(f"{k} {num(v, 3)}" for k, v in
                                          self.regularization.items()) or "none")
        return s


def _check_args(gamma, rtol, backoff, max_iter=100, max_time=300.0):
    if not 1e-12 <= check_number("rtol", rtol) <= 0.5:
        raise ConfigError("rtol", rtol, "must be a number in [1e-12, 0.5]")
    if backoff is not None and check_number("backoff", backoff) < 1:
        raise ConfigError("backoff", backoff, "must be a finite number >= 1 (e.g. 1.05)")
    if isinstance(max_iter, bool) or not isinstance(max_iter, numbers.Integral) or max_iter < 1:
        raise ConfigError("max_iter", max_iter, "must be an integer >= 1")
    check_number("max_time", max_time, unit="s")
    if gamma is None:
        return None, None
    if isinstance(gamma, tuple | list):
        if len(gamma) != 2:
            raise ConfigError("gamma", gamma, "a range must be a pair (gmin, gmax)")
        lo, hi = (check_number("gamma", g, allow_zero=True) for g in gamma)
        if not lo < hi:
            raise ConfigError("gamma", gamma, "need 0 <= gmin < gmax < inf")
        return lo, hi
    g = check_number("gamma", gamma)
    if backoff is not None and backoff > 1:
        raise ConfigError("backoff", backoff, f"applies to the optimal level (gamma=None or a "
                          f"range); with gamma = {gamma} given, pass gamma={gamma} * {backoff}")
    return g, g


def _start(pn: norm_.Parts, parrott: float) -> float:
    """First gamma to try: sqrt(rho(X2 Y2)) of the gamma -> infinity Riccati solutions."""
    sx, sy = riccatis(pn, math.inf)
    g = 0.0
    if sx.ok and sy is not None and sy.ok and sx.X.size:
        g = math.sqrt(max(float(np.max(np.abs(np.linalg.eigvals(sx.X @ sy.X)))), 0.0))
    g = max(g, 1.5 * parrott, float(np.linalg.norm(pn.D11, 2)) if pn.D11.size else 0.0)
    return g if g > 0 else 1.0


def _infeasible(gamma, ev, prob):
    text = _STAGE_TEXT.get(ev.stage, "")
    return InfeasibleError(
        f"hinfsyn: gamma = {gamma:.6g} is not achievable: {ev.reason}; {text}. The D11 "
        f"(Parrott) lower bound is {prob.parrott:.6g}; call hinfsyn without gamma to find "
        "the optimum", gamma=float(gamma), lower_bound=float(prob.parrott), stage=ev.stage)


def _certify(P, Kn, back, nmeas, ncon, gamma, rtol):
    K = back(Kn)
    Kss = controller_ss(K, nmeas, ncon)
    cl = closed_loop(P, Kss, nmeas, ncon)
    alpha = spectral_abscissa(cl)
    if not alpha < 0:
        return None, f"closed loop not stable (max Re = {alpha:.3g})"

    rn = min(1e-6, rtol / 10)
    achieved, wpk = hinfnorm(cl, rtol=rn)
    if not achieved <= gamma * (1 + rtol):
        return None, f"closed-loop norm {achieved:.8g} > gamma (1 + rtol) = " \
                     f"{gamma * (1 + rtol):.8g}"
    return (Kss, cl, alpha, achieved, wpk), ""


@with_blas_threads
def hinfsyn(P, nmeas=None, ncon=None, gamma=None, rtol=1e-4, regularize=False, backoff=None,
            *, max_iter=100, max_time=300.0) -> HinfResult:
    r"""H-infinity (sub)optimal output-feedback controller, certified.

    Parameters
    ----------
    P : GeneralizedPlant, control.StateSpace or (A, B, C, D)
        Inputs [w; u], outputs [z; y]. Any D11, D12 (full column rank), D21 (full row
        rank), D22.
    nmeas, ncon : int, optional
        Numbers of measurements and controls (default ``P.ny``, ``P.nu``).
    gamma : None, float or (float, float)
        None: iterate to gamma_opt within ``rtol``. A number: the central controller at that
        level (InfeasibleError if below gamma_opt). A pair (gmin, gmax): search in it.
    rtol : float
        Relative accuracy of the gamma iteration and tolerance of the certificate.
    regularize : bool or float
        If True (or an epsilon), a rank-deficient D12 / D21 is made regular by adding
        eps * u to z / eps * (new noise) to y; eps defaults to 1e-4 times the gain scale of
        P12 / P21 and is reported in ``result.regularization``.
    backoff : float, optional
        Design at ``backoff * gamma_opt`` (e.g. 1.05). Near gamma_opt the central controller
        has Z = (I - gamma^-2 Y X)^{-1} nearly singular, i.e. very fast controller poles and
        large gains; a small backoff gives a practical controller for little performance.
    max_iter, max_time : int, float
        Bounds on gamma evaluations and on wall time (s); ConvergenceError beyond them.

    Returns
    -------
    HinfResult
        ``K`` is used in positive feedback, u = K y, i.e. the closed loop is python-control's
        ``P.lft(K)``; ``achieved`` (recomputed on that closed loop) <= ``gamma*(1+rtol)``.

    Raises
    ------
    AssumptionError
        Violated assumption (see :func:`check_assumptions`), with its physical meaning.
    InfeasibleError
        A given gamma (or gmax) is below what is achievable.
    ConvergenceError
        The iteration reached ``max_iter`` / ``max_time``, or no level could be certified.

    Notes
    -----
    An optimal controller is fragile: use ``backoff`` (e.g. 1.05) for a controller that is
    meant to be used. On the paper's beam (``sb.plant(model)``, the study's default
    uncertainty) the controller at gamma_opt has a robust-stability margin of only 0.15
    (``sb.robstab``), the one at 1.05 gamma_opt 3.1, for a 3 % higher achieved norm.

    Examples
    --------
    Zhou, Doyle & Glover, Example 19.1 (gamma_opt = 2 + sqrt(6) = 4.4495):

    >>> import numpy as np, control as ct, smartbeam as sb
    >>> A = np.array([[-1., 0, 4], [0, 2, 0], [0, 0, -3]])
    >>> B1 = np.array([[0., 0], [1, 0], [0, 0]]); B2 = np.ones((3, 1))
    >>> P = ct.ss(A, np.hstack([B1, B2]), np.vstack([B1.T, B2.T]),
    ...           [[0, 0, 0], [0, 0, 1], [0, 1, 0]])
    >>> r = sb.hinfsyn(P, 1, 1, rtol=1e-6)
    >>> round(r.gamma, 4), r.achieved <= r.gamma * (1 + 1e-6)
    (4.4495, True)

    References
    ----------
    Doyle, Glover, Khargonekar & Francis, IEEE TAC 34 (1989) 831-847; Glover & Doyle,
    Systems & Control Letters 11 (1988) 167-172; Safonov, Limebeer & Chiang, Int. J. Control
    50 (1989) 2467-2488; Zhou, Doyle & Glover, Robust and Optimal Control (1996), ch. 16-17.
    """
    glo, ghi = _check_args(gamma, rtol, backoff, max_iter, max_time)
    _, blocks = partition(P, nmeas, ncon)
    p = norm_.Parts.of(blocks)
    nmeas, ncon = p.C2.shape[0], p.B2.shape[1]
    report = check_assumptions(p.abcd(), nmeas, ncon)
    p, reg = regularize_parts(p, report, regularize)
    if reg:
        report = check_assumptions(p.abcd(), nmeas, ncon)
    report.raise_if_failed()
    pn, Su, Sy = norm_.normalize(norm_.remove_d22(p))
    prob = GammaProblem(pn)
    back = _outer_map(Su, Sy, p.D22)
    clock = Clock(max_iter, max_time)
    t0 = time.perf_counter()
    if glo is not None and glo == ghi:
        lo, hi, ev, bounds = prob.parrott, glo, prob.evaluate(glo, controller=True), {}
        clock.n = 1
        if not ev.feasible:
            raise _infeasible(glo, ev, prob)
        gamma_opt = math.nan
    else:
        lo0 = max(prob.parrott, glo or 0.0)
        lo, lo_ev, hi, hi_ev = bracket(prob, lo0, ghi, _start(pn, prob.parrott), clock)
        lo, hi, ev, bounds = refine(prob, lo, lo_ev, hi, hi_ev, rtol, clock)
        gamma_opt = hi
        if backoff is not None and backoff > 1:
            ev = prob.evaluate(hi * backoff, controller=True)
    bounds.setdefault("parrott", prob.parrott)
    return _finish(_Design(P, prob, back, nmeas, ncon, rtol, (lo, hi), gamma_opt, bounds, reg,
                           clock, t0, steps=1 if math.isnan(gamma_opt) else 10), ev)


def _outer_map(Su, Sy, D22):
    def back(K):
        return norm_.restore_d22(norm_.unnormalize(K, Su, Sy), D22)
    return back


def _scale(P) -> float:
    """A size of the plant's gains: ||C|| ||B|| / (1 + ||A||) + ||D||."""
    s = as_arrays(P)
    n = np.linalg.norm
    return float(n(s.C, 2) * n(s.B, 2) / (1 + n(s.A, 2)) + n(s.D, 2)) if s.nstates else float(
        n(s.D, 2))


@dataclass(frozen=True)
class _Design:
    """What :func:`_finish` needs besides the evaluation: the plant ``P``, the gamma problem,
    the map ``back`` of normalized controllers to the plant's, the dimensions, ``rtol``, the
    bracket ``brk`` = (lo, hi), ``gamma_opt``, the lower bounds, the regularization, the
    iteration clock, the start time ``t0`` and the number of gamma levels to try."""

    P: object
    prob: GammaProblem
    back: Callable
    nmeas: int
    ncon: int
    rtol: float
    brk: tuple
    gamma_opt: float
    bounds: dict
    reg: dict
    clock: Clock
    t0: float
    steps: int


def _finish(d: _Design, ev):
    """Certify the design at ev.gamma; if that fails, step gamma up (at most steps - 1)."""
    P, prob, back, nmeas, ncon, rtol = d.P, d.prob, d.back, d.nmeas, d.ncon, d.rtol
    brk, gamma_opt, bounds, reg, clock, t0, steps = (d.brk, d.gamma_opt, d.bounds, d.reg,
                                                      d.clock, d.t0, d.steps)
    why = ""
    for k in range(steps):
        if ev.feasible:
            Kn = ev.K if ev.K is not None else prob.controller(ev)
            cert, why = _certify(P, Kn, back, nmeas, ncon, ev.gamma, rtol)
            if cert is not None:
                Kss, cl, alpha, achieved, wpk = cert
                X, Y = np.array(ev.X), np.array(ev.Y)
                return HinfResult(K=Kss, gamma=float(ev.gamma), gamma_bracket=tuple(
                    map(float, brk)), gamma_opt=float(gamma_opt), lower_bounds=dict(bounds),
                    achieved=float(achieved), peak_frequency=float(wpk), closed_loop=cl, X=X,
                    Y=Y, iterations=prob.evaluations, regularization=dict(reg),
                    spectral_abscissa=alpha, rtol=float(rtol))
        if k == steps - 1 or time.perf_counter() - t0 > clock.max_time:
            break
        step = 1 + rtol * 4.0 ** (k + 1)
        if brk[0] == 0.0 and ev.gamma < 1e-8 * _scale(P):
            # gamma_opt ~ 0 (perfect control possible): the central controller at gamma ~ 0
            # is numerically singular, so climb in decades towards the bracket's top
            step = 100.0
        ev = prob.evaluate(ev.gamma * step, controller=True)
    raise ConvergenceError(f"hinfsyn: could not certify a controller near gamma = "
                           f"{ev.gamma:.6g} ({why or ev.reason}); try backoff=1.05 or a "
                           "larger rtol", iterations=prob.evaluations,
                           elapsed=time.perf_counter() - t0, last=float(ev.gamma))
