"""The actuator-placement axis of a sweep: ``choose`` of ``candidates`` equal beam segments.

``placement = { candidates = 8, choose = 4, sample = 0, seed = 1 }`` cuts the beam into 8 equal
segments (numbered 0 at the root), each a candidate position for one patch pair of the study's
patch width and thickness; a point places 4 of them: every combination (``sample = 0``) or
``sample`` seeded random ones.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from ..errors import ConfigError

__all__ = ["Placement", "MAX_COMBINATIONS"]

MAX_COMBINATIONS = 1_000_000


def _int(path, value, low):
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(path, value, f"must be an integer >= {low}")
    return value


@dataclass(frozen=True)
class Placement:
    """Choose ``choose`` of ``candidates`` equal beam segments for the patch pairs.

    ``sample = 0`` takes every combination (in lexicographic order); ``sample = n`` takes n
    distinct random combinations drawn with ``numpy.random.default_rng(seed)``.

    Examples
    --------
    >>> p = Placement(candidates=8, choose=4)
    >>> len(p.combinations()), p.combinations()[0]
    (70, (0, 1, 2, 3))
    >>> Placement(candidates=8, choose=4, sample=5, seed=1).combinations()[0]
    (2, 3, 5, 7)
    """

    candidates: int
    choose: int
    sample: int = 0
    seed: int = 1

    def __post_init__(self):
        c = _int("sweep.placement.candidates", self.candidates, 1)
        _int("sweep.placement.choose", self.choose, 1)
        if self.choose > c:
            raise ConfigError("sweep.placement.choose", self.choose,
                              f"must be <= candidates = {c}")
        _int("sweep.placement.sample", self.sample, 0)
        _int("sweep.placement.seed", self.seed, 0)
        if self.sample > self.total:
            raise ConfigError("sweep.placement.sample", self.sample,
                              f"exceeds the {self.total} combinations of {self.choose} of {c} "
                              "segments; sample = 0 takes every one")
        if self.sample == 0 and self.total > MAX_COMBINATIONS:
            raise ConfigError("sweep.placement", (c, self.choose),
                              f"has {self.total} combinations; set sample = n to draw n of them")

    @property
    def total(self) -> int:
        """Number of combinations, C(candidates, choose)."""
        return math.comb(self.candidates, self.choose)

    def combinations(self) -> tuple[tuple[int, ...], ...]:
        """The segment indices of each point's patches, ascending within a point."""
        if self.sample == 0 or self.sample >= self.total:
            return tuple(itertools.combinations(range(self.candidates), self.choose))
        import numpy as np

        rng, seen, out = np.random.default_rng(self.seed), set(), []
        for _ in range(100 * self.sample):  # bounded: sample < total, so duplicates are rare
            combo = tuple(sorted(int(i) for i in rng.choice(self.candidates, self.choose,
                                                            replace=False)))
            if combo not in seen:
                seen.add(combo)
                out.append(combo)
                if len(out) == self.sample:
                    break
        return tuple(out)

    def patches(self, combo, length, width, thickness) -> list[dict]:
        """``[[patches]]`` tables for the segments ``combo`` of a beam of ``length``."""
        c = self.candidates
        return [{"start": length * j / c, "end": length if j == c - 1 else length * (j + 1) / c,
                 "width": width, "thickness": thickness} for j in combo]
