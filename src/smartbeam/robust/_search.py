"""One-dimensional searches shared by the mu frequency sweeps."""

from __future__ import annotations

import numpy as np

__all__ = ["golden_max"]


def golden_max(f, a: float, b: float, iters: int = 30):
    """Golden-section search for a maximum of ``f(x)[0]`` on ``[a, b]``: ``(x, f(x))`` of the
    best of the two final interior points (``f`` returns a tuple whose first item is the
    value)."""
    g = (np.sqrt(5) - 1) / 2
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iters):
        if fc[0] > fd[0]:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return (c, fc) if fc[0] > fd[0] else (d, fd)
