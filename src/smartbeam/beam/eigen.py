"""Lowest eigenpairs of the generalized symmetric problem K phi = lambda M phi."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from .._threads import with_blas_threads

__all__ = ["generalized_eigh"]


@with_blas_threads
def generalized_eigh(K, M, n: int, vectors: bool = True):
    """The ``n`` smallest eigenvalues (ascending) and mass-normalized eigenvectors.

    Dense matrices solve the inverted pencil M phi = mu K phi (mu = 1/lambda) with LAPACK's
    ``eigh`` restricted to the largest mu: the low modes are then computed to full relative
    accuracy. (``eigh(K, M)`` reduces with the Cholesky factor of M and so has *absolute* error
    eps * lambda_max: on a 300-element beam, cond = 2e12, it moves f1 in the 5th digit.) The
    highest modes have relative error of about eps * lambda / lambda_min (1e-7 at 300
    elements), immaterial for vibration control. Sparse matrices use shift-invert Lanczos
    about 0 (K is positive definite for every supported boundary).

    Examples
    --------
    >>> lam, phi = generalized_eigh(np.diag([4.0, 1.0, 9.0]), np.eye(3), 2)
    >>> lam.tolist()
    [1.0, 4.0]
    """
    N = K.shape[0]
    n = int(min(n, N))
    if sps.issparse(K) and N > 2 * n + 20:
        lam, phi = spla.eigsh(sps.csc_array(K), k=n, M=sps.csc_array(M), sigma=0.0,
                              which="LM")
        order = np.argsort(lam)
        lam, phi = lam[order], phi[:, order]
        # mass-normalize (eigsh returns M-orthonormal vectors; enforce to round-off)
        phi = phi / np.sqrt(np.einsum("ij,ij->j", phi, M @ phi))
        return (lam, phi) if vectors else (lam, None)
    Kd = K.toarray() if sps.issparse(K) else np.asarray(K)
    Md = M.toarray() if sps.issparse(M) else np.asarray(M)
    sel = [N - n, N - 1]
    if vectors:
        mu, psi = sla.eigh(Md, Kd, subset_by_index=sel)
        lam, phi = 1.0 / mu[::-1], psi[:, ::-1]
        # psi is K-normalized (psi' K psi = I); rescale to M-normalized modes
        phi = phi * np.sqrt(lam)
        return lam, phi
    mu = sla.eigh(Md, Kd, subset_by_index=sel, eigvals_only=True)
    return 1.0 / mu[::-1], None
