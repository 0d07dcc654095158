r"""Newton system of the full-scaling barrier from stacked basis matrices (small problems).

The barrier :math:`\phi = \tau s - \log\det S - \log\det(D - h\,(a\cdot x) I) - \log(R^2 - |g|^2)`
(:class:`~smartbeam.robust._mu_barrier.Barrier`) is affine in z = (x, s) inside both
determinants: :math:`S = \sum_i z_i S_i` with :math:`S_i = b B_i - M^* B_i M` for a D
parameter, :math:`-j(B_i M - M^* B_i)` for a G parameter and :math:`D_k` for s. With
:math:`S = L L^*` and :math:`U_i = L^{-1} S_i L^{-*}` (Hermitian), the Hessian of
:math:`-\log\det S` is the Gram matrix :math:`\mathrm{Re}\,\langle U_i, U_j\rangle` and its
gradient :math:`-\mathrm{tr}\,U_i`; likewise for D. Two stacked triangular products and one
Gram product per step: for small problems (:data:`DENSE_MAX_PN`) a few numpy calls, where the
entry gathers of ``Barrier.kkt_entries`` (built for the paper's 28 x 28 problem with ~400
parameters, where the Gram product would cost p^2 N^2) are some sixty.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ._mu_scalings import EPS, Param

__all__ = ["DENSE_MAX_N", "DENSE_MAX_PN", "DenseSystem", "use_dense"]

#: parameters x rows, and rows, up to which the full parametrization's Newton system uses the
#: stacked basis (measured per step against the entry gathers, one BLAS thread: 3x faster
#: at N = 8 with 11-34 parameters, 1.5x at N = 12 with 60, even at N = 16 with 42
#: (p N = 672), slower from p N ~ 1,000 on; the stacked products cost p N^3 per step, so
#: large N with few parameters stays with the gathers)
DENSE_MAX_PN = 800
DENSE_MAX_N = 16
_trtri = sla.lapack.ztrtri


def use_dense(par: Param) -> bool:
    """Whether the full parametrization ``par`` is small enough for :class:`DenseSystem`."""
    return par.full and par.N <= DENSE_MAX_N and par.size * par.N <= DENSE_MAX_PN


def _basis(par: Param):
    """(B_D, B_G): the basis matrices D(e_i), G(e_i) of the parametrization, stacked."""
    BD = np.zeros((par.pD, par.N, par.N), dtype=complex)
    BG = np.zeros((par.pG, par.N, par.N), dtype=complex)
    BD[:, par.rD, par.cD] = par.CD.T
    if par.pG:
        BG[:, par.rG, par.cG] = par.CG.T
    return BD, BG


class DenseSystem:
    """The stacked derivatives of S and of the shifted D for one barrier level (fixed b,
    D_k); :meth:`kkt` assembles the Newton system at a point from its Cholesky factors."""

    def __init__(self, par: Param, M, Dk, b: float):
        BD, BG = _basis(par)
        N = par.N
        Mh = M.conj().T
        dS = [b * BD - Mh @ BD @ M]
        if par.pG:
            GM = BG @ M
            dS.append(-1j * (GM - np.swapaxes(GM.conj(), 1, 2)))
        dS.append(Dk[None])
        self.dS = np.concatenate(dS)                               # (p + 1, N, N)
        shift = (EPS / N) * par.a
        self.dD = BD - shift[:, None, None] * np.eye(N)[None]      # (pD, N, N)
        self._flat = (self.dS.reshape(len(self.dS), -1), self.dD.reshape(len(self.dD), -1))
        self.par = par

    def matrices(self, z):
        """(S, D - h (a . x) I) at z = (x, s): one product each."""
        fS, fD = self._flat
        N = self.par.N
        return (z @ fS).reshape(N, N), (z[:self.par.pD] @ fD).reshape(N, N)

    def kkt(self, Ls, Ld, tau: float, xg, den: float, a):
        """(KKT matrix, gradient) at the point with factors ``Ls`` of S and ``Ld`` of the
        shifted D (lower, as from potrf / cholesky), G parameters ``xg`` and
        ``den = R^2 - |g|^2``; ``a`` is the tr D normalization."""
        par = self.par
        p, pD = par.size, par.pD
        U = _congruence(Ls, self.dS)
        V = _congruence(Ld, self.dD)
        K = np.zeros((p + 2, p + 2))
        K[:p + 1, :p + 1] = _gram(U)
        K[:pD, :pD] += _gram(V)
        grad = -np.real(np.trace(U, axis1=1, axis2=2))
        grad[:pD] -= np.real(np.trace(V, axis1=1, axis2=2))
        grad[p] += tau
        if par.pG:
            grad[pD:p] += 2.0 * xg / den
            K[pD:p, pD:p] += (4.0 / den**2) * np.outer(xg, xg)
            K[pD:p, pD:p].flat[::p - pD + 1] += 2.0 / den
        K[:pD, p + 1] = K[p + 1, :pD] = a
        return K, grad


def _congruence(L, A):
    """L^-1 A_i L^-* for the stack A (L lower triangular)."""
    Li, info = _trtri(np.tril(L), lower=1)
    if info != 0:
        raise np.linalg.LinAlgError("singular Cholesky factor")
    return Li @ A @ Li.conj().T


def _gram(U):
    """Re <U_i, U_j> for a stack of Hermitian matrices."""
    F = U.reshape(U.shape[0], -1)
    return np.real(F.conj() @ F.T)
