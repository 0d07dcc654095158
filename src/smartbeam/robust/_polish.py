"""Polish of a mu sweep's per-frequency upper bounds: best first, down to the floor.

After a sweep every frequency ``x`` carries a certified upper bound ``ups[x]``, many of them
loose (a few warm-started Newton steps). The peak of the sweep is the largest of them, so
only the largest ones need work. :func:`polish` repeatedly takes the largest value and
lowers it, cheapest way first:

1. the scalings of the nearest already solved frequencies, re-certified at ``x`` (one
   generalized eigenvalue problem each);
2. a diagonal D-G solve (warm-started from the last one at ``x``: the sweep's own solve
   there, ``seeds``, if it made one), stopped as soon as it is below the runner-up (the
   value that would then be the largest);
3. a solve with full Hermitian scalings on repeated blocks (tighter for real repeated
   blocks), stopped likewise at the central point of the barrier level that first gets
   below the runner-up (its scalings then re-certify the nearby frequencies well).

A solve that stopped at its target is *resumable*: when its frequency becomes the largest
again (because the others were lowered below it) it is resumed with the new target. The
polish ends when the largest value is a converged full-scaling bound (it is then the
sweep's peak, to ``rtol``), when it is within ``rtol`` of ``floor`` (a verified lower bound
on the peak: no upper bound can go below it), or when a count is spent. Every value stays a
certified upper bound at its frequency; counts, not clocks, bound the work, so the result
does not depend on the machine's load (``max_time`` is only a safety net).
"""

from __future__ import annotations

import heapq
import time
from typing import NamedTuple

import numpy as np

from ..systems.blocks import as_structure
from ..systems.freqresp import freqresp
from .mu import MuBounds, recertify
from .mu import solve as mu_solve

__all__ = ["polish"]


def _distance(x: float, y: float) -> float:
    return abs(np.log(y / x)) if x > 0 and y > 0 else abs(y - x)


class _Point(NamedTuple):
    """What is known at one frequency: the last solve's bounds, its stage (1 diagonal, 2
    full) and whether it converged (did not stop at a target)."""

    bounds: MuBounds
    stage: int
    converged: bool


def _recertified(g, structure, x: float, solved: dict, need: float):
    """(value, frequency): the smallest value that the scalings of the nearest solved
    frequencies (the two nearest full-scaling ones first, then the two nearest) certify at
    ``x`` and whose scalings they are; (inf, None) if none. Stops at the first at or below
    ``need``."""
    best, src = np.inf, None
    near = sorted((y for y in solved if y != x), key=lambda y: _distance(x, y))
    full = [y for y in near if solved[y].stage == 2][:2]      # the tighter scalings first
    for y in full + [y for y in near[:2] if y not in full]:
        b = recertify(g, structure, solved[y].bounds)
        if b is not None and b.upper < best:
            best, src = b.upper, y
            if best <= need:
                break
    return best, src


def _start(x: float, pt, solved: dict):
    """Warm start of a solve at ``x``: its own last solve, else the nearest solved point's
    (the solver keeps the better of it and its cold start)."""
    if pt is not None:
        return pt.bounds
    if not solved:
        return None
    return solved[min(solved, key=lambda y: _distance(x, y))].bounds


