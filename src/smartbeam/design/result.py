"""Result types of mu-synthesis (frozen; every mu value in them was certified)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._frozen import Frozen
from .._summary_repr import Summary, SummaryRepr, num, peek_system, structure_text, system_text
from ..systems._ss import lazy_statespace
from ..systems.blocks import Structure

if TYPE_CHECKING:
    from control import StateSpace

__all__ = ["IterationRecord", "MusynResult", "ReducedMusyn"]


@dataclass(frozen=True)
class IterationRecord:
    """One D-K iteration.

    ``mu_upper``/``mu_lower``: certified peak bounds of the *unscaled* closed loop of this
    iteration's controller (structure as given, on the design grid); ``gamma``: the level of
    the K step that produced it (on the scaled plant; the first K step is unscaled);
    ``fit_orders``/``fit_errors``: of the D fits that scaled that K step (empty for the
    first); ``controller_order``; ``elapsed`` (s); with D-G-K (``mixed_mu``)
    ``g_fit_orders``/``g_fit_errors``: of the G fits (one per real scalar; errors are
    weighted RMS in units of the K step's level beta), empty otherwise.
    """

    index: int
    mu_upper: float
    mu_lower: float
    peak_frequency: float
    gamma: float
    controller_order: int
    fit_orders: tuple
    fit_errors: tuple
    elapsed: float
    g_fit_orders: tuple = ()
    g_fit_errors: tuple = ()


@lazy_statespace("K", system="K")
@dataclass(frozen=True, eq=False, repr=False)
class ReducedMusyn(SummaryRepr, Frozen):
    """The reduced controller of :func:`~smartbeam.musyn` (``order=``), re-certified.

    ``stable``: whether it stabilizes the nominal plant (if not, mu is inf); ``mu_upper``,
    ``mu_lower``: certified robust-performance peak bounds of its closed loop;
    ``error_bound``: balanced truncation's a-priori bound on ``||K - K_r||_inf``.
    """

    K: StateSpace
    order: int
    error_bound: float
    stable: bool
    mu_upper: float
    mu_lower: float
    peak_frequency: float

    def _summary(self) -> Summary:
        s = Summary(f"ReducedMusyn: order {self.order}, stable {self.stable}, mu in "
                    f"[{num(self.mu_lower)}, {num(self.mu_upper)}]")
        s.row("error_bound", num(self.error_bound))
        return s


@lazy_statespace("K", "closed_loop", system="K")
@dataclass(frozen=True, eq=False, repr=False)
class MusynResult(SummaryRepr, Frozen):
    """Outcome of :func:`~smartbeam.musyn`.

    Attributes
    ----------
    K : control.StateSpace
        The controller (positive feedback ``u = K y``) of the iteration with the smallest
        certified peak; built on first access.
    closed_loop : control.StateSpace
        ``F_l(P, K)`` for the plant with its performance outputs divided by ``level``.
    mu_upper, mu_lower, peak_frequency : float
        Robust-performance mu peak bounds of ``closed_loop`` by the full certified sweep
        (pole-aware grid, refinement, polish); ``mu_upper < 1`` certifies robust
        performance at ``level``.
    iterations : tuple of IterationRecord
    best_iteration : int
        Index of ``K`` in ``iterations``.
    scalings : tuple of ScalingFit
        The D fits of the K step that produced ``K`` (empty if it is the unscaled one),
        one per scalar of :func:`smartbeam.design._scaled.scalar_map`.
    structure : Structure
    level : float
    complex_mu_upper : float or None
        With real blocks: the grid peak of the upper bound with them treated as complex
        (what a D-K analysis would report; the cost of ignoring that they are real).
    stop_reason : str
    reduced : ReducedMusyn or None
    omega : ndarray
        The design grid (rad/s).
    response_error : float
        Largest relative error of the frequency response behind ``mu_upper`` against dense
        LU solves, at the peak and 25 frequencies of the final sweep (the check of the
        response the bounds are computed from; above 1e-6 the summary flags it).
    elapsed : float
    g_scalings : tuple
        With D-G-K: per scalar, (GFit of h = g/d, ScalingFit of the input side) for a real
        scalar whose G was fitted, None otherwise; empty for D-K.
    mixed_mu : bool
        Whether the iteration was D-G-K (``mixed_mu=True`` and the structure has real
        blocks).
    """

    K: StateSpace
    closed_loop: StateSpace
    mu_upper: float
    mu_lower: float
    peak_frequency: float
    iterations: tuple
    best_iteration: int
    scalings: tuple
    structure: Structure
    level: float
    complex_mu_upper: float | None
    stop_reason: str
    reduced: ReducedMusyn | None
    omega: np.ndarray
    response_error: float
    elapsed: float
    g_scalings: tuple = ()
    mixed_mu: bool = False

    @property
    def robust_performance(self) -> bool | None:
        """True if mu_upper < 1, False if mu_lower >= 1, else None."""
        return True if self.mu_upper < 1 else (False if self.mu_lower >= 1 else None)

    def _summary(self) -> Summary:
        s = Summary(f"MusynResult: robust-performance mu in [{num(self.mu_lower)}, "
                    f"{num(self.mu_upper)}] at {num(self.peak_frequency)} rad/s "
                    f"(level {num(self.level)})")
        s.row("K", system_text(peek_system(self, "K")))
        s.row("structure", structure_text(self.structure))
        its = self.iterations
        shown = its if len(its) <= 8 else (*its[:4], None, *its[-4:])
        for r in shown:
            if r is None:
                s.row("...", f"iterations {its[4].index}..{its[-5].index} in .iterations")
                continue
            top = max(r.fit_orders) if r.fit_orders else 0
            gtop = f", G order <= {max(r.g_fit_orders)}" if r.g_fit_orders else ""
            s.row(f"iteration {r.index}", f"mu [{num(r.mu_lower)}, {num(r.mu_upper)}], "
                  f"gamma {num(r.gamma)}, K order {r.controller_order}, D order <= {top}"
                  f"{gtop}, {r.elapsed:.2g} s")
        s.row("best_iteration", str(self.best_iteration))
        s.row("method", "D-G-K (mixed mu)" if self.mixed_mu else "D-K")
        if self.complex_mu_upper is not None:
            s.row("complex mu", f"{num(self.complex_mu_upper)} (real blocks as complex)")
        if self.reduced is not None:
            r = self.reduced
            s.row("reduced", f"order {r.order}, stable {r.stable}, mu in "
                  f"[{num(r.mu_lower)}, {num(r.mu_upper)}]")
        s.row("stop_reason", self.stop_reason)
        if self.response_error > 1e-6:
            s.row("WARNING", f"frequency response error {num(self.response_error)} > 1e-6: "
                  "the mu bounds may be inaccurate")
        s.row("elapsed", f"{self.elapsed:.3g} s")
        return s
