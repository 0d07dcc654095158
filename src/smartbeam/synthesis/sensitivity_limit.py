r"""What no controller can do about the sensitivity: bounds on the best mixed sensitivity
``inf_K ||[w_p S; w_u K S]||_inf`` over stabilizing controllers (:func:`best_sensitivity`,
:class:`SensitivityLimit`). Two independent answers: the certified gamma bracket of a
:func:`~smartbeam.synthesis.mixsyn.mixsyn` design, and the plant-forced bound at the
frequencies where S = I for every stabilizing K (0, the plant's imaginary-axis zeros in all
directions, infinity for a strictly proper plant).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .._summary_repr import Summary, SummaryRepr, num
from ..systems._ss import StateSpaceArrays, as_arrays
from ..systems.freqresp import freqresp
from ..systems.norms import hinfnorm
from .hinf import HinfResult
from .mixsyn import mixsyn, weight_arrays

__all__ = ["SensitivityLimit", "best_sensitivity"]


@dataclass(frozen=True, eq=False, repr=False)
class SensitivityLimit(SummaryRepr):
    """Outcome of :func:`best_sensitivity`: bounds on inf over stabilizing K of
    ‖[w_p S; w_u K S]‖∞.

    Attributes
    ----------
    lower, achieved : float
        Certified bracket: ``lower`` is a level proven infeasible by the H-infinity
        synthesis (no stabilizing K does better), ``achieved`` the norm of a certified K.
    analytic : float
        Plant-forced lower bound max σ̄(w_p(jω0)) over the frequencies ω0 (0, finite
        imaginary-axis zeros of G in all directions, oo if G is strictly proper) where
        S(jω0) = I for every stabilizing proper K; 0 if there is none.
    analytic_frequency : float
        The ω0 (rad/s, ``inf`` for infinite frequency) giving ``analytic`` (nan if none).
    reasons : tuple of str
        Each forcing frequency in words, e.g. "S(0) = I because G(0) = 0 (a rate sensor)".
    design : HinfResult
        The mixed-sensitivity design behind ``lower`` and ``achieved``.
    time : float
        Wall time (s).
    """

    lower: float
    achieved: float
    analytic: float
    analytic_frequency: float
    reasons: tuple
    design: HinfResult
    time: float

    @property
    def reason(self) -> str:
        """The reason of the largest analytic bound."""
        return self.reasons[0] if self.reasons else "no frequency where the plant forces S = I"

    def _summary(self) -> Summary:
        s = Summary(f"SensitivityLimit: inf_K ||[w_p S; w_u K S]||_inf in "
                    f"[{num(self.lower, 6)}, {num(self.achieved, 6)}]; plant-forced bound "
                    f"{num(self.analytic, 6)}")
        s.text(self.reason + ".")
        for r in self.reasons[1:3]:
            s.row("also", r)
        s.row("time", f"{num(self.time, 3)} s")
        return s


def _axis_zero_frequencies(G: StateSpaceArrays, scale: float) -> list[float]:
    """Finite ω0 >= 0 with G(jω0) = 0 (every direction), from the imaginary-axis zeros of a
    generic scalar combination u' G v, each verified by σ̄(G(jω0)) <= 1e-8 scale."""
    from scipy.linalg import eigvals

    cands = [0.0]
    n = G.nstates
    if n:
        rng = np.random.default_rng(16)
        u = rng.standard_normal(G.noutputs)
        v = rng.standard_normal(G.ninputs)
        M = np.block([[G.A, (G.B @ v)[:, None]], [(u @ G.C)[None, :],
                                                  np.array([[u @ G.D @ v]])]])
        N = np.zeros_like(M)
        N[:n, :n] = np.eye(n)
        z = eigvals(M, N)
        z = z[np.isfinite(z)]
        lam = max(1.0, float(np.linalg.norm(G.A, 2)))
        cands += [abs(float(c.imag)) for c in z
                  if abs(c.real) <= 1e-6 * abs(c) + 1e-10 * lam and abs(c.imag) > 1e-10 * lam]
    out = []
    for w in sorted(set(cands)):
        if w == 0.0 and n and np.linalg.matrix_rank(G.A) < n:
            continue                              # a pole at 0: G(0) not defined
        if float(np.linalg.norm(freqresp(G, [w])[:, :, 0], 2)) <= 1e-8 * scale:
            out.append(w)
    return out


