"""One solve's scalings re-certified on many matrices at once (the sweeps' pass 1).

:func:`~smartbeam.robust.mu.recertify` for a stack: with the scalings of one
:class:`~smartbeam.robust.mu.MuBounds` (D fixed, G proportional to each matrix's
sigma_max, as :func:`~smartbeam.robust.mu.solve` normalizes them), the smallest certified
beta of every matrix from one stacked Hermitian eigenvalue problem (the generalized problem
reduced by the Cholesky factor of D_right), and the certificate's residual recomputed at
that beta, stacked too.
"""

from __future__ import annotations

import numpy as np

from ..systems.blocks import Structure
from ._square import square_form
from ._svd import svd
from .mu import _INFLATE, CERT_TOL, MuBounds, MuScalings, _scalings_from_state

__all__ = ["recertify_many"]


def _lam_max(Li, A):
    """Largest eigenvalue of Li A_k Li^* for the stack A."""
    H = Li @ A @ Li.conj().T
    return np.linalg.eigvalsh(0.5 * (H + np.swapaxes(H.conj(), 1, 2)))[:, -1]


def recertify_many(G: np.ndarray, s: Structure, bounds: MuBounds, smax=None):
    """Upper bounds on ``mu(G[:, :, k])`` certified by the scalings of ``bounds``.

    Parameters
    ----------
    G : (m, n, K) ndarray
        The matrices (e.g. a frequency response), checked against ``s`` by the caller.
    s : Structure
        Their block structure (that of ``bounds``).
    bounds : MuBounds
        A result of :func:`~smartbeam.robust.mu.solve` at a nearby matrix.
    smax : (K,) array_like, optional
        sigma_max of each matrix, if known.

    Returns
    -------
    upper : (K,) ndarray
        The certified bounds; inf where the scalings certify nothing below sigma_max (or
        the certificate's residual fails), as :func:`~smartbeam.robust.mu.recertify`
        returns None there.
    make : callable
        ``make(k)`` is the :class:`~smartbeam.robust.mu.MuBounds` of a finite ``upper[k]``
        (built on demand: a sweep keeps only some of them).
    """
    st = bounds._state[0]
    K = G.shape[2]
    Ms = np.ascontiguousarray(np.moveaxis(G, -1, 0))
    smax = svd(Ms, compute_uv=False)[:, 0] if smax is None else np.asarray(smax, float)
    fail = np.full(K, np.inf)
    if st is None or K == 0:
        return fail, None
    sc = _scalings_from_state(square_form(s), st, 1.0)     # G for sigma_max = 1
    DL, DR, G0 = sc.D_left, sc.D_right, sc.G
    try:
        Li = np.linalg.inv(np.linalg.cholesky(DR))
    except np.linalg.LinAlgError:
        return fail, None
    Mh = np.swapaxes(Ms.conj(), 1, 2)
    GM = smax[:, None, None] * (G0 @ Ms)
    A = Mh @ DL @ Ms + 1j * (GM - np.swapaxes(GM.conj(), 1, 2))
    lam = _lam_max(Li, A)
    zero = lam < -CERT_TOL * smax**2              # the LMI holds at beta = 0
    beta = np.where(zero, 0.0, np.sqrt(np.maximum(lam, 0.0)) * _INFLATE)
    resid = np.where(zero, lam, _lam_max(Li, A - (beta**2)[:, None, None] * DR))
    ok = np.isfinite(lam) & (resid <= CERT_TOL * smax**2) & (beta < smax) & (smax > 0)

    def make(k: int) -> MuBounds:
        return MuBounds(float(beta[k]), 0.0, None, MuScalings(DL, DR, smax[k] * G0), s,
                        float(smax[k]), float(resid[k]),
                        "D-G scaling (from a nearby frequency)", (st, None))

    return np.where(ok, beta, np.inf), make
