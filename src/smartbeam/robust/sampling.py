r"""Monte Carlo over the uncertainty box: an independent cross-check of the mu certificates.

Each sample rebuilds the perturbed beam directly from :math:`M(1 + p_M\delta_M)`,
:math:`\Lambda(1 + p_\Lambda\delta_\Lambda)`, :math:`K(1 + p_K\delta_K)`
(:meth:`UncertainPlant.at`, not the LFT), closes the controller and records the closed-loop
poles and a performance number. The 8 vertices of the box (``2^k`` for ``k`` uncertain
parameters) come first, then uniform samples.

Consistency with :func:`~smartbeam.robstab`: every sample with :math:`\max|\delta|` below the
certified margin (``margin[0]``) must be stable, and every unstable sample bounds the true
margin from above by its :math:`\max|\delta|`. Sampling never proves robustness: it can only
find counterexamples.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from .._frozen import Frozen
from .._summary_repr import Summary, SummaryRepr, array_text, num
from .._threads import with_blas_threads
from ..errors import ConfigError, ConvergenceError
from ..systems.closed_loop import controller_arrays, stability_tol
from ..systems.freqresp import Evaluator, balanced_poles
from ..systems.lft import lft_arrays, output_sensitivity_arrays
from ..systems.uncertain import UncertainPlant
from ..systems.weight import weight_magnitude
from ._svd import svd

__all__ = ["SampledRobustness", "sample_robustness"]


@dataclass(frozen=True, eq=False, repr=False)
class SampledRobustness(SummaryRepr, Frozen):
    """Outcome of :func:`sample_robustness` (arrays are per sample, vertices first).

    Attributes
    ----------
    deltas : ndarray, shape (n, 3) or (n, k)
        (delta_M, delta_Lambda, delta_K) of each sample, box units (0 for certain ones); for
        physical uncertainty one column per parameter (``uncertain_plant.channels`` order),
        each sample re-assembled from the FE model.
    max_real : ndarray
        Largest real part of the closed-loop poles (1/s).
    stable : ndarray of bool
    performance : ndarray
        Peak over the frequency grid of :math:`|w_p|\\bar\\sigma(S)` (with ``weight``) or of
        :math:`\\bar\\sigma(T_{zw})` (without); ``inf`` for unstable samples. A grid peak is
        a lower bound of the H-infinity norm. NaN for stable samples with
        ``performance=False``.
    n_unstable : int
    worst_stability : dict
        The sample with the largest ``max_real``: its deltas and ``max_real``.
    worst_performance : dict
        The sample with the largest performance number (among stable ones).
    unstable_size : float
        Smallest :math:`\\max|\\delta|` of an unstable sample: an upper bound on the true
        stability margin (``inf`` if none is unstable).
    margin_violations : int or None
        With ``margin=``: number of unstable samples strictly inside the certified margin
        (must be 0).
    consistent : bool or None
        ``margin_violations == 0``; None without ``margin``.
    box : float
    elapsed : float
    """

    deltas: np.ndarray
    max_real: np.ndarray
    stable: np.ndarray
    performance: np.ndarray
    n_unstable: int
    worst_stability: dict
    worst_performance: dict
    unstable_size: float
    margin_violations: int | None
    consistent: bool | None
    box: float
    elapsed: float

    def _summary(self) -> Summary:
        n = int(np.shape(self.deltas)[0])
        s = Summary(f"SampledRobustness: {self.n_unstable} of {n} samples unstable "
                    f"(box +-{num(self.box)} x the uncertainty, vertices included)")
        if self.n_unstable:
            s.text(f"The smallest unstable sample has max|delta| = {num(self.unstable_size)}: "
                   "the true stability margin is at most that.")
        else:
            s.text("No sample is unstable (sampling finds counterexamples only; it proves "
                   "nothing).")
        if self.margin_violations is not None:
            s.row("margin check", f"{self.margin_violations} unstable samples inside the "
                                  f"certified margin (consistent = {self.consistent})")

        def where(d):
            return ", ".join(f"{k} {v:+.3g}" for k, v in d.items()) if d else "none"

        ws, wp = self.worst_stability or {}, self.worst_performance or {}
        s.row("worst stability", f"max Re {num(ws.get('max_real'))} 1/s at "
                                 f"{where(ws.get('deltas'))}")
        perf = wp.get("performance")
        if perf is None or not np.isfinite(perf):
            s.row("worst performance", "no stable sample" if not np.any(self.stable)
                  else "not computed (performance=False)")
        else:
            s.row("worst performance", f"{num(perf)} at {where(wp.get('deltas'))}")
        s.row("deltas", array_text(self.deltas))
        s.row("max_real", array_text(self.max_real, mode="max", unit="1/s"))
        s.row("stable", array_text(self.stable, mode="count"))
        s.row("performance", array_text(self.performance, mode="max"))
        s.row("elapsed", f"{self.elapsed:.3g} s")
        return s


def _margin_lower(margin):
    """Certified lower stability margin from a StabilityMargin, a (lower, upper) pair or a
    number; None without one."""
    if margin is None:
        return None
    val = margin.margin[0] if hasattr(margin, "margin") else margin
    if isinstance(val, tuple | list | np.ndarray) and len(val) == 2:
        val = val[0]
    try:
        lo = float(val)
    except (TypeError, ValueError):
        lo = np.nan
    if not (np.isfinite(lo) and lo >= 0):
        raise ConfigError("margin", margin, "must be a robstab result, a (lower, upper) pair "
                          "or a non-negative number (the certified margin)")
    return lo


def _samples(up: UncertainPlant, n: int, rng, box: float) -> np.ndarray:
    names = tuple(up.parameter_names)
    idx = [names.index(c) for c in up.channels]
    k = len(idx)
    if n < 2**k:
        raise ConfigError("n", n, f"must be at least {2**k} (the vertices of the box)")
    out = np.zeros((n, len(names)))
    verts = np.array(list(itertools.product((-1.0, 1.0), repeat=k))).reshape(-1, k)
    out[:verts.shape[0], idx] = box * verts
    out[verts.shape[0]:, idx] = rng.uniform(-box, box, size=(n - verts.shape[0], k))
    return out


def _grid(poles, n: int = 60) -> np.ndarray:
    """A coarse log grid over the pole band; each sample adds its own pole frequencies."""
    wn = np.abs(poles[np.abs(poles) > 0])
    lo, hi = (0.1 * wn.min(), 10 * wn.max()) if wn.size else (1e-2, 1e2)
    return np.geomspace(lo, hi, n)


def _performance(P, K, sensitivity: bool):
    """The closed loop S = (I - G K)^-1 (``sensitivity``) or T_zw as arrays, its frequency
    response evaluator and its poles (the evaluator's: one eigendecomposition, not two)."""
    if not sensitivity:
        T = lft_arrays(P, K)
        sys = (T.A, T.B, T.C, T.D)
    else:
        T = output_sensitivity_arrays(P, K)
        sys = (T.A, T.B, T.C, T.D)
    ev = Evaluator(*sys)
    return sys, ev, ev.poles


@with_blas_threads
def sample_robustness(uncertain_plant: UncertainPlant, controller, n: int = 1000,
                      seed: int = 0, *, box: float = 1.0, margin=None, weight=None,
                      omega=None, performance: bool = True,
                      max_time: float = 300.0) -> SampledRobustness:
    r"""Monte Carlo robustness check over the uncertainty box, vertices included.

    Parameters
    ----------
    uncertain_plant : UncertainPlant
    controller : control.StateSpace, (A, B, C, D) or matrix
        Positive feedback ``u = K y``.
    n : int
        Number of samples, including the ``2^k`` vertices.
    seed : int
        Seed of ``numpy.random.default_rng``.
    box : float
        Half-width of the sampled box in units of the uncertainty (1 = the stated
        percentages; 2 = twice them, to probe beyond the box).
    margin : StabilityMargin, (lower, upper) or float, optional
        A :func:`~smartbeam.robstab` result (or its certified lower margin) to cross-check
        (see ``margin_violations``).
    weight : SISO LTI, number or callable, optional
        :math:`w_p(s)` as for :func:`~smartbeam.robust_performance`; performance is then the
        weighted sensitivity, else the closed-loop ``w -> z`` gain.
    omega : array_like, optional
        Frequency grid (rad/s) for the performance; default: 60 log-spaced points over the
        band of the nominal closed-loop poles. Each sample's own closed-loop pole
        frequencies (where lightly damped peaks sit) are added.
    performance : bool
        Compute each stable sample's performance number. ``False``: stability only (a
        cross-check of a margin at about half the cost); ``performance`` is then NaN for the
        stable samples and ``worst_performance`` has no deltas.
    max_time : float
        Wall-time bound (s).

    Returns
    -------
    SampledRobustness

    Examples
    --------
    >>> import numpy as np, smartbeam as sb
    >>> model = sb.assemble(sb.paper_beam()).reduced(2)
    >>> up = sb.uncertain_plant(model, sb.ParametricUncertainty(0.2, 0.2, 0.2))
    >>> s = sb.sample_robustness(up, 0.1 * np.eye(4), n=50, seed=1)
    >>> s.deltas.shape, s.n_unstable, s.deltas[:2].tolist()
    ((50, 3), 0, [[-1.0, -1.0, -1.0], [-1.0, -1.0, 1.0]])
    """
    t0 = time.monotonic()
    up = uncertain_plant
    if not isinstance(up, UncertainPlant):
        raise ConfigError("uncertain_plant", type(up).__name__, "must be an UncertainPlant")
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ConfigError("n", n, "must be a positive integer")
    rngs = (np.random.Generator, np.random.BitGenerator, np.random.SeedSequence)
    if seed is not None and not isinstance(seed, rngs) and (
            isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0):
        raise ConfigError("seed", seed, "must be an integer >= 0, a numpy Generator, or None "
                          "(fresh entropy)")
    if not (np.isfinite(box) and box > 0):
        raise ConfigError("box", box, "must be > 0 (units of the uncertainty box)")
    if not up.channels:
        raise ConfigError("uncertain_plant", "mass = damping = stiffness = 0",
                          "has no uncertain parameter: there is nothing to sample")
    up.check_box(float(box))
    margin_lo = _margin_lower(margin)
    k = controller_arrays(controller, up.ny, up.nu)
    K = (k.A, k.B, k.C, k.D)
    deltas = _samples(up, int(n), np.random.default_rng(seed), float(box))
    names = tuple(up.parameter_names)
    _, _, poles0 = _performance(up.nominal, K, False)
    grid = _grid(poles0) if omega is None else np.asarray(omega, float).ravel()
    wabs = None if weight is None else weight_magnitude(weight)
    maxre, perf, stable = np.empty(n), np.empty(n), np.empty(n, bool)
    for i, d in enumerate(deltas):
        if time.monotonic() - t0 > max_time:
            raise ConvergenceError(f"sample_robustness: {max_time} s spent after {i} of {n} "
                                   "samples; raise max_time or lower n", iterations=i,
                                   elapsed=time.monotonic() - t0)
        Pi = up.rebuild(dict(zip(names, d.tolist(), strict=True)))
        if performance:
            sys, ev, poles = _performance(Pi, K, weight is not None)
            A = sys[0]
        else:                       # the closed-loop poles only
            A = lft_arrays(Pi, K).A
            poles = balanced_poles(A)
        maxre[i] = poles.real.max() if poles.size else -np.inf
        stable[i] = maxre[i] < -stability_tol(A)
        if not stable[i] or not performance:
            perf[i] = np.nan if stable[i] else np.inf
            continue
        w = np.union1d(grid, np.abs(poles.imag[poles.imag > 0]))
        G = ev(w, ev.default_refine())
        sig = svd(np.moveaxis(G, -1, 0), compute_uv=False)[:, 0]
        if wabs is not None:
            sig = sig * wabs(w)
        perf[i] = sig.max()
    size = np.abs(deltas).max(axis=1)
    iw = int(np.argmax(maxre))
    worst_s = {"deltas": dict(zip(names, deltas[iw].tolist(), strict=True)),
               "max_real": float(maxre[iw])}
    if stable.any() and performance:
        ip = int(np.flatnonzero(stable)[np.argmax(perf[stable])])
        worst_p = {"deltas": dict(zip(names, deltas[ip].tolist(), strict=True)),
                   "performance": float(perf[ip])}
    else:
        worst_p = {"deltas": None, "performance": np.inf if performance else np.nan}
    unstable_size = float(size[~stable].min()) if (~stable).any() else np.inf
    viol = cons = None
    if margin_lo is not None:
        viol = int(np.sum(~stable & (size < margin_lo)))
        cons = viol == 0
    return SampledRobustness(deltas, maxre, stable, perf, int((~stable).sum()), worst_s, worst_p,
                             unstable_size, viol, cons, float(box), time.monotonic() - t0)
