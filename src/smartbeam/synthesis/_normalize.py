r"""Plant transformations that reduce a general problem to the textbook one (internal).

Each transformation comes with the inverse map for controllers, so that a controller designed
for the transformed plant is mapped back to one for the plant as given. Controllers are
``(Ak, Bk, Ck, Dk)`` tuples in positive feedback, u = K y.

- :func:`remove_d22` / :func:`restore_d22`: design for y0 = y - D22 u, then
  K = K0 (I + D22 K0)^{-1}.
- :func:`normalize` / :func:`unnormalize`: u = Su u', y' = Sy y so that D12' D12 = I and
  D21 D21' = I (Su, Sy from SVDs; the Riccati solutions X, Y do not change).
- :func:`parrott` and :func:`shift`: static loop shift u = DK0 y + v with the
  Davis-Kahan-Weinberger (Parrott) central DK0, so that ||D11 + D12 DK0 D21|| < gamma.
- :func:`mobius`: the constant unitary scattering transformation of Safonov, Limebeer & Chiang
  (IJC 50, 1989) that maps ||T||oo < gamma to ||T~||oo < gamma with T~(oo) = 0, i.e. D11 = 0.
  It preserves the supply rate |z|^2 - gamma^2 |w|^2, hence the storage functions: the
  Riccati solutions X, Y of the transformed plant are those of the general (Glover & Doyle,
  SCL 11, 1988) Hamiltonians of the original plant.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import AssumptionError

__all__ = ["Parts", "remove_d22", "restore_d22", "normalize", "unnormalize", "parrott",
           "shift", "mobius", "add_feedthrough"]


@dataclass(frozen=True, eq=False)
class Parts:
    """A generalized plant as its nine blocks."""

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    D22: np.ndarray

    @classmethod
    def of(cls, blocks):
        return cls(*(np.asarray(b, float) for b in blocks))

    def sizes(self):
        """(n, nw, nu, nz, ny)."""
        return (self.A.shape[0], self.B1.shape[1], self.B2.shape[1], self.C1.shape[0],
                self.C2.shape[0])

    def abcd(self):
        B = np.hstack([self.B1, self.B2])
        C = np.vstack([self.C1, self.C2])
        D = np.block([[self.D11, self.D12], [self.D21, self.D22]])
        return self.A, B, C, D


def remove_d22(p: Parts) -> Parts:
    """The same plant with D22 = 0 (the controller sees y0 = y - D22 u)."""
    return replace(p, D22=np.zeros_like(p.D22))


def restore_d22(K, D22):
    """Controller for y from K0 designed for y0 = y - D22 u: K = K0 (I + D22 K0)^{-1}."""
    Ak, Bk, Ck, Dk = K
    if not np.any(D22):
        return K
    Mi = np.eye(Dk.shape[0]) + Dk @ D22
    if np.linalg.cond(Mi) > 1e12:
        raise AssumptionError("the controller's feedthrough Dk and the plant's D22 make the "
                              "loop ill-posed (I + Dk D22 singular)")
    MCk = np.linalg.solve(Mi, Ck)
    MDk = np.linalg.solve(Mi, Dk)
    return (Ak - Bk @ D22 @ MCk, Bk - Bk @ D22 @ MDk, MCk, MDk)


def normalize(p: Parts):
    """Scale u and y so that D12 has orthonormal columns and D21 orthonormal rows.

    Returns ``(pn, Su, Sy)`` with u = Su u' and y' = Sy y. D12 must have full column rank and
    D21 full row rank (checked by the caller).
    """
    U, s, Vt = np.linalg.svd(p.D12, full_matrices=False)
    Su = Vt.T / s
    U2, s2, _ = np.linalg.svd(p.D21, full_matrices=False)
    Sy = (U2 / s2).T
    pn = Parts(p.A, p.B1, p.B2 @ Su, p.C1, Sy @ p.C2, p.D11, p.D12 @ Su, Sy @ p.D21,
               Sy @ p.D22 @ Su)
    return pn, Su, Sy


def unnormalize(K, Su, Sy):
    """Controller y -> u from one y' -> u' designed for :func:`normalize`'s plant."""
    Ak, Bk, Ck, Dk = K
    return (Ak, Bk @ Sy, Su @ Ck, Su @ Dk @ Sy)


