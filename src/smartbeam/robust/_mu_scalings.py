"""Linear parametrization of the D-G scalings of the mixed-mu upper bound.

``x -> (D(x), G(x))``: one real parameter per diagonal entry (``full=False``: one number per
scalar of a repeated block, ``d I`` on a full block) or per entry of a full Hermitian
``k x k`` block (``full=True``), stored as sparse entry lists so that ``D[r, c] = C @ x``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ._square import Square

#: relative lower bound on D kept by the barrier: D - EPS (tr D / N) I > 0
EPS = 1e-8
__all__ = ["EPS", "Param", "param_for", "lam_max", "lam_max_diag", "full_size", "normalize"]


class Param:
    """Linear map x -> (D, G): entries (r, c) of D and G get C @ x."""

    def __init__(self, kinds, sizes, full: bool):
        ends = np.cumsum([0, *sizes])
        d_ent, g_ent = [], []          # (row, col, param, value)
        pD = pG = 0
        for kind, k, start in zip(kinds, sizes, ends[:-1], strict=True):
            if kind == "f":
                d_ent += [(start + i, start + i, pD, 1.0) for i in range(k)]
                pD += 1
                continue
            ent, pD = _block_entries(start, k, pD, full)
            d_ent += ent
            if kind == "r":
                ent, pG = _block_entries(start, k, pG, full)
                g_ent += ent
        self.N, self.full, self.pD, self.pG = int(ends[-1]), full, pD, pG
        self.rD, self.cD, self.CD = _entries(d_ent, pD)
        self.rG, self.cG, self.CG = _entries(g_ent, pG)
        diag = self.rD == self.cD
        self.a = np.real(self.CD[diag].sum(axis=0))           # tr of each D basis matrix
        # D (diagonal) of the padded problem as a function of x: used to fit starting points
        # D - EPS (tr D / N) I: the barrier keeps D well conditioned (cond <= ~N / EPS)
        self.CDe = self.CD - (EPS / self.N) * np.outer(diag, self.a)
        self.Ddiag = np.zeros((self.N, pD))
        np.add.at(self.Ddiag, self.rD[diag], np.real(self.CD[diag]))
        self.Ddiag_e = self.Ddiag - (EPS / self.N) * self.a[None, :]
        self.Gdiag = np.zeros((self.N, pG))
        gdiag = self.rG == self.cG
        np.add.at(self.Gdiag, self.rG[gdiag], np.real(self.CG[gdiag]))
        # one parameter per scalar (no full block): the diagonal maps are the identity
        self.eye_D = bool(self.Ddiag.shape[0] == self.Ddiag.shape[1]
                          and np.array_equal(self.Ddiag, np.eye(self.N)))
        self.eye_G = bool(self.Gdiag.shape[0] == self.Gdiag.shape[1]
                          and np.array_equal(self.Gdiag, np.eye(self.N)))
        # transposes for the Hessian products C^T H C: sparse (<= 2 nonzeros per row of C)
        # for full blocks, dense for the diagonal parametrization
        tr = (lambda C: sp.csr_matrix(C.T)) if full else (lambda C: np.ascontiguousarray(C.T))
        self.sDT, self.sDeT, self.sGT = tr(self.CD), tr(self.CDe), tr(self.CG)
        # flat (C order) indices F[c1, r2] of the D entry pairs (e1 = (r1, c1), e2 = (r2, c2));
        # the Hessian's other factor F[c2, r1] is the transpose of the same gather, and when
        # the G entries are the first D entries (real blocks first) every G block is a slice
        self.fD = self.cD[:, None] * self.N + self.rD[None, :]
        nG = len(self.rG)
        self.g_prefix = bool(nG <= len(self.rD) and np.array_equal(self.rG, self.rD[:nG])
                             and np.array_equal(self.cG, self.cD[:nG]))
        self.fG = self.cG[:, None] * self.N + self.rG[None, :]
        self.fDG = self.cD[:, None] * self.N + self.rG[None, :]
        self.fGD = self.cG[:, None] * self.N + self.rD[None, :]

    @property
    def size(self) -> int:
        return self.pD + self.pG

    def diag(self, x):
        """Diagonals (d, g) of D and G for the diagonal parametrization."""
        d = x[:self.pD] if self.eye_D else self.Ddiag @ x[:self.pD]
        g = (x[self.pD:] if self.eye_G else self.Gdiag @ x[self.pD:]) if self.pG \
            else np.zeros(self.N)
        return d, g

    def lam(self, M, x) -> float:
        """:func:`lam_max` at the scalings of ``x`` (diagonal ones without forming D, G)."""
        if self.full:
            return lam_max(M, *self.mats(x))
        return lam_max_diag(M, *self.diag(x))

    def mats(self, x):
        D = np.zeros((self.N, self.N), dtype=complex)
        G = np.zeros((self.N, self.N), dtype=complex)
        D[self.rD, self.cD] = self.CD @ x[:self.pD]
        if self.pG:
            G[self.rG, self.cG] = self.CG @ x[self.pD:]
        return D, G


def _block_entries(start: int, k: int, p: int, full: bool):
    """Entries of a k x k Hermitian block: X real k x k -> (X+X^T)/2 + j(X-X^T)/2."""
    ent = []
    if not full:
        return [(start + i, start + i, p + i, 1.0) for i in range(k)], p + k
    for i in range(k):
        for j in range(k):
            q = p + i * k + j
            if i == j:
                ent.append((start + i, start + i, q, 1.0))
            else:
                ent += [(start + i, start + j, q, 0.5 + 0.5j),
                        (start + j, start + i, q, 0.5 - 0.5j)]
    return ent, p + k * k


def _entries(ent, p):
    # sum duplicates (r, c) so that D[r, c] = C @ x is a plain assignment
    keys = {}
    for r, c, q, v in ent:
        keys.setdefault((r, c), []).append((q, v))
    rows = np.array([k[0] for k in keys], dtype=int)
    cols = np.array([k[1] for k in keys], dtype=int)
    C = np.zeros((len(keys), p), dtype=complex)
    for i, lst in enumerate(keys.values()):
        for q, v in lst:
            C[i, q] += v
    return rows, cols, C


@lru_cache(maxsize=32)
def param_for(kinds: tuple, sizes: tuple, full: bool) -> Param:
    return Param(kinds, sizes, full)


def lam_max(M, D, G) -> float:
    """lambda_max(M^* D M + j(G M - M^* G), D); inf if D is not positive definite."""
    try:
        L = np.linalg.cholesky(D)
    except np.linalg.LinAlgError:
        return np.inf
    GM = G @ M
    A = M.conj().T @ D @ M + 1j * (GM - GM.conj().T)
    Li = sla.solve_triangular(L, np.eye(len(D)), lower=True, check_finite=False)
    H = Li @ A @ Li.conj().T
    return float(np.linalg.eigvalsh(0.5 * (H + H.conj().T))[-1])


def lam_max_diag(M, d, g) -> float:
    """:func:`lam_max` for diagonal D = diag(d), G = diag(g): with r = d^(-1/2), the
    eigenvalues of r (M^* D M + j(G M - M^* G)) r (no factorization of D)."""
    if not d.min() > 0:
        return np.inf
    GM = g[:, None] * M
    A = (M.conj().T * d[None, :]) @ M + 1j * (GM - GM.conj().T)
    r = 1.0 / np.sqrt(d)
    H = (r[:, None] * A) * r[None, :]
    return float(np.linalg.eigvalsh(0.5 * (H + H.conj().T))[-1])


def full_size(sq: Square) -> int:
    """Number of real parameters of the full Hermitian D-G scalings."""
    return sum(1 if kind == "f" else (2 if kind == "r" else 1) * k * k
               for kind, k in zip(sq.kinds, sq.sizes, strict=True))


def normalize(par: Param, x):
    x = np.array(x, dtype=float)
    return x * (par.N / (par.a @ x[:par.pD]))
