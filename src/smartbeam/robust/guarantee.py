r"""Whole-axis guarantees for the mu sweeps: the ``guaranteed`` flag of
:func:`~smartbeam.mu_response`, :func:`~smartbeam.robstab` and
:func:`~smartbeam.robust_performance`.

A sweep certifies its upper bound at the frequencies it evaluates (a pole-aware grid refined
at the peaks, plus 0 and infinity). Between them a real-parameter mu can peak unseen (a
narrow spike or a discontinuity; docs/mu.md). With ``certify=True`` the sweep's peak is
followed by :func:`~smartbeam.robust.mu_interval.certify_axis`, which covers
:math:`[0, \infty]` with interval certificates (KYP pencils): first at the sweep's peak times
``1.05``, then, if that cover is incomplete (typically next to a real-mu kink), at the levels
``1.1``, ``1.25``, ``2`` and ``4`` times the peak. The first complete cover is the guarantee
:math:`\mu(M(j\omega)) \le` ``level`` for every :math:`\omega`. Each cover is bounded by a
count of intervals, so the answer does not depend on the machine's load; a cover stopped by
its (safety-net) time limit ends the attempt with ``guaranteed = False`` instead of trying a
higher level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .._frozen import Frozen
from .mu_interval import AxisCertificate, certify_axis

__all__ = ["Guarantee", "GRID_ONLY", "grid_only", "whole_axis", "LEVEL_FACTORS"]

#: the levels tried, as multiples of the sweep's peak upper bound
LEVEL_FACTORS = (1.02, 1.05, 1.1, 1.25, 2.0, 4.0)

GRID_ONLY = ("certified at the evaluated frequencies only (the grid, its refinements, 0 and "
             "infinity); pass certify=True for a whole-axis cover by interval certificates")


@dataclass(frozen=True, eq=False)
class Guarantee(Frozen):
    """Outcome of :func:`whole_axis`.

    Attributes
    ----------
    guaranteed : bool
        ``mu <= level`` holds on the whole frequency axis (certified).
    level : float
        The certified whole-axis level (nan when not guaranteed).
    text : str
        What was certified, or why not.
    certificate : AxisCertificate or None
        The last cover tried (its intervals and scalings).
    """

    guaranteed: bool
    level: float
    text: str
    certificate: AxisCertificate | None = None


def grid_only() -> Guarantee:
    """The flag of a sweep that was not asked to certify the whole axis."""
    return Guarantee(False, math.nan, GRID_ONLY)


def whole_axis(sys, blocks, peak: float, *, rtol: float = 1e-3, max_intervals: int = 300,
               max_time: float = 300.0) -> Guarantee:
    """Certify ``mu <= f * peak`` on the whole axis for the first f of :data:`LEVEL_FACTORS`
    whose cover completes (``max_intervals`` intervals per cover at most).

    ``peak`` is the sweep's largest certified upper bound; a zero peak is tried at a tiny
    positive level.
    """
    base = peak if peak > 0 else 1e-12
    last = None
    for f in LEVEL_FACTORS:
        c = certify_axis(sys, blocks, f * base, rtol=rtol, max_intervals=max_intervals,
                         max_time=max_time)
        last = c
        if c.guaranteed:
            return Guarantee(True, c.level, f"mu <= {c.level:.6g} certified on the whole "
                             f"frequency axis by {len(c.intervals)} interval certificates "
                             f"({f:g} x the sweep's peak {peak:.6g})", c)
        if c.reason.startswith("time limit"):
            break
    return Guarantee(False, math.nan, "whole-axis cover incomplete at every level tried "
                     f"(up to {f:g} x the peak): {last.reason}", last)