class _Polisher:
    """The state of one :func:`polish`: the values ``ups``, the solved points, the counts,
    the goal (floor x (1 + rtol)) and the safety-net deadline."""

    def __init__(self, s, blocks, ups: dict, rtol: float, floor: float, max_time: float,
                 seeds: dict):
        self.s, self.blocks, self.structure = s, blocks, as_structure(blocks)
        self.seeds = seeds
        self.ups, self.rtol, self.floor = ups, rtol, floor
        self.goal = floor * (1 + rtol)
        self.t_end = time.monotonic() + max_time
        self.solved: dict[float, _Point] = {}
        self.count = {"diag": 0, "full": 0, "recertified": 0, "newton": 0}

    def _g(self, x: float):
        return freqresp(self.s, [x])[..., 0]

    def _solve(self, g, target: float, full: bool, warm):
        # a full solve returns the central point of the barrier level that first gets below
        # the target: scalings deep inside the feasible set, which still certify a low value
        # at the nearby frequencies they are re-certified on (the first point below the
        # target, at the feasible set's edge, certified up to 0.06 % more 0.006 rad/s away)
        b = mu_solve(g, self.blocks, rtol=self.rtol, lower=False, target=target,
                     full=full, warm_start=warm, centered=full)
        state = b._state[0]
        self.count["newton"] += 0 if state is None else state.newton
        return b

    def chain(self, max_diag: int) -> None:
        """Stage 1: the frequencies above the goal in ascending order, each either
        certified by the last solved frequency's scalings or solved (diagonal D-G,
        warm-started from it) until below the goal or converged."""
        ups, count, last = self.ups, self.count, None
        for x in sorted(x for x, v in ups.items() if v > self.goal):
            if count["diag"] >= max_diag or time.monotonic() > self.t_end:
                return
            g = self._g(x)
            if last is not None:
                b = recertify(g, self.structure, last)
                if b is not None and b.upper < ups[x]:
                    ups[x] = b.upper
                    count["recertified"] += 1
                    if b.upper <= self.goal:
                        continue
            count["diag"] += 1
            b = self._solve(g, self.goal, False, self.seeds.get(x, last))
            self.solved[x] = _Point(b, 1, b.upper > self.goal * (1 + 1e-9))
            ups[x] = min(ups[x], b.upper)
            last = b

    def best_first(self, max_diag: int, max_full: int) -> None:
        """Stage 2: lower the largest value (neighbours' scalings, then a diagonal, then a
        full solve, each down to the runner-up; resumed when it is the largest again) until
        it is within the goal, a converged full bound, or the counts are spent."""
        ups, solved, count = self.ups, self.solved, self.count
        tried: dict = {}    # frequency -> number of solved points when its scalings were tried
        lent: dict = {}     # frequency -> the full-scaling neighbour whose scalings certified it
        while time.monotonic() < self.t_end:
            top = heapq.nlargest(2, ups, key=ups.get)
            x = top[0]
            if ups[x] <= self.goal:
                return
            runner = max(ups[top[1]] if len(top) > 1 else 0.0, self.goal)
            if runner >= ups[x] * (1 - 1e-9):
                # a tie (a flat top: golden-search points sharing one value): getting below
                # the runner-up would ask for no progress, so ask for the polish's tolerance
                runner = max(ups[x] * (1 - self.rtol), self.goal)
            pt = solved.get(x)
            if pt is not None and pt.stage == 2 and pt.converged:
                return                      # a converged full bound is the peak
            g = self._g(x)
            if tried.get(x) != len(solved):
                tried[x] = len(solved)
                v, src = _recertified(g, self.structure, x, solved, runner)
                if v < ups[x]:
                    ups[x] = v
                    count["recertified"] += 1
                    if solved[src].stage == 2:
                        lent[x] = src
                    if v <= runner:
                        continue
            stage = 1 if pt is None or (pt.stage == 1 and not pt.converged) else 2
            if stage == 1 and count["diag"] >= max_diag:
                stage = 2
            if stage == 2 and count["full"] >= max_full:
                return
            count["diag" if stage == 1 else "full"] += 1
            warm = _start(x, pt, solved)
            if stage == 2 and (pt is None or pt.stage == 1) and x in lent:
                warm = solved[lent[x]].bounds     # a neighbour's full scalings: closer
            b = self._solve(g, runner, stage == 2, warm)
            converged = b.upper > runner * (1 + 1e-9)
            if pt is not None and b.upper > pt.bounds.upper:     # keep the better state
                b = pt.bounds
            solved[x] = _Point(b, stage, converged)
            ups[x] = min(ups[x], b.upper)

    def finish(self) -> None:
        """The largest value, if a target stopped it (or it was never solved), solved once
        more to convergence (diagonal scalings; the target is the floor, below which it
        cannot go): the peak is then a converged bound, whatever path the sweep took."""
        ups = self.ups
        x = max(ups, key=ups.get)
        pt = self.solved.get(x)
        if (pt is not None and pt.converged) or ups[x] <= self.floor:
            return
        self.count["diag"] += 1
        b = self._solve(self._g(x), self.floor, False, _start(x, pt, self.solved))
        ups[x] = min(ups[x], b.upper)


def polish(s, blocks, ups: dict, rtol: float, floor: float = 0.0, *, max_diag: int = 150,
           max_full: int = 60, max_time: float = 120.0, chain: bool = True,
           seeds: dict | None = None) -> dict:
    """Lower the largest values of ``ups`` (``{omega: certified upper bound}``) in place.

    ``chain``: first visit every frequency above the goal in ascending order (cheap when
    many frequencies sit just above the floor, as on the wide flat real-mu plateaus of
    robust stability); else best first only (a smooth curve with few large values). The
    peak is polished to a tenth of the sweep's ``rtol``.

    ``seeds``: ``{omega: MuBounds}`` of diagonal solves the sweep already made (its golden
    searches), the warm starts of the solves at those frequencies (a resumed solve, not a
    new one from a neighbour's scalings).

    Returns the counts ``{"diag": ..., "full": ..., "recertified": ..., "newton": ...}`` of
    work done (solves, re-certifications, Newton steps).
    """
    p = _Polisher(s, blocks, ups, 0.1 * rtol, floor, max_time, seeds or {})
    if chain:
        p.chain(max_diag)
    p.best_first(max_diag, max_full)
    p.finish()
    return p.count
