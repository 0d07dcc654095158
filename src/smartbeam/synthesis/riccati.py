r"""Algebraic Riccati equations through the stable invariant subspace of a Hamiltonian.

The equation :math:`A^T X + X A + X R X + Q = 0` (``R``, ``Q`` symmetric, ``R`` indefinite
allowed, as in H-infinity synthesis) has the stabilizing solution
:math:`X = U_{21} U_{11}^{-1}` when the Hamiltonian

.. math:: H = \begin{bmatrix} A & R \\ -Q & -A^T \end{bmatrix}

has no eigenvalues on the imaginary axis and :math:`U_{11}` is invertible, where the columns
of :math:`[U_{11}; U_{21}]` span the stable invariant subspace of ``H`` (Zhou, Doyle & Glover,
*Robust and Optimal Control*, 1996, ch. 13 "dom(Ric)"). The subspace is computed by an ordered
real Schur form of the diagonally balanced Hamiltonian (Arnold & Laub, Proc. IEEE 72, 1984):
an unsorted Schur form, the imaginary-axis test on its eigenvalues, then LAPACK ``trsen``
moves the stable ones to the top. Balancing is a similarity, so the subspace is mapped back
exactly.

This module never raises for a Riccati equation without a stabilizing solution: it returns a
:class:`RiccatiSolution` whose ``ok`` is False and whose ``reason`` says why, because inside a
gamma iteration "no solution" is an ordinary answer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .._frozen import Frozen

__all__ = ["RiccatiSolution", "solve_hamiltonian_are", "care_residual"]

#: eigenvalues with |Re| <= AXIS_RTOL |lambda| + 10 eps ||H|| count as on the imaginary axis
AXIS_RTOL = 1e-8
#: U11 with reciprocal condition number below this counts as singular (X does not exist)
RCOND_MIN = 1e-13


@dataclass(frozen=True, eq=False)
class RiccatiSolution(Frozen):
    """Outcome of :func:`solve_hamiltonian_are`.

    ``X`` is None unless ``ok``; ``axis_gap`` is min |Re(lambda)| / tol(lambda) over the
    Hamiltonian's eigenvalues (> 1 means off the axis; tol = AXIS_RTOL |lambda| +
    10 eps ||H||); ``rcond`` the reciprocal condition number of U11.
    """

    ok: bool
    X: np.ndarray | None
    reason: str
    axis_gap: float
    rcond: float


def _balance(H):
    """Diagonal balancing H_b = S^{-1} H S; returns (H_b, s) with S = diag(s).

    LAPACK gebal's scale factors can overflow on extremely badly scaled matrices (scipy then
    warns "invalid value encountered in cast"); the unbalanced H is used in that case."""
    with np.errstate(invalid="ignore", over="ignore"):
        Hb, (s, _perm) = sla.matrix_balance(H, permute=False, separate=True)
    if not (np.all(np.isfinite(s)) and np.all(s > 0) and np.all(np.isfinite(Hb))):
        return H, np.ones(H.shape[0])
    return Hb, s


def solve_hamiltonian_are(A, R, Q, *, balance=True) -> RiccatiSolution:
    r"""Stabilizing solution of :math:`A^T X + X A + X R X + Q = 0`.

    Parameters
    ----------
    A, R, Q : ndarray
        ``n x n``; ``R`` and ``Q`` symmetric (``R`` may be indefinite).
    balance : bool
        Diagonally balance the Hamiltonian first (recommended).

    Returns
    -------
    RiccatiSolution
        ``ok`` False with a reason if the Hamiltonian has imaginary-axis eigenvalues or
        the stable subspace is not a graph (``U11`` singular).

    Examples
    --------
    >>> import numpy as np
    >>> s = solve_hamiltonian_are(np.array([[1.0]]), np.array([[-1.0]]), np.array([[3.0]]))
    >>> s.ok, round(float(s.X[0, 0]), 6)   # x^2 - 2x - 3 = 0, stabilizing root 3
    (True, 3.0)
    """
    A = np.asarray(A, float)
    n = A.shape[0]
    H = np.block([[A, R], [-Q, -A.T]])
    if not np.all(np.isfinite(H)):
        return RiccatiSolution(False, None, "non-finite Hamiltonian", 0.0, 0.0)
    if balance:
        Hb, s = _balance(H)
    else:
        Hb, s = H, np.ones(2 * n)
    hnorm = max(np.linalg.norm(Hb, 1), np.finfo(float).tiny)
    try:  # unsorted first: the axis test needs only the eigenvalues
        T, U = sla.schur(Hb, output="real", check_finite=False)
    except (np.linalg.LinAlgError, ValueError):
        return RiccatiSolution(False, None, "real Schur form of the Hamiltonian failed",
                               0.0, 0.0)
    ev = _schur_eigs(T)
    # distance from the axis relative to what round-off can explain for each eigenvalue
    tol = AXIS_RTOL * np.abs(ev) + 10 * np.finfo(float).eps * hnorm
    gap = float(np.min(np.abs(ev.real) / tol)) if n else np.inf
    stable = ev.real < 0
    if gap <= 1.0 or int(stable.sum()) != n:
        return RiccatiSolution(False, None, "Hamiltonian has eigenvalues on the imaginary axis",
                               gap, 0.0)
    if n:  # stable eigenvalues to the top (LAPACK trsen, as gees' own sorting does)
        trsen = sla.get_lapack_funcs("trsen", (T,))
        T, U, *_, info = trsen(stable.astype(np.int32), T, U, job="N", overwrite_t=1,
                               overwrite_q=1)
        if info != 0:  # reordering failed: eigenvalues too close to separate
            return RiccatiSolution(False, None, "Hamiltonian eigenvalues could not be "
                                   "separated from the imaginary axis", gap, 0.0)
    U1 = s[:n, None] * U[:n, :n]
    U2 = s[n:, None] * U[n:, :n]
    lu = sla.lu_factor(U1.T, check_finite=False)
    rcond = _rcond(U1.T, lu)
    if rcond < RCOND_MIN:
        return RiccatiSolution(False, None, "stable subspace is not a graph (U11 singular)",
                               gap, rcond)
    X = sla.lu_solve(lu, U2.T, check_finite=False)  # U11^T X = U21^T  ->  X = U21 U11^{-1}
    X = 0.5 * (X + X.T)
    return RiccatiSolution(True, X, "", gap, rcond)


def _schur_eigs(T):
    """Eigenvalues of a real quasi-triangular Schur factor (2x2 blocks included)."""
    n = T.shape[0]
    ev = np.empty(n, complex)
    i = 0
    while i < n:
        if i + 1 < n and T[i + 1, i] != 0.0:
            a, b, c, d = T[i, i], T[i, i + 1], T[i + 1, i], T[i + 1, i + 1]
            tr, det = 0.5 * (a + d), a * d - b * c
            disc = complex(tr * tr - det) ** 0.5
            ev[i], ev[i + 1] = tr + disc, tr - disc
            i += 2
        else:
            ev[i] = T[i, i]
            i += 1
    return ev


def _rcond(M, lu):
    """Reciprocal 1-norm condition number estimate of M from its LU factors."""
    if M.shape[0] == 0:
        return 1.0
    anorm = np.linalg.norm(M, 1)
    if anorm == 0.0:
        return 0.0
    (gecon,) = sla.get_lapack_funcs(("gecon",), (lu[0],))
    rc, _info = gecon(lu[0], anorm, norm="1")
    return float(rc)


def care_residual(A, R, Q, X) -> float:
    r"""Relative residual :math:`\|A^T X + X A + X R X + Q\|_F / (2\|A\|\|X\| + \|R\|\|X\|^2 +
    \|Q\|)`.

    Examples
    --------
    >>> import numpy as np
    >>> float(care_residual(np.eye(1), -np.eye(1), 3 * np.eye(1), 3 * np.eye(1)))
    0.0
    """
    res = A.T @ X + X @ A + X @ R @ X + Q
    f = np.linalg.norm
    scale = 2 * f(A) * f(X) + f(R) * f(X) ** 2 + f(Q)
    return float(f(res) / scale) if scale > 0 else float(f(res))
