r"""Uncertainty block structures for the structured singular value.

A structure is a sequence of blocks, each one of

* :class:`RealRepeated` ``(n)`` -- :math:`\delta I_n` with :math:`\delta` real,
* :class:`ComplexRepeated` ``(n)`` -- :math:`\delta I_n` with :math:`\delta` complex,
* :class:`ComplexFull` ``(rows, cols)`` -- a full complex ``rows x cols`` matrix.

MATLAB's ``BlockStructure`` array is accepted too (one row per block): ``[-n 0]`` is a real
repeated scalar of size ``n``, ``[n 0]`` a complex repeated scalar, ``[r c]`` with ``c > 0``
a full complex ``r x c`` block (so MATLAB's ``[1 1]`` is a complex scalar).

Dimension convention (MATLAB's): block ``i`` of :math:`\Delta` is ``rows_i x cols_i``, so
:math:`\Delta` is ``sum(rows) x sum(cols)`` and the matrix ``M`` analysed with it is
``sum(cols) x sum(rows)``: for ``M`` of shape ``(m, n)``, :math:`\Delta` is ``(n, m)`` and
:math:`I - M\Delta` is ``m x m``. Repeated blocks are square (``rows = cols = n``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import ConfigError

__all__ = ["RealRepeated", "ComplexRepeated", "ComplexFull", "Structure", "as_structure"]


def _check_size(name: str, value) -> int:
    try:
        ok = not isinstance(value, bool) and int(value) == value and int(value) >= 1
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ConfigError(name, value, "must be a positive integer")
    return int(value)


@dataclass(frozen=True)
class RealRepeated:
    """Repeated real scalar block :math:`\\delta I_n`, :math:`\\delta \\in \\mathbb{R}`.

    Examples
    --------
    >>> RealRepeated(3).shape
    (3, 3)
    """

    n: int

    def __post_init__(self):
        object.__setattr__(self, "n", _check_size("RealRepeated.n", self.n))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.n, self.n)


@dataclass(frozen=True)
class ComplexRepeated:
    """Repeated complex scalar block :math:`\\delta I_n`, :math:`\\delta \\in \\mathbb{C}`.

    Examples
    --------
    >>> ComplexRepeated(2).shape
    (2, 2)
    """

    n: int

    def __post_init__(self):
        object.__setattr__(self, "n", _check_size("ComplexRepeated.n", self.n))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.n, self.n)


@dataclass(frozen=True)
class ComplexFull:
    """Full complex block of shape ``rows x cols`` (non-square allowed).

    Examples
    --------
    >>> ComplexFull(4, 2).shape
    (4, 2)
    """

    rows: int
    cols: int

    def __post_init__(self):
        object.__setattr__(self, "rows", _check_size("ComplexFull.rows", self.rows))
        object.__setattr__(self, "cols", _check_size("ComplexFull.cols", self.cols))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)


Block = RealRepeated | ComplexRepeated | ComplexFull


def _block_from_row(row, i: int) -> Block:
    given = np.asarray(row).tolist()
    r, c = (float(x) for x in row)
    if not (np.isfinite(r) and np.isfinite(c)) or r != int(r) or c != int(c) or r == 0 \
            or c < 0:
        raise ConfigError(f"blocks[{i}]", given, "a MATLAB BlockStructure row must be "
                          "[-n 0] (real repeated), [n 0] (complex repeated) or [r c] (full)")
    r, c = int(r), int(c)
    if c == 0:
        return RealRepeated(-r) if r < 0 else ComplexRepeated(r)
    if r < 0:
        raise ConfigError(f"blocks[{i}]", given, "a full block [r c] needs r > 0")
    return ComplexFull(r, c)


@dataclass(frozen=True, eq=False)
class Structure:
    """A validated block structure with the index bookkeeping used by the algorithms.

    ``row_slices[i]`` indexes the rows of :math:`\\Delta` (columns of ``M``) owned by block
    ``i``; ``col_slices[i]`` the columns of :math:`\\Delta` (rows of ``M``).
    """

    blocks: tuple[Block, ...]

    @cached_property
    def delta_shape(self) -> tuple[int, int]:
        return (sum(b.shape[0] for b in self.blocks), sum(b.shape[1] for b in self.blocks))

    @cached_property
    def m_shape(self) -> tuple[int, int]:
        """Shape ``(m, n)`` that ``M`` must have."""
        n, m = self.delta_shape
        return (m, n)

    @cached_property
    def row_slices(self) -> tuple[slice, ...]:
        return _slices([b.shape[0] for b in self.blocks])

    @cached_property
    def col_slices(self) -> tuple[slice, ...]:
        return _slices([b.shape[1] for b in self.blocks])

    @cached_property
    def is_square(self) -> bool:
        return all(b.shape[0] == b.shape[1] for b in self.blocks)

    @cached_property
    def has_real(self) -> bool:
        return any(isinstance(b, RealRepeated) for b in self.blocks)

    @cached_property
    def has_complex(self) -> bool:
        return any(not isinstance(b, RealRepeated) for b in self.blocks)

    def to_matlab(self) -> np.ndarray:
        """The MATLAB ``BlockStructure`` array of this structure."""
        rows = []
        for b in self.blocks:
            if isinstance(b, RealRepeated):
                rows.append([-b.n, 0])
            elif isinstance(b, ComplexRepeated):
                rows.append([b.n, 0])
            else:
                rows.append([b.rows, b.cols])
        return np.array(rows, dtype=int).reshape(-1, 2)

    def delta(self, parts: Sequence) -> np.ndarray:
        """Assemble the block-diagonal :math:`\\Delta` from per-block values.

        ``parts[i]`` is a scalar for a repeated block, a ``rows x cols`` array for a full one.
        """
        out = np.zeros(self.delta_shape, dtype=complex)
        for b, rs, cs, p in zip(self.blocks, self.row_slices, self.col_slices, parts,
                                strict=True):
            if isinstance(b, ComplexFull):
                out[rs, cs] = np.asarray(p, dtype=complex).reshape(b.shape)
            else:
                out[rs, cs] = complex(p) * np.eye(b.n)
        return out

    def delta_norm(self, delta: np.ndarray) -> float:
        """:math:`\\bar\\sigma(\\Delta)`, the largest of the block norms."""
        norms = [np.linalg.norm(delta[rs, cs], 2) if isinstance(b, ComplexFull)
                 else abs(delta[rs.start, cs.start])
                 for b, rs, cs in zip(self.blocks, self.row_slices, self.col_slices,
                                      strict=True)]
        return float(max(norms))

    def check_matrix(self, M) -> np.ndarray:
        """Return ``M`` as a complex array, checked against the structure's dimensions."""
        given = np.shape(M)
        M = np.atleast_2d(np.asarray(M, dtype=complex))
        if M.ndim != 2 or M.shape != self.m_shape:
            raise ConfigError("M", given, f"must have shape {self.m_shape} = (sum of block "
                              "column counts, sum of block row counts) for this structure")
        if not np.all(np.isfinite(M)):
            raise ConfigError("M", "non-finite", "M has NaN or infinite entries")
        return M


