"""Closed-loop checks shared by the analyses: the controller's shape, stability of a loop."""

from __future__ import annotations

import numpy as np

from ..errors import AssumptionError, ConfigError
from ._ss import StateSpaceArrays, as_arrays

__all__ = ["controller_arrays", "max_real", "stability_tol", "require_stable",
           "DESIGN_MODEL_NOTE"]

_EPS = np.finfo(float).eps

DESIGN_MODEL_NOTE = ("mu-analysis runs on the design model ({n} coordinates), as in the paper; "
                     "unmodelled higher modes are not covered by the certificate")


def controller_arrays(K, ny: int, nu: int) -> StateSpaceArrays:
    """The controller as arrays, checked to map the plant's ny measurements to nu controls."""
    if isinstance(K, str | bytes):
        raise ConfigError("controller", K, "must be a system (control.StateSpace, "
                          "(A, B, C, D)) or a gain matrix, not text")
    if np.isscalar(K) or isinstance(K, np.ndarray):
        try:
            Dk = np.atleast_2d(np.asarray(K, dtype=float))
        except (TypeError, ValueError):
            raise ConfigError("controller", K, "must be a gain matrix of numbers") from None
        K = (np.zeros((0, 0)), np.zeros((0, Dk.shape[1])), np.zeros((Dk.shape[0], 0)), Dk)
    k = as_arrays(K, "controller")
    if (k.noutputs, k.ninputs) != (nu, ny):
        raise ConfigError("controller", (k.noutputs, k.ninputs),
                          f"must map the plant's {ny} measurements y to its {nu} controls u "
                          f"(u = K y, so K is {nu} x {ny})")
    return k


def max_real(A: np.ndarray) -> float:
    """Largest real part of the eigenvalues of ``A`` (-inf for an empty matrix)."""
    return float(np.linalg.eigvals(A).real.max()) if A.size else -np.inf


def stability_tol(A: np.ndarray) -> float:
    """A pole with real part above -tol counts as (marginally) unstable."""
    return 1e3 * _EPS * max(1.0, float(np.abs(A).max()) if A.size else 1.0)


def require_stable(A: np.ndarray, what: str) -> float:
    """:func:`max_real` of a closed loop's ``A``; AssumptionError when it is not stable."""
    r = max_real(A)
    if r >= -stability_tol(A):
        raise AssumptionError(
            f"the controller does not stabilize the nominal {what} (closed-loop pole with real "
            f"part {r:.3g} 1/s): robustness is only defined around a stable nominal loop. "
            "Check the feedback sign (u = K y, positive feedback) or redesign the controller")
    return r

