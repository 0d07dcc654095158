r"""H-infinity feasibility test and central controller at one gamma (internal).

The plant handed in (``base``) has D22 = 0 and normalized D12, D21 (see ``_normalize``). At a
given gamma it is loop-shifted and Mobius-transformed to D11 = 0, its D22 removed and it is
normalized again; then the textbook conditions with cross terms apply (Zhou, Doyle & Glover
1996, ch. 16-17; DGKF 1989):

.. math::
    X_\infty = \mathrm{Ric}\begin{bmatrix} A - B_2 D_{12}^T C_1 &
        \gamma^{-2} B_1 B_1^T - B_2 B_2^T \\
        -C_1^T (I - D_{12} D_{12}^T) C_1 & -(A - B_2 D_{12}^T C_1)^T \end{bmatrix} \ge 0,

the dual for :math:`Y_\infty` and :math:`\rho(X_\infty Y_\infty) < \gamma^2`. Central
controller: :math:`F = -(B_2^T X + D_{12}^T C_1)`, :math:`L = -(Y C_2^T + B_1 D_{21}^T)`,
:math:`Z = (I - \gamma^{-2} Y X)^{-1}`,

.. math:: K = \left[\begin{array}{c|c} A + \gamma^{-2} B_1 B_1^T X + B_2 F
    + Z L (C_2 + \gamma^{-2} D_{21} B_1^T X) & -Z L \\ \hline F & 0 \end{array}\right].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _normalize as norm_
from .riccati import solve_hamiltonian_are

__all__ = ["Evaluation", "GammaProblem", "riccatis"]

#: X, Y count as positive semidefinite if min eig >= -PSD_RTOL * max(||X||, 1)
PSD_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Feasibility of one gamma. ``g = rho(XY)/gamma^2 - 1`` when X, Y exist and are PSD."""

    gamma: float
    feasible: bool
    reason: str
    g: float | None
    X: np.ndarray | None = None
    Y: np.ndarray | None = None
    K: tuple | None = None
    stage: str = ""  # "parrott", "X" (full information), "Y" (output estimation), "XY"
    merit: dict | None = None  # stage -> value, < 0 feasible, smooth through the boundary


def _riccati_x(p: norm_.Parts, gamma: float):
    """X solution of the normalized D11 = D22 = 0 problem at gamma."""
    g2 = 1.0 / (gamma * gamma)
    E = p.D12.T @ p.C1
    Rx = g2 * (p.B1 @ p.B1.T) - p.B2 @ p.B2.T
    Qx = p.C1.T @ p.C1 - E.T @ E
    return solve_hamiltonian_are(p.A - p.B2 @ E, Rx, 0.5 * (Qx + Qx.T))


def _riccati_y(p: norm_.Parts, gamma: float):
    """Y solution (the dual equation)."""
    g2 = 1.0 / (gamma * gamma)
    G = p.B1 @ p.D21.T
    Ry = g2 * (p.C1.T @ p.C1) - p.C2.T @ p.C2
    Qy = p.B1 @ p.B1.T - G @ G.T
    return solve_hamiltonian_are((p.A - G @ p.C2).T, Ry, 0.5 * (Qy + Qy.T))


def riccatis(p: norm_.Parts, gamma: float):
    """(X solution, Y solution) of the normalized D11 = D22 = 0 problem at gamma."""
    return _riccati_x(p, gamma), _riccati_y(p, gamma)


def _psd(X):
    """(X is PSD, merit) with merit = -1/(the eigenvalue that diverges at the boundary).

    Where X loses existence by a pole (an eigenvalue runs to +inf, then returns from
    -inf), -1/lambda is smooth and crosses 0 there: -1/lambda_max < 0 on the feasible side,
    -1/lambda_min > 0 on the other.
    """
    if X.size == 0:
        return True, -1.0
    w = np.linalg.eigvalsh(X)
    ok = bool(w[0] >= -PSD_RTOL * max(abs(w[-1]), 1.0))
    lam = w[-1] if ok else w[0]
    return ok, (-1.0 / lam if lam != 0 else -np.inf)


