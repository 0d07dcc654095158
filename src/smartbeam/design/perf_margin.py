"""Robust-performance margin of a closed loop (MATLAB's ``musynperf``)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._frozen import Frozen
from .._summary_repr import Summary, SummaryRepr, num
from .._threads import with_blas_threads
from ..errors import ConfigError
from ..systems._ss import as_arrays
from ..systems.blocks import ComplexFull, as_structure
from ._scaled import require_stable_strict
from .musyn import certified_peak

__all__ = ["PerformanceMargin", "musynperf"]


@dataclass(frozen=True, eq=False, repr=False)
class PerformanceMargin(SummaryRepr, Frozen):
    """Robust-performance margin :math:`1/\\mu`: ``lower = 1/mu_upper`` (certified: the
    uncertainty box may grow by this factor, with the performance level divided by it,
    before robust performance can fail), ``upper = 1/mu_lower`` (a perturbation of that
    size that violates it exists); ``critical_frequency`` where mu peaks (rad/s)."""

    lower: float
    upper: float
    critical_frequency: float
    mu_upper: float
    mu_lower: float
    elapsed: float

    def _summary(self) -> Summary:
        s = Summary(f"PerformanceMargin: [{num(self.lower)}, {num(self.upper)}] at "
                    f"{num(self.critical_frequency)} rad/s")
        s.row("mu", f"[{num(self.mu_lower)}, {num(self.mu_upper)}]")
        return s


@with_blas_threads
def musynperf(closed_loop, blocks, *, rtol: float = 1e-3,
              max_time: float = 600.0) -> PerformanceMargin:
    """Robust-performance margin of a closed loop (MATLAB's ``musynperf``).

    Parameters
    ----------
    closed_loop : control.StateSpace or (A, B, C, D)
        Stable; inputs [w_Delta; w], outputs [z_Delta; z] (e.g. ``MusynResult.closed_loop``).
    blocks : block structure
        Uncertainty blocks then the full complex performance block (as for
        :func:`~smartbeam.musyn`).

    Returns
    -------
    PerformanceMargin

    Examples
    --------
    >>> import smartbeam as sb
    >>> N = ([[-1.0]], [[1.0, 1.0]], [[0.5], [1.0]], [[0.0, 0.0], [0.0, 0.0]])
    >>> m = sb.musynperf(N, [[1, 1], [1, 1]])        # mu = 1.5 at omega = 0
    >>> round(m.lower, 3), round(m.upper, 3)
    (0.667, 0.667)
    """
    t0 = time.monotonic()
    st = as_structure(blocks)
    if not isinstance(st.blocks[-1], ComplexFull):
        raise ConfigError("blocks", st.to_matlab().tolist(), "the last block must be the "
                          "full complex performance block")
    N = as_arrays(closed_loop, "closed_loop")
    require_stable_strict(N.A)
    up, lo, wpk, _ = certified_peak(N, st, rtol, max_time)
    return PerformanceMargin(1.0 / up if up > 0 else np.inf, 1.0 / lo if lo > 0 else np.inf,
                             float(wpk), float(up), float(lo), time.monotonic() - t0)
