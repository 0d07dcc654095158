r"""Controller order reduction by balanced truncation (issue #15).

The controller is split into its stable part and its unstable part (poles with real part
:math:`\ge 0`, or so close to the imaginary axis that they cannot be told apart from it) by
an ordered real Schur decomposition and a Sylvester equation (block diagonalization,
:math:`K = K_s + K_u`). The unstable part is kept exactly; the stable part is reduced by
balanced truncation: with the controllability and observability Gramians
:math:`A P + P A^T + B B^T = 0`, :math:`A^T Q + Q A + C^T C = 0` and factors
:math:`P = L_p L_p^T`, :math:`Q = L_q L_q^T`, the singular values of :math:`L_q^T L_p`
are the Hankel singular values :math:`\sigma_1 \ge \sigma_2 \ge \dots` of :math:`K_s`.
Truncating to :math:`r` states (Moore 1981) gives a stable :math:`K_{s,r}` with

.. math:: \sigma_{r+1} \le \|K_s - K_{s,r}\|_\infty \le 2 \sum_{i > r} \sigma_i

(Enns 1984; Glover 1984). The projection is the balancing-free square-root one (Varga
1991): orthonormal bases of the dominant controllable and observable subspaces, which stays
well conditioned when the stable part is nearly non-minimal. Hankel singular values that are
zero to working precision (uncontrollable or unobservable states) are always truncated.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg as sla

from .._frozen import Frozen
from .._summary_repr import Summary, SummaryRepr, array_text, num, peek_system, system_text
from ..errors import AssumptionError, ConfigError
from ..systems._ss import SystemRecipe, as_arrays, lazy_statespace, recipe, system_of

if TYPE_CHECKING:
    from control import StateSpace

__all__ = ["ReducedController", "reduce"]

_EPS = np.finfo(float).eps


@lazy_statespace("K", system="K")
@dataclass(frozen=True, eq=False, repr=False)
class ReducedController(SummaryRepr, Frozen):
    """Outcome of :func:`reduce`.

    Attributes
    ----------
    K : control.StateSpace
        Reduced controller (same inputs, outputs and feedback sign as the original); its
        states are [reduced stable part; unstable part]. Built on first access. When
        ``order`` equals the original order it is the original system itself.
    order : int
        Number of states of ``K``. Smaller than requested only when the stable part is not
        minimal: states with zero Hankel singular value are removed whatever is asked.
    hankel : ndarray
        Hankel singular values of the original's stable part, decreasing (read-only).
    error_bound : float
        :math:`2 \\sum` of the discarded Hankel singular values: an a-priori bound on
        :math:`\\|K - K_r\\|_\\infty` (0 when nothing is discarded).
    n_unstable : int
        Number of unstable (or imaginary-axis) poles, kept exactly.
    method : str
        ``"balanced"``.
    """

    K: StateSpace
    order: int
    hankel: np.ndarray
    error_bound: float
    n_unstable: int
    method: str = "balanced"

    def _summary(self) -> Summary:
        K = peek_system(self, "K")
        s = Summary(f"ReducedController: order {self.order} ({self.method} truncation), "
                    f"||K - K_r||_oo <= {num(self.error_bound)}")
        s.row("K", system_text(K))
        s.row("hankel", array_text(self.hankel, mode="range"))
        s.row("n_unstable", f"{self.n_unstable} (kept exactly)")
        return s


def _split(A, B, C):
    """Block-diagonalize: (As, Bs, Cs) stable, (Au, Bu, Cu) the rest, K = Ks + Ku."""
    n = A.shape[0]
    scale = max(float(np.linalg.norm(A, 1)), np.finfo(float).tiny)
    tol = 1e3 * max(n, 1) * _EPS * scale    # a pole this near the axis counts as unstable
    T, Z, ns = sla.schur(A, output="real", sort=lambda re, im: re < -tol)
    T11, T12, T22 = T[:ns, :ns], T[:ns, ns:], T[ns:, ns:]
    X = sla.solve_sylvester(T11, -T22, -T12) if 0 < ns < n else np.zeros((ns, n - ns))
    if not np.all(np.isfinite(X)):
        raise AssumptionError("K: its stable and unstable poles are too close to be "
                              "separated (the block-diagonalizing Sylvester equation is "
                              "singular)")
    Bt, Ct = Z.T @ B, C @ Z
    Bs, Bu = Bt[:ns] - X @ Bt[ns:], Bt[ns:]
    Cs, Cu = Ct[:, :ns], Ct[:, :ns] @ X + Ct[:, ns:]
    return (T11, Bs, Cs), (T22, Bu, Cu)


def _factor(G):
    """L with G ~ L L^T for a (numerically) positive semidefinite G: eigen-factors, negative
    round-off eigenvalues set to 0 (works where a Cholesky factorization would fail)."""
    w, U = np.linalg.eigh(0.5 * (G + G.T))
    return U * np.sqrt(np.clip(w, 0.0, None))


def _hankel_factors(A, B, C):
    P = sla.solve_continuous_lyapunov(A, -B @ B.T)
    Q = sla.solve_continuous_lyapunov(A.T, -C.T @ C)
    Lp, Lq = _factor(P), _factor(Q)
    W, hsv, Vt = np.linalg.svd(Lq.T @ Lp)
    return hsv, Lp @ Vt.T, Lq @ W


def _labels(held):
    if isinstance(held, SystemRecipe):
        return held.inputs, held.outputs
    return (getattr(held, "input_labels", None), getattr(held, "output_labels", None))


def reduce(K, order, *, method: str = "balanced") -> ReducedController:
    r"""Reduce a controller to ``order`` states by balanced truncation.

    The unstable poles of ``K`` are kept exactly; the stable part is balanced and truncated,
    with the a-priori bound :math:`\sigma_{r+1} \le \|K - K_r\|_\infty \le 2\sum_{i>r}
    \sigma_i` on the error (Glover 1984; Enns 1984). The name is MATLAB's ``reduce``;
    ``method="balanced"`` is MATLAB's ``balred(K, order)`` (with its default
    ``StateElimMethod="Truncate"``, unstable part kept).

    Parameters
    ----------
    K : control.StateSpace, (A, B, C, D), H2Result or HinfResult
        Continuous-time controller (of a synthesis result: its ``K``).
    order : int
        States of the reduced controller, from the number of unstable poles of ``K`` to its
        full order.
    method : {"balanced"}
        Reduction method (keyword only).

    Returns
    -------
    ReducedController
        ``K`` (the reduced controller), ``order``, ``hankel``, ``error_bound``,
        ``n_unstable``.

    Raises
    ------
    ConfigError
        ``order`` is not an integer from ``n_unstable`` to the order of ``K``, or an unknown
        ``method``.
    AssumptionError
        ``K`` is discrete-time or has NaN/inf entries.

    Examples
    --------
    >>> import numpy as np, smartbeam as sb
    >>> A = np.diag([-1.0, -10.0, -100.0]); B = np.ones((3, 1)); C = np.ones((1, 3))
    >>> r = sb.reduce((A, B, C, np.zeros((1, 1))), 1)
    >>> r.order, r.n_unstable, np.round(r.hankel, 4)
    (1, 0, array([0.5179, 0.034 , 0.0031]))
    >>> round(r.error_bound, 4)
    0.0741
    """
    if method != "balanced":
        raise ConfigError("method", method, 'must be "balanced" (balanced truncation)')
    s = as_arrays(K, "K")
    n = s.nstates
    try:
        r = operator.index(order)
    except TypeError:
        raise ConfigError("order", order, f"must be an integer number of states, "
                          f"0..{n}") from None
    if isinstance(order, bool) or not 0 <= r <= n:
        raise ConfigError("order", order, f"must be from the number of unstable poles to "
                          f"the controller's {n} states")
    (As, Bs, Cs), (Au, Bu, Cu) = _split(s.A, s.B, s.C)
    nu = Au.shape[0]
    if r < nu:
        raise ConfigError("order", order, f"must be from {nu} to {n}: the controller has "
                          f"{nu} unstable (or imaginary-axis) poles, which are kept exactly")
    if As.shape[0]:
        hsv, Vp, Wq = _hankel_factors(As, Bs, Cs)
    else:
        hsv, Vp, Wq = np.zeros(0), np.zeros((0, 0)), np.zeros((0, 0))
    if not np.all(np.isfinite(hsv)):
        raise AssumptionError("K: the Gramians of the controller's stable part could not "
                              "be computed (poles too close to the imaginary axis)")
    held = system_of(K)
    if r == n:
        kept = held if not isinstance(held, tuple | list) else recipe(s.A, s.B, s.C, s.D)
        return ReducedController(K=kept, order=n, hankel=hsv, error_bound=0.0,
                                 n_unstable=nu)
    rank = int(np.sum(hsv > 1e3 * max(hsv.size, 1) * _EPS * (hsv[0] if hsv.size else 0)))
    rs = min(r - nu, rank)
    # balancing-free square root: orthonormal bases of the kept subspaces (Varga 1991)
    X = np.linalg.qr(Vp[:, :rs])[0]
    Y = np.linalg.qr(Wq[:, :rs])[0]
    E = Y.T @ X
    Ar = np.linalg.solve(E, Y.T @ As @ X)
    Br = np.linalg.solve(E, Y.T @ Bs)
    Cr = Cs @ X
    Ared = sla.block_diag(Ar, Au)
    Bred = np.vstack([Br, Bu])
    Cred = np.hstack([Cr, Cu])
    inputs, outputs = _labels(held)
    Kr = recipe(Ared, Bred, Cred, s.D, inputs=inputs, outputs=outputs)
    return ReducedController(K=Kr, order=rs + nu, hankel=hsv,
                             error_bound=float(2.0 * np.sum(hsv[rs:])), n_unstable=nu)
