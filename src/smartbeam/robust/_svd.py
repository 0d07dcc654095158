"""Singular value decompositions that do not fail on finite input.

NumPy's SVD is LAPACK ``gesdd`` (divide and conquer), which can report non-convergence on
finite, badly scaled matrices (seen on a 172 x 172 robust-performance matrix of the
25-element beam). Then the QR-iteration driver ``gesvd`` is used for that matrix.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

__all__ = ["svd", "norm2"]


def _gesvd(A, compute_uv):
    return sla.svd(A, compute_uv=compute_uv, lapack_driver="gesvd", check_finite=False)


def _one(A, compute_uv):
    try:
        return np.linalg.svd(A, compute_uv=compute_uv)
    except np.linalg.LinAlgError:
        return _gesvd(A, compute_uv)


def svd(A, compute_uv: bool = True):
    """``np.linalg.svd`` of a matrix or a stack (..., m, n), with a ``gesvd`` fallback."""
    A = np.asarray(A)
    try:
        return np.linalg.svd(A, compute_uv=compute_uv)
    except np.linalg.LinAlgError:
        if A.ndim == 2:
            return _gesvd(A, compute_uv)
    parts = [_one(a, compute_uv) for a in A.reshape(-1, *A.shape[-2:])]
    lead = A.shape[:-2]
    if not compute_uv:
        return np.stack(parts).reshape(*lead, -1)
    return tuple(np.stack([p[i] for p in parts]).reshape(*lead, *parts[0][i].shape)
                 for i in range(3))


def norm2(A) -> float:
    """Spectral norm of a matrix."""
    A = np.asarray(A)
    if A.size == 0:
        return 0.0
    return float(svd(A, compute_uv=False)[0])
