"""Damping matrices: Rayleigh (two modal ratios) or modal (ratio per mode).

The paper gives no damping; :class:`~smartbeam.RayleighDamping` with 1 % on modes 1 and 2 is
the documented default.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps

from ..errors import ConfigError
from .eigen import generalized_eigh
from .spec import ModalDamping, RayleighDamping

__all__ = ["damping_matrix", "rayleigh_coefficients", "rayleigh_fit"]


def rayleigh_coefficients(zeta1: float, zeta2: float, omega1: float, omega2: float):
    """alpha, beta of D = alpha M + beta K with zeta(omega) = alpha/(2 omega) + beta omega/2
    matching ``zeta1`` at ``omega1`` and ``zeta2`` at ``omega2`` (rad/s).

    Examples
    --------
    >>> a, b = rayleigh_coefficients(0.01, 0.01, 10.0, 60.0)
    >>> round(a / 20 + b * 10 / 2, 12), round(a / 120 + b * 60 / 2, 12)
    (0.01, 0.01)
    """
    A = np.array([[1 / (2 * omega1), omega1 / 2], [1 / (2 * omega2), omega2 / 2]])
    alpha, beta = np.linalg.solve(A, [zeta1, zeta2])
    return float(alpha), float(beta)


def rayleigh_fit(damping: RayleighDamping, M, K) -> tuple[float, float]:
    """(alpha, beta) of ``damping`` for the model (M, K): given directly or fitted.

    Examples
    --------
    >>> import numpy as np
    >>> a, b = rayleigh_fit(RayleighDamping(alpha=0.5, beta=1e-5), np.eye(2), np.eye(2))
    >>> a, b
    (0.5, 1e-05)
    """
    if damping.direct:
        return float(damping.alpha), float(damping.beta)
    n = M.shape[0]
    top = max(damping.modes)
    if top > n:
        raise ConfigError("damping.modes", damping.modes, f"the model has only {n} modes")
    lam, _ = generalized_eigh(K, M, top, vectors=False)
    w = np.sqrt(lam)
    i, j = (m - 1 for m in damping.modes)
    return rayleigh_coefficients(*damping.ratios, w[i], w[j])


def damping_matrix(damping, M, K):
    """Damping matrix of the same kind (dense or sparse) as ``M`` and ``K``."""
    n = M.shape[0]
    if isinstance(damping, RayleighDamping):
        alpha, beta = rayleigh_fit(damping, M, K)
        return alpha * M + beta * K
    if isinstance(damping, ModalDamping):
        if sps.issparse(M) and n > 5000:
            raise ConfigError("damping", "modal",
                              f"modal damping needs all {n} modes; use Rayleigh damping for "
                              "models with more than 5000 DOFs")
        Md = M.toarray() if sps.issparse(M) else M
        lam, phi = generalized_eigh(K, M, n)
        zeta = np.asarray(damping.ratios + damping.ratios[-1:] * max(0, n - len(damping.ratios)))
        MPhi = Md @ phi
        D = (MPhi * (2.0 * zeta[:n] * np.sqrt(lam))) @ MPhi.T
        D = 0.5 * (D + D.T)
        return sps.csr_array(D) if sps.issparse(M) else D
    raise ConfigError("damping", damping, "must be RayleighDamping or ModalDamping")
