r"""Barrier subproblem of the D-G upper bound: Newton centering for a fixed level ``b``.

For the current level :math:`b` and reference scaling :math:`D_k`, the convex problem
:math:`\min_{x,s} s` s.t. :math:`S(x, s) = s D_k - A(x) + b D(x) \succ 0`, :math:`D(x) \succ 0`
is followed along its central path: damped Newton steps on
:math:`\phi = \tau s - \log\det S - \log\det D - \log(R^2 - |g|^2)` with ``tr`` of
:math:`D_k^{-1} D` fixed, Hessians assembled in closed form from a few ``N x N`` products.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ._mu_scalings import EPS, Param

__all__ = ["Barrier", "center"]


class Barrier:
    """phi(x, s) = tau s - log det(s Dk - A(x) + b D(x)) - log det D(x) - log(R2 - |g|^2)."""

    def __init__(self, par: Param, M, Dk, b, R2, a):
        self.par, self.M, self.Mh, self.Dk, self.b, self.R2 = par, M, M.conj().T, Dk, b, R2
        self.a = a                 # normalization a @ x[:pD] = N

    def value(self, z, tau):
        par, M = self.par, self.M
        x, s = z[:-1], z[-1]
        xg = x[par.pD:]
        q = float(xg @ xg)
        if q >= self.R2:
            return np.inf, None
        shift = EPS / par.N * float(par.a @ x[:par.pD])
        if not par.full:               # diagonal D and G: no N x N products, D's factor free
            d, g = par.diag(x)
            if np.any(d - shift <= 0):
                return np.inf, None
            GM = g[:, None] * M
            S = s * self.Dk + np.diag(self.b * d) - (self.Mh * d[None, :]) @ M \
                - 1j * (GM - GM.conj().T)
            Ld = np.diag(np.sqrt(d - shift))
        else:
            D, G = par.mats(x)
            GM = G @ M
            S = s * self.Dk + self.b * D - self.Mh @ D @ M - 1j * (GM - GM.conj().T)
            try:
                Ld = np.linalg.cholesky(D - shift * np.eye(par.N))
            except np.linalg.LinAlgError:
                return np.inf, None
        try:
            Ls = np.linalg.cholesky(0.5 * (S + S.conj().T))
        except np.linalg.LinAlgError:
            return np.inf, None
        v = (tau * s - 2.0 * np.sum(np.log(np.diag(Ls).real))
             - 2.0 * np.sum(np.log(np.diag(Ld).real)) - np.log(self.R2 - q))
        return float(v), (Ls, Ld, q)

    def newton(self, z, tau, fac):
        """Newton direction (with tr D fixed) and decrement."""
        par, M, Mh, Dk, t = self.par, self.M, self.Mh, self.Dk, self.b
        Ls, Ld, q = fac
        N = par.N
        I = np.eye(N)
        W = sla.cho_solve((Ls, True), I, check_finite=False)
        Di = (np.diag(1.0 / np.diag(Ld).real ** 2) if not par.full
              else sla.cho_solve((Ld, True), I, check_finite=False))
        X = W @ Mh
        Xs = X.conj().T
        Y = M @ X
        Q = W @ Dk @ W
        a, b = par.ixD, par.ixDt
        HDD = t * t * W[a] * W[b] - t * X[a] * Xs[b] - t * Xs[a] * X[b] + Y[a] * Y[b]
        rc = (par.cD, par.rD)
        gD = -(t * W - Y)[rc]
        hsD = (t * Q - M @ Q @ Mh)[rc]
        CDT, CDeT = par.sDT, par.sDeT
        H = [[_sandwich(CDT, HDD, CDT) + _sandwich(CDeT, Di[a] * Di[b], CDeT)]]
        g = [np.real(CDT @ gD) - np.real(CDeT @ Di[rc])]
        hs = [np.real(CDT @ hsD)]
        if par.pG:
            CGT = par.sGT
            a, b = par.ixG, par.ixGt
            HGG = -Xs[a] * Xs[b] + Y[a] * W[b] + W[a] * Y[b] - X[a] * X[b]
            a, b = par.ixDG, par.ixDGt
            HDG = -1j * (t * W[a] * Xs[b] - t * X[a] * W[b] - Xs[a] * Y[b] + Y[a] * X[b])
            rc = (par.cG, par.rG)
            xg = z[par.pD:-1]
            den = self.R2 - q
            g.append(np.real(CGT @ (1j * (Xs - X)[rc])) + 2.0 * xg / den)
            H22 = _sandwich(CGT, HGG, CGT) + (2.0 / den) * np.eye(par.pG) \
                + (4.0 / den**2) * np.outer(xg, xg)
            H12 = _sandwich(CDT, HDG, CGT)
            H = [[H[0][0], H12], [H12.T, H22]]
            hs.append(np.real(CGT @ (-1j * (M @ Q - Q @ Mh)[rc])))
        p = par.size
        K = np.zeros((p + 2, p + 2))
        K[:p, :p] = np.block(H)
        K[:p, p] = K[p, :p] = np.concatenate(hs)
        K[p, p] = np.real(np.sum(Q * Dk.T))
        K[:par.pD, p + 1] = K[p + 1, :par.pD] = self.a
        grad = np.concatenate(g + [[tau - np.real(np.sum(W * Dk.T))]])
        rhs = np.concatenate([-grad, [0.0]])
        try:
            dz = np.linalg.solve(K, rhs)[:p + 1]
        except np.linalg.LinAlgError:
            dz = np.linalg.lstsq(K, rhs, rcond=None)[0][:p + 1]
        return dz, float(-grad @ dz)


def _sandwich(LT, H, RT):
    """Re(L^T H R) for L^T and R^T (sparse or dense)."""
    return np.real(np.asarray(LT @ (RT @ H.T).T))


def center(bar: Barrier, z, tau, val, fac, budget, dec_tol=1e-2):
    """Damped Newton on phi(., tau) from a strictly feasible z."""
    used = 0
    a_last = 1.0
    while used < budget:
        dz, dec = bar.newton(z, tau, fac)
        used += 1
        if not np.isfinite(dec) or dec < 0:
            break
        a = min(1.0, 4.0 * a_last)       # infeasible trial steps cost a failed Cholesky each
        while a > 1e-10:
            v2, f2 = bar.value(z + a * dz, tau)
            if v2 <= val - 0.25 * a * dec:
                break
            a *= 0.5
        else:
            break
        z, val, fac, a_last = z + a * dz, v2, f2, a
        if dec < dec_tol:
            break
    return z, val, fac, used