def _analytic_bound(G: StateSpaceArrays, wp: StateSpaceArrays):
    scale, _ = hinfnorm((G.A, G.B, G.C, G.D)) if G.nstates else (
        float(np.linalg.norm(G.D, 2)), 0.0)
    scale = max(scale, float(np.linalg.norm(G.D, 2)), np.finfo(float).tiny)
    found = []
    for w in _axis_zero_frequencies(G, scale):
        val = float(np.linalg.norm(freqresp(wp, [w])[:, :, 0], 2))
        what = "S(0) = I because G(0) = 0 (e.g. the beam's rate sensor, y ~ dq/dt)" \
            if w == 0 else f"S(j{w:.6g}) = I because G(j{w:.6g}) = 0 (a zero of G on the " \
            "imaginary axis in every direction)"
        found.append((val, w, f"{what}: ||w_p S||_inf >= sigma_max(w_p(j{w:.6g})) = "
                               f"{val:.6g} for every stabilizing K"))
    if float(np.linalg.norm(G.D)) <= 1e-14 * scale:
        val = float(np.linalg.norm(wp.D, 2))
        found.append((val, math.inf, "S(j oo) = I because G is strictly proper and K proper: "
                                     f"||w_p S||_inf >= sigma_max(w_p(j oo)) = {val:.6g}"))
    found.sort(key=lambda t: -t[0])
    if not found:
        return 0.0, math.nan, ()
    return found[0][0], found[0][1], tuple(t[2] for t in found)


def best_sensitivity(G, w_p, w_u=None, *, rtol=1e-4, **mixsyn_options) -> SensitivityLimit:
    r"""What no controller can do: bounds on inf over stabilizing K of ‖[w_p S; w_u K S]‖∞.

    Two independent answers: the certified bracket of the mixed-sensitivity design
    (:func:`~smartbeam.synthesis.mixsyn.mixsyn` with W1 = w_p, W2 = w_u; lower end = a level
    proven infeasible), and the plant-forced bound. For any internally stabilizing proper K,
    K S is stable and S = I + G K S, so S(jω0) = I wherever G(jω0) = 0 in every direction
    (e.g. ω0 = 0 for a rate sensor) and at ω = oo when G is strictly proper; there
    ‖w_p S‖∞ >= σ̄(w_p(jω0)), whatever K.

    Parameters
    ----------
    G : system
        Plant u -> y.
    w_p : weight
        Performance weight on S (ny x ny; see :func:`mixsyn` for the accepted forms).
    w_u : weight, optional
        Weight on K S (nu x nu), e.g. 1 / (admissible voltage per unit disturbance).
    rtol : float
        Relative width of the gamma bracket.

    Returns
    -------
    SensitivityLimit

    Examples
    --------
    A rate-type plant s/(s^2 + s + 1) with w_p = 10/(s + 1): S(0) = 1 for every K, so the
    best ‖w_p S‖∞ is at least |w_p(0)| = 10:

    >>> import control as ct, smartbeam as sb
    >>> lim = sb.best_sensitivity(ct.tf2ss(ct.tf([1, 0], [1, 1, 1])), ct.tf(10, [1, 1]), 0.1)
    >>> round(lim.analytic, 6), lim.lower <= 10 * (1 + 1e-3), lim.lower <= lim.achieved
    (10.0, True, True)
    >>> lim.reason[:34]
    'S(0) = I because G(0) = 0 (e.g. th'
    """
    t0 = time.perf_counter()
    Ga = as_arrays(G, "G")
    r = mixsyn((Ga.A, Ga.B, Ga.C, Ga.D), w_p, w_u, rtol=rtol, **mixsyn_options)
    wp = weight_arrays(w_p, Ga.noutputs, "w_p", "plant output")
    analytic, w0, reasons = _analytic_bound(Ga, wp)
    return SensitivityLimit(lower=float(r.gamma_bracket[0]), achieved=float(r.achieved),
                            analytic=float(analytic), analytic_frequency=float(w0),
                            reasons=reasons, design=r, time=time.perf_counter() - t0)
