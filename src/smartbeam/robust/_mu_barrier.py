r"""Barrier subproblem of the D-G upper bound: Newton centering for a fixed level ``b``.

For the current level :math:`b` and reference scaling :math:`D_k`, the convex problem
:math:`\min_{x,s} s` s.t. :math:`S(x, s) = s D_k - A(x) + b D(x) \succ 0`, :math:`D(x) \succ 0`
is followed along its central path: damped Newton steps on
:math:`\phi = \tau s - \log\det S - \log\det D - \log(R^2 - |g|^2)` with ``tr`` of
:math:`D_k^{-1} D` fixed, Hessians assembled in closed form from a few ``N x N`` products.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import scipy.linalg as sla

from ._mu_dense import DenseSystem, use_dense
from ._mu_scalings import EPS, Param, Work, sandwich

__all__ = ["Barrier", "center"]
_potrf, _potri = sla.lapack.zpotrf, sla.lapack.zpotri
_gesv = sla.lapack.dgesv
_potrf_d, _potrs_d = sla.lapack.dpotrf, sla.lapack.dpotrs


class Barrier:
    """phi(x, s) = tau s - log det(s Dk - A(x) + b D(x)) - log det D(x) - log(R2 - |g|^2)."""

    def __init__(self, par: Param, M, Dk, b, R2, a, work: Work | None = None):
        self.par, self.M, self.Mh, self.Dk, self.b, self.R2 = par, M, M.conj().T, Dk, b, R2
        self.work = Work() if work is None else work     # scratch of the full Hessian
        self.a = a                 # normalization a @ x[:pD] = N
        self.dk = np.real(np.diag(Dk)).copy()
        self._dense = None         # DenseSystem of kkt_dense, built on first use

    def value(self, z, tau):
        """phi at z = (x, s) and the factors reused by :meth:`newton` and :meth:`retau`:
        (Cholesky factor of S, D's factor, |g|^2, the three log terms); (inf, None) outside."""
        par = self.par
        x, s = z[:-1], z[-1]
        xg = x[par.pD:]
        q = float(xg @ xg)
        if q >= self.R2:
            return np.inf, None
        shift = EPS / par.N * float(par.a @ x[:par.pD])
        if par.full:
            S, logdet_d, Ld = (self._s_dense(z) if use_dense(par)
                               else self._s_entries(x, s, shift))
        else:
            S, logdet_d, Ld = self._s_diag(x, s, shift)
        if S is None:
            return np.inf, None
        Ls, info = _potrf(S, lower=1, clean=0)    # reads the lower triangle only
        if info != 0:
            return np.inf, None
        logs = (2.0 * np.log(Ls.diagonal().real).sum(), logdet_d, np.log(self.R2 - q))
        return _phi(tau, s, logs), (Ls, Ld, q, logs)

    @staticmethod
    def retau(z, tau, fac):
        """:meth:`value` at the same point for another weight ``tau`` (the log-det terms do
        not depend on it: no new factorization), bit-identical to a fresh evaluation."""
        return _phi(tau, z[-1], fac[3]), fac

    def _s_diag(self, x, s, shift):
        """S for diagonal D and G (one product; D's factor is its diagonal e = d - shift)."""
        d, g = self.par.diag(x)
        e = d - shift
        if e.min() <= 0:
            return None, 0.0, None
        GM = g[:, None] * self.M
        S = -((self.Mh * d[None, :]) @ self.M) - 1j * (GM - GM.conj().T)
        S.flat[::len(d) + 1] += s * self.dk + self.b * d
        return S, float(np.log(e).sum()), e

    def _s_dense(self, z):
        """S and the shifted D's factor from the stacked basis (small problems)."""
        S, Dsh = self.dense().matrices(z)
        try:
            Ld = np.linalg.cholesky(Dsh)
        except np.linalg.LinAlgError:
            return None, 0.0, None
        return S, 2.0 * float(np.sum(np.log(np.diag(Ld).real))), Ld

    def _s_entries(self, x, s, shift):
        D, G = self.par.mats(x)
        GM = G @ self.M
        S = s * self.Dk + self.b * D - self.Mh @ D @ self.M - 1j * (GM - GM.conj().T)
        try:
            Ld = np.linalg.cholesky(D - shift * np.eye(self.par.N))
        except np.linalg.LinAlgError:
            return None, 0.0, None
        return S, 2.0 * float(np.sum(np.log(np.diag(Ld).real))), Ld

    def newton(self, z, tau, fac):
        """Newton direction (with tr D fixed) and decrement."""
        if not self.par.full:
            return self.newton_diag(z, tau, fac)
        if use_dense(self.par):
            return _solve_kkt(*self.kkt_dense(z, tau, fac))
        return self.newton_entries(z, tau, fac)

    def kkt_dense(self, z, tau, fac):
        """(KKT matrix, gradient) of the full parametrization from the stacked basis
        (:mod:`~smartbeam.robust._mu_dense`; small problems)."""
        Ls, Ld, q, _ = fac
        return self.dense().kkt(Ls, Ld, tau, z[self.par.pD:-1], self.R2 - q, self.a)

    def dense(self) -> DenseSystem:
        """The stacked derivatives of this level (built on first use)."""
        if self._dense is None:
            self._dense = DenseSystem(self.par, self.M, self.Dk, self.b)
        return self._dense

    def newton_diag(self, z, tau, fac):
        """:meth:`newton` for diagonal D and G in two N x N products.

        With W = S^-1, X = W M^*, Y = M X (W, Y Hermitian) and D_k = diag(dk), every Hessian
        block is a real elementwise product: HDD = b^2 |W|^2 - b(|X|^2 + |X|^2^T) + |Y|^2,
        HGG = 2 Re(Y o conj W - X^* o conj X), HDG = 2 Im(b W o conj X - X^* o conj Y), and
        the s-couplings are diag(W D_k W) = |W|^2 dk, diag(M W D_k W M^*) = |X|^2^T dk,
        diag(M W D_k W) = (W o conj X)^T dk; the 0/1 maps of ``par`` sum them onto x.
        """
        par, t, dk = self.par, self.b, self.dk
        Ls, e, q, _ = fac
        W = _inverse(Ls)
        X = W @ self.Mh
        Y = self.M @ X
        P, Pe = par.Ddiag, par.Ddiag_e
        aW2, aX2 = np.abs(W) ** 2, np.abs(X) ** 2
        HDD = (t * t) * aW2 - t * (aX2 + aX2.T) + np.abs(Y) ** 2
        ie = 1.0 / e                              # 1 / (d - shift)
        dW, dQ = W.diagonal().real, aW2 @ dk
        p, pD = par.size, par.pD
        K = np.zeros((p + 2, p + 2))
        grad = np.empty(p + 1)
        eye = par.eye_D
        K[:pD, :pD] = (HDD if eye else P.T @ HDD @ P) + (Pe.T * (ie * ie)[None, :]) @ Pe
        gd = Y.diagonal().real - t * dW
        grad[:pD] = (gd if eye else gd @ P) - ie @ Pe
        kd = t * dQ - dk @ aX2
        K[:pD, p] = K[p, :pD] = kd if eye else kd @ P
        if par.pG:
            Qg = par.Gdiag
            Xc = X.conj()
            Xs = Xc.T
            WX = W * Xc
            HGG = 2.0 * np.real(Y * W.conj() - Xs * Xc)
            HDG = 2.0 * np.imag(t * WX - Xs * Y.conj())
            xg = z[pD:-1]
            den = self.R2 - q
            both = eye and par.eye_G
            K[pD:p, pD:p] = ((HGG if par.eye_G else Qg.T @ HGG @ Qg)
                             + (2.0 / den) * np.eye(par.pG)
                             + (4.0 / den**2) * np.outer(xg, xg))
            K[:pD, pD:p] = HDG if both else P.T @ HDG @ Qg
            K[pD:p, :pD] = K[:pD, pD:p].T
            gx = 2.0 * X.diagonal().imag
            grad[pD:p] = (gx if par.eye_G else gx @ Qg) + 2.0 * xg / den
            kg = 2.0 * (dk @ WX).imag
            K[pD:p, p] = K[p, pD:p] = kg if par.eye_G else kg @ Qg
        K[p, p] = dQ @ dk
        K[:pD, p + 1] = K[p + 1, :pD] = self.a
        grad[p] = tau - dW @ dk
        return _solve_kkt(K, grad)

    def newton_entries(self, z, tau, fac):
        """:meth:`newton` for the full Hermitian parametrization (entry gathers)."""
        return _solve_kkt(*self.kkt_entries(z, tau, fac), self.work)

    def kkt_entries(self, z, tau, fac):
        """(KKT matrix, gradient) of :meth:`newton_entries`.

        The entry-space Hessian blocks are sums of products F[c1, r2] F'[c2, r1] over the
        N x N matrices W = S^-1, X = W M^*, X^*, Y = M X; F[c2, r1] is the transpose of the
        gather F[c1, r2], so each matrix is gathered once over the D entries (the G blocks
        are slices: G's entries are D's first).
        They map to the parameters by :class:`EntryMap` gathers, Re(C^T H C); the barrier
        of D - h (a @ x) I adds the rank-two correction of its shift (h = EPS / N).
        """
        par, M, Mh, Dk, t = self.par, self.M, self.Mh, self.Dk, self.b
        Ls, Ld, q, _ = fac
        N = par.N
        W = _inverse(Ls)
        Di = _inverse(Ld)
        X = W @ Mh
        Xs = X.conj().T
        Y = M @ X
        Q = W @ Dk @ W
        f, wk = par.fD, self.work
        nD = len(par.rD)
        Wa, Xa, Xsa, Ya, Dia = (_gather(F, f, wk, key)
                                for F, key in zip((W, X, Xs, Y, Di), "wxsyd", strict=True))
        HDD, T1, T2, H2 = (wk.get(key, (nD, nD)) for key in ("H", "T1", "T2", "H2"))
        np.multiply(Wa, Wa.T, out=HDD)
        HDD *= t * t
        np.multiply(Xa, Xsa.T, out=T1)
        np.add(T1, T1.T, out=T2)
        T2 *= t
        HDD -= T2
        np.multiply(Ya, Ya.T, out=T1)
        HDD += T1
        np.multiply(Dia, Dia.T, out=H2)
        HDD += H2
        rc = (par.cD, par.rD)
        mD, a, h, dg = par.mapD, par.a, EPS / N, par.diag_D
        p, pD = par.size, par.pD
        K = wk.get("K", (p + 2, p + 2), float)
        K[p:] = K[:, p:] = 0.0          # every other entry is assigned below
        Hd = H2[:, dg].sum(axis=1)
        u = h * mD.vec_re(Hd) - (0.5 * h * h * float(np.real(Hd[dg].sum()))) * a
        K[:pD, :pD] = sandwich(mD, HDD, mD, wk, "DD")
        K[:pD, :pD] -= np.outer(u, a) + np.outer(a, u)
        grad = np.empty(p + 1)
        v = Di[rc]
        grad[:pD] = (mD.vec_re(Y[rc] - t * W[rc]) - mD.vec_re(v)
                     + (h * float(np.real(v[dg].sum()))) * a)
        K[:pD, p] = K[p, :pD] = mD.vec_re((t * Q - M @ Q @ Mh)[rc])
        if par.pG:
            self._kkt_g(K, grad, z, q, (W, X, Xs, Y, Q), (Wa, Xa, Xsa, Ya))
        K[p, p] = np.real(np.sum(Q * Dk.T))
        K[:pD, p + 1] = K[p + 1, :pD] = self.a
        grad[p] = tau - np.real(np.sum(W * Dk.T))
        return K, grad

    def _kkt_g(self, K, grad, z, q, mats, gathered):
        """The G rows of :meth:`kkt_entries` (real blocks), in place."""
        par, M, Mh, t, wk = self.par, self.M, self.Mh, self.b, self.work
        W, X, Xs, Y, Q = mats
        p, pD, nD, nG = par.size, par.pD, len(par.rD), len(par.rG)
        # the G entries are the first D entries (_full_entries): slices of the D gathers
        gw, gx, gxs, gy = (A[:nG, :nG] for A in gathered)
        dw, dx, dxs, dy = (A[:, :nG] for A in gathered)
        dwT, dxT, dxsT, dyT = (A[:nG].T for A in gathered)
        HGG, T = wk.get("HGG", (nG, nG)), wk.get("TG", (nG, nG))
        np.multiply(gy, gw.T, out=HGG)
        np.multiply(gw, gy.T, out=T)
        HGG += T
        np.multiply(gxs, gxs.T, out=T)
        HGG -= T
        np.multiply(gx, gx.T, out=T)
        HGG -= T
        HDG, T = wk.get("HDG", (nD, nG)), wk.get("TDG", (nD, nG))
        np.multiply(dw, dxsT, out=HDG)           # HDG = -j (t (dw dxs^T - dx dw^T) ...)
        np.multiply(dx, dwT, out=T)
        HDG -= T
        HDG *= t
        np.multiply(dxs, dyT, out=T)
        HDG -= T
        np.multiply(dy, dxT, out=T)
        HDG += T
        HDG *= -1j
        mD, mG, rc = par.mapD, par.mapG, (par.cG, par.rG)
        xg = z[pD:-1]
        den = self.R2 - q
        grad[pD:p] = mG.vec_re(1j * (Xs - X)[rc]) + 2.0 * xg / den
        K[pD:p, pD:p] = sandwich(mG, HGG, mG, wk, "GG")
        K[pD:p, pD:p] += (4.0 / den**2) * np.outer(xg, xg)
        K[pD:p, pD:p].flat[::p - pD + 1] += 2.0 / den
        K[:pD, pD:p] = sandwich(mD, HDG, mG, wk, "DG")
        K[pD:p, :pD] = K[:pD, pD:p].T
        K[pD:p, p] = K[p, pD:p] = mG.vec_re(-1j * (M @ Q - Q @ Mh)[rc])


def _phi(tau, s, logs):
    """tau s - log det S - log det D - log(R^2 - |g|^2) from the three log terms."""
    return float(tau * s - logs[0] - logs[1] - logs[2])


def _gather(F, idx, work, key):
    """F.ravel()[idx]: large gathers into ``work``'s array ``key`` (no fresh pages)."""
    v = np.ascontiguousarray(F).ravel()
    if idx.size < 4096:
        return v.take(idx)
    return np.take(v, idx, out=work.get(key, idx.shape))


def _inverse(L):
    """S^-1 from the lower Cholesky factor of S (LAPACK potri, then the Hermitian fill: the
    lower triangle as computed, its conjugate transpose above, the diagonal's real part)."""
    Li, _ = _potri(L, lower=1)
    n = len(Li)
    W = np.where(_lower(n), Li, Li.conj().T)
    W.flat[::n + 1] = Li.flat[::n + 1].real
    return W


@lru_cache(maxsize=64)
def _lower(n: int) -> np.ndarray:
    """Boolean mask of the lower triangle (diagonal included) of an n x n matrix."""
    m = np.tri(n, dtype=bool)
    m.setflags(write=False)
    return m


def _solve_kkt(K, grad, work: Work | None = None):
    """Newton step of the equality-constrained (tr D fixed) system, and its decrement.

    With ``work`` (large systems): the Hessian block H = K[:-1, :-1] is positive definite
    (a barrier's Hessian), so the step is dz = y1 - (a.y1 / a.y2) y2 with H [y1 y2] = [-g a]
    by one Cholesky factorization of a reused Fortran-order copy (half an LU's work, no
    fresh pages); the LU of K if that factorization fails."""
    if work is not None:
        n = len(grad)
        B = work.get("chol", (n, n), float)
        np.copyto(B, K[:n, :n].T)              # B.T: H in Fortran order
        L, info = _potrf_d(B.T, lower=1, overwrite_a=1, clean=0)
        if info == 0:
            a = K[:n, n]
            Y, info = _potrs_d(L, np.column_stack([-grad, a]), lower=1)
            if info == 0:
                y1, y2 = Y[:, 0], Y[:, 1]
                dz = y1 - (float(a @ y1) / float(a @ y2)) * y2
                return dz, float(-grad @ dz)
    rhs = np.concatenate([-grad, [0.0]])
    _, _, dz, info = _gesv(K, rhs)
    if info != 0:
        dz = np.linalg.lstsq(K, rhs, rcond=None)[0]
    dz = dz[:-1]
    return dz, float(-grad @ dz)


def center(bar: Barrier, z, tau, val, fac, budget, dec_tol=1e-2, s_stop=-np.inf):
    """Damped Newton on phi(., tau) from a strictly feasible z; also stops once
    s = z[-1] < ``s_stop``."""
    used = 0
    a_last = 1.0
    while used < budget:
        dz, dec = bar.newton(z, tau, fac)
        used += 1
        if not np.isfinite(dec) or dec < 0:
            break
        # infeasible trial steps cost a failed Cholesky each; the damped step 1/(1 + lambda)
        # always passes (phi is self-concordant), and accepted steps exceed 4x it in 0.2 %
        # of the study's 14,000 steps, so trials start at the power of two above 4x it
        # (same halving grid: the same step unless that one was longer)
        cap = 2.0 ** math.ceil(math.log2(4.0 / (1.0 + math.sqrt(dec))))
        a = min(1.0, 4.0 * a_last, cap)
        while a > 1e-10:
            v2, f2 = bar.value(z + a * dz, tau)
            if v2 <= val - 0.25 * a * dec:
                break
            a *= 0.5
        else:
            break
        z, val, fac, a_last = z + a * dz, v2, f2, a
        if dec < dec_tol or z[-1] < s_stop:
            break
    return z, val, fac, used