def _slices(sizes) -> tuple[slice, ...]:
    ends = np.cumsum([0, *sizes])
    return tuple(slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:], strict=True))


def as_structure(blocks) -> Structure:
    """Validate a block structure given as blocks or as a MATLAB BlockStructure array.

    Examples
    --------
    >>> s = as_structure([[-2, 0], [1, 1], [4, 2]])
    >>> s.blocks
    (RealRepeated(n=2), ComplexFull(rows=1, cols=1), ComplexFull(rows=4, cols=2))
    >>> s.m_shape
    (5, 7)
    """
    if isinstance(blocks, Structure):
        return blocks
    if isinstance(blocks, RealRepeated | ComplexRepeated | ComplexFull):
        blocks = [blocks]
    if blocks is None or isinstance(blocks, str | bytes) or not (
            isinstance(blocks, Sequence | np.ndarray) or hasattr(blocks, "__iter__")):
        raise ConfigError("blocks", blocks, "expected a list of RealRepeated, ComplexRepeated "
                          "and ComplexFull blocks or a MATLAB BlockStructure (k x 2) array")
    if isinstance(blocks, np.ndarray) and blocks.ndim == 2 and blocks.shape[0] == 0:
        raise ConfigError("blocks", blocks.tolist(), "the structure needs at least one block")
    if isinstance(blocks, np.ndarray) or (
            isinstance(blocks, Sequence) and len(blocks) > 0
            and all(isinstance(r, Sequence | np.ndarray) for r in blocks)):
        arr = np.asarray(blocks)
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise ConfigError("blocks", arr.shape, "a MATLAB BlockStructure must be k x 2")
        return Structure(tuple(_block_from_row(r, i) for i, r in enumerate(arr)))
    blocks = tuple(blocks)
    if not blocks:
        raise ConfigError("blocks", blocks, "the structure needs at least one block")
    for i, b in enumerate(blocks):
        if not isinstance(b, RealRepeated | ComplexRepeated | ComplexFull):
            raise ConfigError(f"blocks[{i}]", b, "expected RealRepeated, ComplexRepeated or "
                              "ComplexFull (or a MATLAB BlockStructure array)")
    return Structure(blocks)
