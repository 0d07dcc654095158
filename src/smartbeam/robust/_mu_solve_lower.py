"""The lower-bound stage of :func:`smartbeam.robust.mu.solve`: closed forms for one block,
the exact small real search, else the power iteration and constrained search (in two stages
when the upper bound is computed too, so that it can end the search), each result verified."""

from __future__ import annotations

import numpy as np

from ..systems.blocks import ComplexFull, ComplexRepeated, RealRepeated, Structure
from . import _mu_closed_form as cf
from ._mu_lower import lower_bound, verify_perturbation
from ._mu_real import real_search

__all__ = ["lower_stage", "exact_test"]


def _closed_form_lower(Mn, s: Structure):
    if len(s.blocks) != 1:
        return None
    b = s.blocks[0]
    fun = {ComplexFull: cf.full_block, ComplexRepeated: cf.complex_repeated,
           RealRepeated: cf.real_repeated}[type(b)]
    mu, delta = fun(Mn)[:2]
    if delta is None:
        return None
    return mu, delta


def lower_stage(M, Mn, s: Structure, smax, wdelta, seed, max_time, lower_budget, lower_polish,
                staged: bool = False):
    """(lower bound, its verified perturbation or None, the small real search or None,
    ``rest``) of :func:`~smartbeam.robust.mu.solve`; ``Mn = M / smax``. With ``staged`` the
    search stops after the power iteration and ``rest(target)`` (target in units of ``Mn``)
    continues it, returning a better ``(lower, perturbation)`` or the same; else ``rest`` is
    None."""
    small, rest = None, None
    closed = _closed_form_lower(Mn, s)
    if closed is None:
        # two or three real scalars: exact edges / face scan (docs/mu.md)
        small = real_search(Mn, s)
    if small is not None and small.status != "unresolved":
        found = (small.lower, small.delta)
    elif closed is not None:
        found = closed
    else:
        kw = {"warm": wdelta, "seed": seed, "max_time": max_time, "max_starts": lower_budget,
              "polish": lower_polish}
        found = lower_bound(Mn, s, power_only=staged, **kw)
        if staged:
            first = found

            def rest(target):
                return _verified(M, s, smax, lower_bound(Mn, s, start=first, target=target,
                                                         **kw))
    return (*_verified(M, s, smax, found), small, rest)


def _verified(M, s: Structure, smax, found):
    """(lower, perturbation) of a search result ``(lower, delta)`` for ``M / smax`` if its
    perturbation, rescaled, is verified on ``M``; else (0, None)."""
    if found[1] is not None and found[0] > 1e-9:
        d = np.asarray(found[1], dtype=complex) / smax
        if verify_perturbation(M, d):
            return 1.0 / s.delta_norm(d), d
    return 0.0, None


def exact_test(small, upper: bool, beta: float, lo: float, method: str):
    """(upper bound, method text) of :func:`~smartbeam.robust.mu.solve` after the small real
    search ``small``."""
    if small.status == "zero" and upper and beta > 0:
        beta = 0.0
        method += ("; upper 0 by the exact test (the scalings do not certify it): "
                   + small.detail)
    elif small.status == "zero":
        method += ("; mu = 0 also by the exact test: " if upper else
                   "; mu = 0 by the exact test (upper bound not computed): ") + small.detail
    elif small.status in ("exact", "search"):
        method += "; lower bound: " + small.detail
    elif lo == 0 and beta > 0:
        method += "; lower bound 0 unresolved (mu may be 0 or not): " + small.detail
    return beta, method