def add_feedthrough(K, DK0):
    """K + DK0 (a static gain added in parallel)."""
    Ak, Bk, Ck, Dk = K
    return (Ak, Bk, Ck, Dk + DK0)


def _complements(pn: Parts):
    """Orthogonal completions U = [Uperp, D12], V = [Vperp; D21] of a normalized plant."""
    nz, nw = pn.D11.shape
    Uf = np.linalg.svd(pn.D12, full_matrices=True)[0]
    Uperp = Uf[:, pn.D12.shape[1]:]
    Vf = np.linalg.svd(pn.D21, full_matrices=True)[2]
    Vperp = Vf[pn.D21.shape[0]:, :]
    return Uperp.reshape(nz, -1), Vperp.reshape(-1, nw)


def _norm2(M):
    return float(np.linalg.norm(M, 2)) if M.size else 0.0


def parrott(pn: Parts):
    """Parrott lower bound max(||[D1111 D1112]||, ||[D1111; D1121]||) on gamma.

    No controller can do better at infinite frequency, where Tzw = D11 + D12 K(oo) D21.
    Returns ``(bound, blocks)`` for :func:`shift`.
    """
    Uperp, Vperp = _complements(pn)
    D = pn.D11
    a = Uperp.T @ D @ Vperp.T
    b = Uperp.T @ D @ pn.D21.T
    c = pn.D12.T @ D @ Vperp.T
    d = pn.D12.T @ D @ pn.D21.T
    bound = max(_norm2(np.hstack([a, b])), _norm2(np.vstack([a, c])))
    return bound, (a, b, c, d)


def shift(pn: Parts, gamma: float, bound: float, blocks):
    """Loop shift u = DK0 y + v with ||D11 + D12 DK0 D21|| <= (bound + gamma)/2 < gamma.

    DK0 is the Davis-Kahan-Weinberger central completion at level (bound + gamma)/2.
    Returns ``(ps, DK0)``; ps has D22 = 0 if pn has.
    """
    a, b, c, d = blocks
    g1 = 0.5 * (bound + gamma)
    if a.size and b.size and c.size:
        X = -c @ a.T @ np.linalg.solve(g1 * g1 * np.eye(a.shape[0]) - a @ a.T, b)
    else:
        X = np.zeros_like(d)
    DK0 = X - d
    if not np.any(DK0):
        return pn, DK0
    ps = replace(pn, A=pn.A + pn.B2 @ DK0 @ pn.C2, B1=pn.B1 + pn.B2 @ DK0 @ pn.D21,
                 C1=pn.C1 + pn.D12 @ DK0 @ pn.C2, D11=pn.D11 + pn.D12 @ DK0 @ pn.D21)
    return ps, DK0


def _sym_power(M, power):
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    return (V * w ** power) @ V.T


def mobius(ps: Parts, gamma: float) -> Parts:
    """Plant whose closed loops satisfy ||T~|| < gamma iff ||T|| < gamma, with D11 = 0.

    Requires ||D11|| < gamma and D22 = 0. The new plant has D22 != 0 in general.
    """
    if not np.any(ps.D11):
        return ps
    Dl = ps.D11 / gamma
    nz, nw = Dl.shape
    if not np.linalg.norm(Dl, 2) < 1 - 1e-12:
        raise np.linalg.LinAlgError("gamma is numerically at the D11 (Parrott) bound")
    Q = np.eye(nw) - Dl.T @ Dl
    Mx = np.linalg.solve(Q, Dl.T @ ps.C1) / gamma
    Mu = np.linalg.solve(Q, Dl.T @ ps.D12) / gamma
    Mw = _sym_power(Q, -0.5)
    Th21 = _sym_power(np.eye(nz) - Dl @ Dl.T, 0.5)
    return Parts(
        A=ps.A + ps.B1 @ Mx, B1=ps.B1 @ Mw, B2=ps.B2 + ps.B1 @ Mu,
        C1=Th21 @ (ps.C1 + ps.D11 @ Mx), C2=ps.C2 + ps.D21 @ Mx,
        D11=np.zeros_like(ps.D11), D12=Th21 @ (ps.D12 + ps.D11 @ Mu),
        D21=ps.D21 @ Mw, D22=ps.D21 @ Mu)