def _central(p: norm_.Parts, gamma, X, Y):
    g2 = 1.0 / (gamma * gamma)
    n = p.A.shape[0]
    F = -(p.B2.T @ X + p.D12.T @ p.C1)
    L = -(Y @ p.C2.T + p.B1 @ p.D21.T)
    E = np.eye(n) - g2 * (Y @ X)
    ZL = np.linalg.solve(E, L)
    B1X = p.B1.T @ X
    Ak = p.A + g2 * (p.B1 @ B1X) + p.B2 @ F + ZL @ (p.C2 + g2 * (p.D21 @ B1X))
    return (Ak, -ZL, F, np.zeros((F.shape[0], L.shape[1])))


_NAMES = {"X": "full information", "Y": "output estimation"}


class GammaProblem:
    """A normalized plant with D22 = 0, prepared for repeated gamma evaluations."""

    def __init__(self, base: norm_.Parts):
        self.base = base
        self.parrott, self._blocks = norm_.parrott(base)
        self.has_d11 = bool(np.any(base.D11))
        self.evaluations = 0
        self.order = ("X", "Y")

    def transformed(self, gamma):
        """(plant for the core, map of core controllers back to ``base``)."""
        if not self.has_d11:
            return self.base, lambda K: K
        ps, DK0 = norm_.shift(self.base, gamma, self.parrott, self._blocks)
        pm = norm_.mobius(ps, gamma)
        pn, Su, Sy = norm_.normalize(norm_.remove_d22(pm))

        def back(K):
            K = norm_.restore_d22(norm_.unnormalize(K, Su, Sy), pm.D22)
            return norm_.add_feedthrough(K, DK0)

        return pn, back

    def controller(self, ev: Evaluation):
        """Central controller for ``base`` from a feasible evaluation's X and Y."""
        p, back = self.transformed(ev.gamma)
        return back(_central(p, ev.gamma, ev.X, ev.Y))

    def evaluate(self, gamma: float, controller=False) -> Evaluation:
        """Feasibility at ``gamma``; with ``controller`` the central K for ``base``."""
        self.evaluations += 1
        if not gamma > self.parrott * (1 + 1e-12):
            return Evaluation(gamma, False, f"gamma <= the D11 (Parrott) bound "
                              f"{self.parrott:.6g}", None, stage="parrott")
        merit, sol = {}, {}
        try:
            p, back = self.transformed(gamma)
            for key in self.order:  # the test that failed last is tried first
                s = (_riccati_x if key == "X" else _riccati_y)(p, gamma)
                if not s.ok:
                    self.order = (key, *(k for k in self.order if k != key))
                    return Evaluation(gamma, False, f"{key} ({_NAMES[key]}): {s.reason}",
                                      None, stage=key, merit=merit)
                ok, merit[key] = _psd(s.X)
                if not ok:
                    self.order = (key, *(k for k in self.order if k != key))
                    return Evaluation(gamma, False, f"{key} ({_NAMES[key]}) is not positive "
                                      "semidefinite", None, stage=key, merit=merit)
                sol[key] = s.X
        except (np.linalg.LinAlgError, FloatingPointError) as e:
            return Evaluation(gamma, False, f"numerical failure ({e})", None, stage="numerical")
        sx, sy = sol["X"], sol["Y"]
        X, Y = sx, sy
        rho = float(np.max(np.abs(np.linalg.eigvals(X @ Y)))) if X.size else 0.0
        g = rho / (gamma * gamma) - 1.0
        # 1 - gamma^2 / rho: rho(XY) grows like a pole where X or Y diverges, so this is
        # close to linear in gamma near the coupling boundary (g itself is not)
        merit["XY"] = 1.0 - gamma * gamma / rho if rho > 0 else -np.inf
        ok = g < 0
        K = back(_central(p, gamma, X, Y)) if (ok and controller) else None
        why = "" if ok else f"rho(XY) = {rho:.6g} >= gamma^2 = {gamma * gamma:.6g}"
        return Evaluation(gamma, ok, why, g, X, Y, K, stage="XY", merit=merit)
