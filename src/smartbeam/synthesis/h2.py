r"""H2-optimal (LQG) output-feedback synthesis, certified by an independent recomputation.

After D22 is removed and D12, D21 are scaled to orthonormal columns / rows (``_normalize``),
with cross terms kept (Zhou, Doyle & Glover 1996, sec. 14.5, Thm. 14.7):

.. math::
    (A - B_2 D_{12}^T C_1)^T X + X (A - B_2 D_{12}^T C_1) - X B_2 B_2^T X
        + C_1^T (I - D_{12} D_{12}^T) C_1 = 0,

.. math::
    (A - B_1 D_{21}^T C_2) Y + Y (A - B_1 D_{21}^T C_2)^T - Y C_2^T C_2 Y
        + B_1 (I - D_{21}^T D_{21}) B_1^T = 0,

:math:`F = -(B_2^T X + D_{12}^T C_1)`, :math:`L = -(Y C_2^T + B_1 D_{21}^T)`, and
:math:`K = [A + B_2 F + L C_2 \,|\, -L;\; F \,|\, 0]`. The optimal cost is

.. math:: \|T_{zw}\|_2^2 = \|G_c B_1\|_2^2 + \|F G_f\|_2^2
          = \mathrm{tr}(B_1^T X B_1) + \mathrm{tr}(F Y F^T)

(normalized F). The paper's Eq. 3.9 is not this formula (errata in
``docs/paper-reproduction.md``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .._frozen import Frozen
from .._summary_repr import (
    Summary,
    SummaryRepr,
    array_text,
    num,
    order_of,
    peek_system,
    system_text,
)
from .._threads import with_blas_threads
from ..errors import AssumptionError, ConfigError, ConvergenceError
from ..systems._ss import lazy_statespace, partition
from ..systems.norms import h2norm
from . import _normalize as norm_
from ._certify import closed_loop, controller_ss, spectral_abscissa
from ._modal import modal_basis, to_modal
from .assumptions import check_assumptions
from .riccati import solve_hamiltonian_are

if TYPE_CHECKING:
    from control import StateSpace

__all__ = ["H2Result", "h2syn"]


@lazy_statespace("K", "closed_loop", system="K")
@dataclass(frozen=True, eq=False, repr=False)
class H2Result(SummaryRepr, Frozen):
    """Outcome of :func:`h2syn`.

    Attributes
    ----------
    K : control.StateSpace
        Controller, positive feedback u = K y (python-control's ``P.lft(K)``); built on
        first access (python-control is imported then, not by the design).
    norm : float
        Optimal :math:`\\|T_{zw}\\|_2` from the Riccati solutions.
    achieved : float
        :func:`smartbeam.h2norm` of ``closed_loop`` (agrees with ``norm`` to ``rtol``).
    closed_loop : control.StateSpace
        ``P.lft(K)`` for the plant as given (states [x_P; x_K]); built on first access.
    X, Y : ndarray
        Control and filter Riccati solutions.
    F : ndarray
        State feedback gain, u = F x (units of the plant's u).
    L : ndarray
        Output injection gain (units of the plant's y): the estimator is
        x' = A x + B2 u + L (C2 x + D22 u - y).
    spectral_abscissa : float
        Largest real part of the closed-loop eigenvalues (< 0).
    """

    K: StateSpace
    norm: float
    achieved: float
    closed_loop: StateSpace
    X: np.ndarray
    Y: np.ndarray
    F: np.ndarray
    L: np.ndarray
    spectral_abscissa: float

    def _summary(self) -> Summary:
        K = peek_system(self, "K")
        n = order_of(K)
        order = (f"controller order {n}" if n is not None else
                 f"controller order {np.shape(self.X)[0]} (observer-based)")
        s = Summary(f"H2Result: ||Tzw||_2 = {num(self.norm)} (achieved "
                    f"{num(self.achieved)}), {order}")
        s.row("K", f"{system_text(K)} (positive feedback u = K y)")
        s.row("closed_loop", system_text(peek_system(self, "closed_loop")))
        s.row("spectral_abscissa", f"{num(self.spectral_abscissa)} 1/s (closed loop stable)"
              if self.spectral_abscissa < 0 else f"{num(self.spectral_abscissa)} 1/s")
        s.row("X, Y", f"{array_text(self.X)}, {array_text(self.Y)}")
        s.row("F, L", f"{array_text(self.F)}, {array_text(self.L)}")
        return s


def _solve(p: norm_.Parts):
    E = p.D12.T @ p.C1
    sx = solve_hamiltonian_are(p.A - p.B2 @ E, -p.B2 @ p.B2.T, p.C1.T @ p.C1 - E.T @ E)
    G = p.B1 @ p.D21.T
    sy = solve_hamiltonian_are((p.A - G @ p.C2).T, -p.C2.T @ p.C2, p.B1 @ p.B1.T - G @ G.T)
    for s, what in ((sx, "X (control)"), (sy, "Y (filter)")):
        if not s.ok:
            raise ConvergenceError(f"h2syn: the {what} Riccati equation has no stabilizing "
                                   f"solution ({s.reason}) although the assumptions passed; "
                                   "the plant is too close to violating them", last=what)
    return sx.X, sy.X


@with_blas_threads
def h2syn(P, nmeas=None, ncon=None, *, rtol=1e-5) -> H2Result:
    r"""H2-optimal output-feedback controller (LQG with general weights), certified.

    Parameters
    ----------
    P : GeneralizedPlant, control.StateSpace or (A, B, C, D)
        Inputs [w; u], outputs [z; y]; D11 must be 0, D12 of full column rank, D21 of full
        row rank; cross terms D12' C1, B1 D21', any D22 and unnormalized D12, D21 are
        handled.
    nmeas, ncon : int, optional
        Numbers of measurements and controls (default ``P.ny``, ``P.nu``).
    rtol : float
        Required agreement of ``norm`` (formula) and ``achieved`` (recomputed); on a
        100-element beam (400 states, modal frequencies from 14 to 1e7 rad/s) the two agree
        to ~1e-6 only, hence the default 1e-5. A number in [1e-12, 0.5].

    Returns
    -------
    H2Result
        ``K`` is used in positive feedback, u = K y: the closed loop is python-control's
        ``P.lft(K)``.

    Raises
    ------
    AssumptionError
        D11 != 0 (every closed loop then has infinite H2 norm), or a violated assumption of
        :func:`check_assumptions`.
    ConvergenceError
        The recomputed closed loop disagrees with the formula (numerically unreliable).

    Examples
    --------
    Zhou, Doyle & Glover, Example 19.1 (min ||Tzw||_2 = 8.958193 per the book):

    >>> import numpy as np, control as ct, smartbeam as sb
    >>> A = np.array([[-1., 0, 4], [0, 2, 0], [0, 0, -3]])
    >>> B1 = np.array([[0., 0], [1, 0], [0, 0]]); B2 = np.ones((3, 1))
    >>> P = ct.ss(A, np.hstack([B1, B2]), np.vstack([B1.T, B2.T]),
    ...           [[0, 0, 0], [0, 0, 1], [0, 1, 0]])
    >>> r = sb.h2syn(P, 1, 1)
    >>> round(r.norm, 4), round(r.achieved, 4)
    (8.9582, 8.9582)

    References
    ----------
    Doyle, Glover, Khargonekar & Francis, IEEE TAC 34 (1989); Zhou, Doyle & Glover, Robust
    and Optimal Control (1996), ch. 14.
    """
    if not (isinstance(rtol, int | float) and 1e-12 <= rtol <= 0.5):
        raise ConfigError("rtol", rtol, "must be a number in [1e-12, 0.5]")
    _, blocks = partition(P, nmeas, ncon)
    p = norm_.Parts.of(blocks)
    nmeas, ncon = p.C2.shape[0], p.B2.shape[1]
    if np.any(p.D11):
        raise AssumptionError(
            f"[D11 = 0] D11 != 0 (||D11|| = {np.linalg.norm(p.D11, 2):.3g}): the disturbance "
            "reaches the regulated output directly, so every closed loop has infinite H2 "
            "norm (a white-noise w gives infinite-variance z). Remove the direct term, or "
            "use hinfsyn")
    check_assumptions(p.abcd(), nmeas, ncon).raise_if_failed()
    pn, Su, Sy = norm_.normalize(norm_.remove_d22(p))
    basis = modal_basis(pn.A)  # stiff FE plants: Riccati steps in real modal coordinates
    if basis is not None:
        pn = to_modal(pn, *basis)
    X, Y = _solve(pn)
    F = -(pn.B2.T @ X + pn.D12.T @ pn.C1)
    L = -(Y @ pn.C2.T + pn.B1 @ pn.D21.T)
    norm = float(np.sqrt(max(np.trace(pn.B1.T @ X @ pn.B1) + np.trace(F @ Y @ F.T), 0.0)))
    # norm^2 is a sum of traces of X, Y, whose round-off is ~ n eps ||data|| / ||A||: a norm
    # near 0 (perfect control possible) is known only to sqrt(n eps) times that scale
    nrm = np.linalg.norm
    mag = nrm(pn.B1, 2) ** 2 * (nrm(pn.C1, 2) ** 2 + nrm(F, 2) ** 2) / max(nrm(pn.A, 2), 1e-300)
    atol = float(np.sqrt(100 * max(pn.A.shape[0], 1) * np.finfo(float).eps * mag))
    Kn = (pn.A + pn.B2 @ F + L @ pn.C2, -L, F, np.zeros((ncon, nmeas)))
    if basis is not None:  # X, Y, F, L for the plant's own coordinates
        T, Ti = basis
        X, Y, F, L = Ti.T @ X @ Ti, T @ Y @ T.T, F @ Ti, T @ L
        X, Y = 0.5 * (X + X.T), 0.5 * (Y + Y.T)
    K = norm_.restore_d22(norm_.unnormalize(Kn, Su, Sy), p.D22)
    Kss = controller_ss(K, nmeas, ncon)
    cl = closed_loop(P, Kss, nmeas, ncon)
    alpha = spectral_abscissa(cl)

    achieved = h2norm(cl) if alpha < 0 else np.inf
    if not (alpha < 0 and abs(achieved - norm) <= rtol * norm + atol):
        raise ConvergenceError(f"h2syn: certificate failed: closed-loop H2 norm {achieved:.8g} "
                               f"vs formula {norm:.8g} (max Re eig {alpha:.3g})",
                               last=float(achieved))
    return H2Result(K=Kss, norm=norm, achieved=float(achieved), closed_loop=cl, X=np.array(X),
                    Y=np.array(Y), F=Su @ F, L=L @ Sy, spectral_abscissa=alpha)
