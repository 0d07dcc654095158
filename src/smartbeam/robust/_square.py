"""Square (padded) form of a block structure, used internally by the mu algorithms.

Every block is embedded in a square ``k x k`` slot with ``k = max(rows, cols)``; ``M`` is
embedded in the padded ``N x N`` matrix ``Msq`` with ``Msq[cpos][:, rpos] = M``, and
``Delta`` in ``Dsq[rpos][:, cpos] = Delta``. Then ``det(I - Msq Dsq) = det(I - M Delta)``,
block norms are unchanged, so mu is unchanged; zero padding rows and columns do not change
the D-G upper-bound inequality either (see docs/mu.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..systems.blocks import ComplexFull, ComplexRepeated, RealRepeated, Structure

__all__ = ["Square", "square_form"]


@dataclass(frozen=True, eq=False)
class Square:
    kinds: tuple[str, ...]          # 'r' real repeated, 'c' complex repeated, 'f' full
    sizes: tuple[int, ...]          # slot sizes k_i
    slices: tuple[slice, ...]       # slot index ranges in padded coordinates
    rpos: np.ndarray                # padded positions of Delta rows (= M columns)
    cpos: np.ndarray                # padded positions of Delta columns (= M rows)
    structure: Structure

    @property
    def N(self) -> int:
        return int(sum(self.sizes))

    def pad(self, M: np.ndarray) -> np.ndarray:
        if self.structure.is_square:
            return np.asarray(M, dtype=complex)
        out = np.zeros((self.N, self.N), dtype=complex)
        out[np.ix_(self.cpos, self.rpos)] = M
        return out

    def unpad_delta(self, Dsq: np.ndarray) -> np.ndarray:
        if self.structure.is_square:
            return Dsq
        return Dsq[np.ix_(self.rpos, self.cpos)]


def square_form(s: Structure) -> Square:
    kinds, sizes, rpos, cpos = [], [], [], []
    start = 0
    for b in s.blocks:
        if isinstance(b, RealRepeated):
            kinds.append("r")
        elif isinstance(b, ComplexRepeated):
            kinds.append("c")
        else:
            assert isinstance(b, ComplexFull)
            kinds.append("f")
        r, c = b.shape
        k = max(r, c)
        sizes.append(k)
        rpos.extend(range(start, start + r))
        cpos.extend(range(start, start + c))
        start += k
    ends = np.cumsum([0, *sizes])
    slices = tuple(slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:], strict=True))
    return Square(tuple(kinds), tuple(sizes), slices, np.array(rpos, dtype=int),
                  np.array(cpos, dtype=int), s)
