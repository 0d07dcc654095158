"""Linear parametrization of the D-G scalings of the mixed-mu upper bound.

``x -> (D(x), G(x))``: one real parameter per diagonal entry (``full=False``: one number per
scalar of a repeated block, ``d I`` on a full block) or per entry of a full Hermitian
``k x k`` block (``full=True``), stored as sparse entry lists so that ``D[r, c] = C @ x``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.linalg as sla

from ._square import Square

#: relative lower bound on D kept by the barrier: D - EPS (tr D / N) I > 0
EPS = 1e-8
__all__ = ["EPS", "EntryMap", "Param", "Work", "sandwich", "param_for", "lam_max",
           "lam_max_diag", "full_size", "normalize"]


class Param:
    """Linear map x -> (D, G): entries (r, c) of D and G get C @ x."""

    def __init__(self, kinds, sizes, full: bool):
        ends = np.cumsum([0, *sizes])
        if full:
            d_ent, g_ent, pD, pG = _full_entries(kinds, sizes, ends)
        else:
            d_ent, g_ent = [], []          # (row, col, param, value)
            pD = pG = 0
            for kind, k, start in zip(kinds, sizes, ends[:-1], strict=True):
                if kind == "f":
                    d_ent += [(start + i, start + i, pD, 1.0) for i in range(k)]
                    pD += 1
                    continue
                d_ent += [(start + i, start + i, pD + i, 1.0) for i in range(k)]
                pD += k
                if kind == "r":
                    g_ent += [(start + i, start + i, pG + i, 1.0) for i in range(k)]
                    pG += k
        self.N, self.full, self.pD, self.pG = int(ends[-1]), full, pD, pG
        self.rD, self.cD, self.CD = _entries(d_ent, pD)
        self.rG, self.cG, self.CG = _entries(g_ent, pG)
        diag = self.rD == self.cD
        self.a = np.real(self.CD[diag].sum(axis=0))           # tr of each D basis matrix
        # D (diagonal) of the padded problem as a function of x: used to fit starting points
        # D - EPS (tr D / N) I: the barrier keeps D well conditioned (cond <= ~N / EPS)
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
        if full:     # the Hessian's gathers (Barrier.kkt_entries): full parametrization only
            self._hessian_maps(diag)

    def _hessian_maps(self, diag):
        """The maps x -> entries for the Hessian products Re(C^T H C) and the flat (C order)
        indices F[c1, r2] of the D entry pairs (e1 = (r1, c1), e2 = (r2, c2)); the Hessian's
        other factor F[c2, r1] is the transpose of the same gather, and since the G entries
        are the first D entries (:func:`_full_entries`), every G block is a slice of it."""
        self.mapD = EntryMap(self.CD, self.rD, self.cD)
        self.mapG = EntryMap(self.CG, self.rG, self.cG)
        self.diag_D = np.flatnonzero(diag)       # the diagonal entries of D (the shift)
        self.fD = self.cD[:, None] * self.N + self.rD[None, :]
        nG = len(self.rG)
        if not (np.array_equal(self.rG, self.rD[:nG]) and np.array_equal(self.cG, self.cD[:nG])):
            raise AssertionError("full parametrization: G's entries must be D's first")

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


class Work:
    """Scratch arrays of one optimization, reused across its Newton steps (a fresh large
    temporary per step costs its page faults: measured 3.6x the arithmetic of the
    full-scaling Hessian on the paper's 28 x 28 problem). Local to one call: thread-safe."""

    def __init__(self):
        self._arrays: dict = {}

    def coefficients(self, key: str, A, B):
        """(P, Q) of :func:`sandwich` for the maps A, B (built once per optimization)."""
        pq = self._arrays.get(key + "PQ")
        if pq is None:
            a1, a2, b1, b2 = A.a1[:A.n1], A.a2[:A.n1], B.a1[:B.n1], B.a2[:B.n1]
            pq = self._arrays[key + "PQ"] = (np.outer(a1, b1) + np.outer(a2, b2).conj(),
                                             np.outer(a1, b2).conj() + np.outer(a2, b1))
        return pq

    def get(self, key: str, shape: tuple, dtype=complex) -> np.ndarray:
        a = self._arrays.get(key)
        if a is None or a.shape != shape or a.dtype != dtype:
            a = self._arrays[key] = np.empty(shape, dtype)
        return a


def sandwich(A: EntryMap, H, B: EntryMap, work: Work, key: str):
    """Re(C_A^T H C_B), the parameter-space block of an entry-space Hessian block ``H``.

    For Hermitian-preserving forms (every block of the mu barrier's Hessian), transposing
    both entries conjugates: H[s(e1), s(e2)] = conj H[e1, e2]. On the aligned layout
    (entry q = parameter q, coefficients a1 on it and a2 on its transpose s(q)) the four
    terms of C^T H C therefore reduce to Re(P o H) + Re(Q o H[s, :]) with the constant
    P = a1 b1^T + conj(a2 b2^T), Q = conj(a1 b2^T) + a2 b1^T: one row gather instead of
    four. Multi-entry parameters (d I on full blocks) are dense rows and columns.
    """
    n, m = A.n1, B.n1
    P, Q = work.coefficients(key, A, B)
    out = work.get(key + "K", (A.p, B.p), float)
    T, Hs = work.get(key + "T", (n, m)), work.get(key + "S", (n, m))
    Hm = H[:, :m]
    np.multiply(P, Hm[:n], out=T)
    np.take(Hm, A.sigma, axis=0, out=Hs)
    Hs *= Q
    T += Hs
    out[:n, :m] = T.real
    if A.multi.size:
        out[n:] = B.right(A.Cm.T @ H).real
    if B.multi.size:
        X = H @ B.Cm
        out[:n, m:] = np.real(X[:n] * A.a1c[:n] + X[A.sigma] * A.a2c[:n])
    return out


class EntryMap:
    """The linear map of a full :class:`Param` from its parameters to the entries
    (``rows``, ``cols``) of D (or G), ``entries = C @ x``, applied by gathers on the layout
    of :func:`_full_entries` (``aligned``): parameter q < n1 touches its own entry q and
    its transpose sigma(q); ``d I`` on a full block touches k entries and is kept as a
    dense column (``multi``, the trailing parameters)."""

    def __init__(self, C, rows, cols):
        p = C.shape[1]
        self.p = p
        self.e1, self.e2 = np.zeros(p, dtype=int), np.zeros(p, dtype=int)
        self.a1, self.a2 = np.zeros(p, dtype=complex), np.zeros(p, dtype=complex)
        multi = []
        for q in range(p):
            nz = np.flatnonzero(C[:, q])
            if len(nz) == 2 and nz[1] == q:      # the parameter's own entry first
                nz = nz[::-1]
            own = len(nz) in (1, 2) and nz[0] == q
            if not own or (len(nz) == 2 and (rows[nz[0]] != cols[nz[1]]
                                             or cols[nz[0]] != rows[nz[1]])):
                multi.append(q)                  # d I on a full block: a dense column
                continue
            if len(nz):
                self.e1[q], self.a1[q] = nz[0], C[nz[0], q]
                self.e2[q] = nz[-1]
                if len(nz) == 2:
                    self.a2[q] = C[nz[1], q]
        self.multi = np.array(multi, dtype=int)
        self.Cm = np.ascontiguousarray(C[:, self.multi])
        # the layout of _full_entries: entry q is parameter q's own for q < n1, the
        # others are the trailing multi-entry parameters; sigma = the transposed entry
        self.n1 = p - len(multi)
        if not (np.array_equal(self.e1[:self.n1], np.arange(self.n1))
                and np.array_equal(self.multi, np.arange(self.n1, p))
                and (self.e2[:self.n1] < self.n1).all()):
            raise AssertionError("EntryMap needs the layout of _full_entries")
        self.sigma = self.e2[:self.n1]
        self.a1c, self.a2c = self.a1[:, None], self.a2[:, None]
        for arr in (self.e1, self.e2, self.a1, self.a2, self.multi, self.Cm):
            arr.setflags(write=False)     # shared by threads through param_for's cache

    def right(self, R):
        """R @ C for a few-row array R (the multi-entry parameters' rows)."""
        out = R[:, self.e1] * self.a1 + R[:, self.e2] * self.a2
        if self.multi.size:
            out[:, self.multi] = R @ self.Cm
        return out

    def vec_re(self, v):
        """Re(C^T v) for an entry vector v."""
        out = np.real(v[self.e1] * self.a1 + v[self.e2] * self.a2)
        if self.multi.size:
            out[self.multi] = np.real(v @ self.Cm)
        return out


def _full_entries(kinds, sizes, ends):
    """Entries (row, col, param, value) of the full Hermitian parametrization, laid out for
    the Hessian's gathers (:func:`sandwich`): the parameters of the real blocks, then of the
    complex repeated ones, then d I of each full block; a k x k block's parameter X_ij
    gives (X_ij + X_ji)/2 + j(X_ij - X_ji)/2 at (i, j). Entry q is parameter q's own
    (i, j) (listed first, in parameter order), then come the transposes (all listed by
    then) and the full blocks' diagonals; G (real blocks) has D's first entries."""
    order = [b for kind in "rcf" for b, kb in enumerate(kinds) if kb == kind]
    first, second, multi, g_first, g_second = [], [], [], [], []
    pD = pG = 0
    for b in order:
        kind, k, start = kinds[b], sizes[b], int(ends[b])
        if kind == "f":
            multi += [(start + i, start + i, pD, 1.0) for i in range(k)]
            pD += 1
            continue
        for i in range(k):
            for j in range(k):
                r, c = start + i, start + j
                one = [(r, c, 1.0 if i == j else 0.5 + 0.5j)]
                two = [] if i == j else [(c, r, 0.5 - 0.5j)]
                first += [(r_, c_, pD, v) for r_, c_, v in one]
                second += [(r_, c_, pD, v) for r_, c_, v in two]
                pD += 1
                if kind == "r":
                    g_first += [(r_, c_, pG, v) for r_, c_, v in one]
                    g_second += [(r_, c_, pG, v) for r_, c_, v in two]
                    pG += 1
    return first + second + multi, g_first + g_second, pD, pG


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
