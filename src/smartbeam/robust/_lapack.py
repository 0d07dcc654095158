"""Thin, bit-identical fast paths for the small dense kernels of the mu iterations.

The mu lower-bound iterations call LU solves and vector norms on 10-200 element operands tens
of thousands of times per sweep; at that size scipy's and NumPy's Python-level argument
handling (batching wrappers, dtype dispatch) costs more than the arithmetic. These helpers
call the same LAPACK routine (``?getrs``) and evaluate the same formula as
``scipy.linalg.lu_solve(..., check_finite=False)`` and ``numpy.linalg.norm(x)`` for a 1-D
``x``, so results are bit-identical; they only skip the wrappers.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import get_lapack_funcs

__all__ = ["eigvalsh_general", "lu_factor", "lu_solve", "vnorm"]

_GETRS: dict = {}
_GETRF: dict = {}
_GVD: dict = {}


def lu_factor(a: np.ndarray):
    """``scipy.linalg.lu_factor(a, check_finite=False)`` of a square ndarray, without the
    singular-matrix warning (a zero pivot is left in ``lu``, as scipy does). Raises
    ``ValueError`` on an illegal argument."""
    getrf = _GETRF.get(a.dtype.char)
    if getrf is None:
        getrf = _GETRF[a.dtype.char] = get_lapack_funcs(("getrf",), (a,))[0]
    lu, piv, info = getrf(a, overwrite_a=False)
    if info < 0:
        raise ValueError(f"illegal value in {-info}th argument of internal getrf")
    return lu, piv


def lu_solve(lu_and_piv, b: np.ndarray, trans: int = 0) -> np.ndarray:
    """``scipy.linalg.lu_solve(lu_and_piv, b, trans, check_finite=False)`` for a 1-D or 2-D
    ndarray ``b`` (not overwritten)."""
    lu, piv = lu_and_piv
    key = (lu.dtype.char, b.dtype.char)
    getrs = _GETRS.get(key)
    if getrs is None:
        getrs = _GETRS[key] = get_lapack_funcs(("getrs",), (lu, b))[0]
    x, info = getrs(lu, piv, b, trans=trans, overwrite_b=False)
    if info != 0:
        raise ValueError(f"illegal value in {-info}th argument of internal getrs")
    return x


def eigvalsh_general(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``scipy.linalg.eigh(a, b, eigvals_only=True)`` for square ndarrays of one shape: the
    same LAPACK driver (``?sygvd`` / ``?hegvd``, lower triangle, ``itype=1``), so the same
    eigenvalues; raises ``ValueError`` on non-finite input and ``LinAlgError`` where scipy
    does (``b`` not positive definite, no convergence)."""
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("array must not contain infs or NaNs")
    key = (a.dtype.char, b.dtype.char)
    gvd = _GVD.get(key)
    if gvd is None:
        name = "hegvd" if np.iscomplexobj(a) or np.iscomplexobj(b) else "sygvd"
        gvd = _GVD[key] = get_lapack_funcs((name,), (a, b))[0]
    w, _, info = gvd(a=a, b=b, uplo="L", jobz="N", itype=1, overwrite_a=0, overwrite_b=0)
    if info != 0:
        raise np.linalg.LinAlgError(f"generalized Hermitian eigenvalue problem: LAPACK info "
                                    f"{info} (b not positive definite, or no convergence)")
    return w


def vnorm(x: np.ndarray) -> float:
    """``numpy.linalg.norm(x)`` of a 1-D float or complex ndarray (same formula)."""
    if x.dtype.kind == "c":
        xr, xi = x.real, x.imag
        return math.sqrt(xr.dot(xr) + xi.dot(xi))
    return math.sqrt(x.dot(x))
