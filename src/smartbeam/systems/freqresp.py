r"""Fast and accurate frequency response of a continuous-time state-space system.

:math:`G(j\omega) = D + C (j\omega I - A)^{-1} B` is evaluated without a dense solve per
frequency. The state matrix is first balanced (``scipy.linalg.matrix_balance``, an exact
diagonal similarity by powers of two), which removes the bad scaling of physical
coordinates. Then one of two factorizations is computed once:

``"eig"``
    :math:`A = V \Lambda V^{-1}` when the eigenvector matrix is well conditioned
    (:math:`\kappa_1(V) \le 10^6`, estimated by LAPACK ``gecon``; up to :math:`10^{10}` as
    the preconditioner of a refinement step). The response is a sum of
    modal terms, one matrix product for all frequencies: :math:`O(n\,n_y n_u)` per frequency.
``"schur"``
    The complex Schur form :math:`A = Z T Z^H` (unitary :math:`Z`, triangular :math:`T`), with
    one triangular solve per frequency, :math:`O(n^2 n_u)`; backward stable for any
    :math:`A` (Laub 1981 uses the Hessenberg form to the same end).

``"auto"`` (default) picks ``"eig"`` when :math:`\kappa_1(V) \le 10^{10}` (above
:math:`10^6` always with a refinement step, see :func:`freqresp`), else ``"schur"``.
Accuracy is relative to the size of the modal terms: where many terms cancel (far above the
bandwidth of a system of high relative degree) the relative error of a tiny response grows.

References
----------
A. J. Laub, "Efficient multivariable frequency response computations", IEEE TAC 26(2)
(1981) 407-408.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import numpy as np
import scipy.linalg as sla

from .._threads import with_blas_threads
from ..errors import ConfigError
from ._ss import as_arrays

__all__ = ["freqresp", "sigma"]

_MAX_COND = 1e6  # largest 1-norm condition number of V for the plain modal sum
_MAX_COND_REFINED = 1e10  # ... for the modal sum as preconditioner of a refinement step
_STIFF = 1e6  # ||A_bal||_1 / min|lambda| above which freqresp refines by default
_CHUNK = 2_000_000  # complex entries of one block of modal weights (memory bound)
_METHODS = ("auto", "eig", "schur")


def _balanced(A):
    """``(A_b, T)``: ``A_b = T^-1 A T``, the exact diagonal (and permutation) balancing."""
    return sla.matrix_balance(A, permute=True, scale=True)


def balanced_poles(A) -> np.ndarray:
    """The eigenvalues of ``A`` as :class:`Evaluator` computes its poles (of the balanced
    matrix), without the eigenvectors (a stability test only needs these)."""
    A = np.asarray(A, dtype=float)
    if A.shape[0] == 0:
        return np.zeros(0, complex)
    return sla.eigvals(_balanced(A)[0], check_finite=False)


def _balance(A, B, C):
    """Exact diagonal (and permutation) similarity that balances ``A``."""
    if A.shape[0] == 0:
        return A, B, C
    Ab, T = _balanced(A)
    Tinv = np.zeros_like(T)
    nz = T != 0  # T is a scaled permutation: one power of two per row and column
    Tinv.T[nz] = 1.0 / T[nz]
    return Ab, Tinv @ B, C @ T


def _rcond(V):
    """Reciprocal 1-norm condition number of ``V`` and its LU factors."""
    lu, piv = sla.lu_factor(V, check_finite=False)
    gecon = sla.get_lapack_funcs("gecon", (lu,))
    rcond, info = gecon(lu, np.linalg.norm(V, 1), norm="1")
    return (float(rcond) if info == 0 else 0.0), (lu, piv)


class Evaluator:
    """Factor ``A`` once, then evaluate :math:`G(j\\omega)` at any frequencies."""

    def __init__(self, A, B, C, D, method: str = "auto"):
        if method not in _METHODS:
            raise ConfigError("method", method, f"must be one of {_METHODS}")
        self.D = np.array(D)   # a copy: a cached evaluator must not see later edits
        Ab, Bb, Cb = _balance(A, B, C)
        self.balanced = (Ab, Bb, Cb)
        self.method = "eig"
        n = A.shape[0]
        if n == 0:
            self.poles = np.zeros(0, complex)
            self._Bt = np.zeros((0, B.shape[1]), complex)
            self._Ct = np.zeros((C.shape[0], 0), complex)
            return
        if method in ("auto", "eig"):
            lam, V = sla.eig(Ab, check_finite=False)
            rcond, lu = _rcond(V)
            self.cond = 1.0 / rcond if rcond > 0 else np.inf
            if method == "eig" or self.cond <= _MAX_COND_REFINED:
                self.poles, self._V, self._lu = lam, V, lu
                self._Bt = sla.lu_solve(lu, Bb.astype(complex), check_finite=False)
                self._Ct = Cb @ V
                return
        T, Z = sla.schur(Ab, output="complex", check_finite=False)
        self.method = "schur"
        self.cond = getattr(self, "cond", np.nan)
        self.poles = np.diag(T).copy()
        self._T, self._Z = T, Z
        self._Bt = Z.conj().T @ Bb
        self._Ct = Cb @ Z

    def __call__(self, omega, refine: int = 0) -> np.ndarray:
        """Response at real frequencies ``omega`` (1-D), shape ``(ny, nu, len(omega))``,
        with ``refine`` steps of iterative refinement of the state response."""
        omega = np.asarray(omega, dtype=float).ravel()
        ny, nu = self.D.shape
        G = np.empty((ny, nu, omega.size), complex)
        G[...] = self.D[:, :, None]
        finite = np.isfinite(omega)
        idx = np.flatnonzero(finite)
        if idx.size and self.poles.size:
            if refine:
                G[:, :, idx] += self._refined(omega[idx], refine)
            else:
                fn = self._modal if self.method == "eig" else self._schur
                G[:, :, idx] += fn(omega[idx])
        return G

    def default_refine(self) -> int:
        """1 for the Schur fallback or a stiff model, else 0 (see :func:`freqresp`)."""
        if self.poles.size == 0:
            return 0
        stiff = np.linalg.norm(self.balanced[0], 1) > _STIFF * np.min(np.abs(self.poles))
        return int(self.method == "schur" or stiff or self.cond > _MAX_COND)

    def _solve(self, w, R):
        """X[:, :, k] = (j w_k I - A_bal)^{-1} R[:, :, k] by the stored factorization
        (``R=None`` means B for every k); the products with V or Z are one matrix product
        for all frequencies of the chunk."""
        n, K = self._Bt.shape[0], w.size
        nu = self._Bt.shape[1] if R is None else R.shape[1]
        if self.method == "eig":
            Y = (self._Bt[:, :, None] if R is None
                 else sla.lu_solve(self._lu, R.reshape(n, nu * K),
                                   check_finite=False).reshape(n, nu, K))
            with np.errstate(divide="ignore", invalid="ignore"):
                Y = Y / (1j * w[None, None, :] - self.poles[:, None, None])
            return (self._V @ Y.reshape(n, nu * K)).reshape(n, nu, K)
        Rt = (np.broadcast_to(self._Bt[:, :, None], (n, nu, K)) if R is None
              else (self._Z.conj().T @ R.reshape(n, nu * K)).reshape(n, nu, K))
        Xt = np.empty((n, nu, K), complex)
        S = -self._T
        d = np.diag_indices_from(S)
        dT = np.diag(S).copy()
        with np.errstate(divide="ignore", invalid="ignore"):
            for k, wk in enumerate(w):
                S[d] = dT + 1j * wk
                Xt[:, :, k] = sla.solve_triangular(S, Rt[:, :, k], check_finite=False)
        return (self._Z @ Xt.reshape(n, nu * K)).reshape(n, nu, K)

    def _refined(self, w, steps):
        """C X with X refined against the residual B - (j w I - A) X in balanced coordinates
        (fixed-precision iterative refinement: the factorization only has to be a good
        preconditioner, the residual uses A itself)."""
        Ab, Bb, Cb = self.balanced
        n, nu = Bb.shape
        out = np.empty((Cb.shape[0], nu, w.size), complex)
        step = max(1, _CHUNK // max(1, n * nu))
        for k in range(0, w.size, step):
            wk = w[k:k + step]
            X = self._solve(wk, None)
            for _ in range(int(steps)):
                AX = (Ab @ X.reshape(n, -1)).reshape(X.shape)
                X = X + self._solve(wk, Bb[:, :, None] - 1j * wk * X + AX)
            out[:, :, k:k + step] = np.einsum("in,nuk->iuk", Cb, X)
        return out

    def _modal(self, w):
        n = self.poles.size
        ny, nu = self.D.shape
        if n * ny * nu > _CHUNK:  # many inputs and outputs: one product per frequency
            return self._modal_wide(w)
        M = (self._Ct.T[:, :, None] * self._Bt[:, None, :]).reshape(n, ny * nu)
        out = np.empty((ny * nu, w.size), complex)
        step = max(1, _CHUNK // n)
        with np.errstate(divide="ignore", invalid="ignore"):
            for k in range(0, w.size, step):
                R = 1.0 / (1j * w[None, k:k + step] - self.poles[:, None])
                out[:, k:k + step] = M.T @ R
        return out.reshape(ny, nu, w.size)

    def _modal_wide(self, w):
        """Ct diag(1 / (j w - lambda)) Bt as batched products, a few frequencies at a time
        (no n x ny nu table of modal weights)."""
        n = self.poles.size
        ny, nu = self.D.shape
        out = np.empty((w.size, ny, nu), complex)
        step = max(1, _CHUNK // (n * ny))
        with np.errstate(divide="ignore", invalid="ignore"):
            for k in range(0, w.size, step):
                R = 1.0 / (1j * w[k:k + step, None] - self.poles[None, :])
                out[k:k + step] = (self._Ct[None, :, :] * R[:, None, :]) @ self._Bt
        return np.moveaxis(out, 0, -1)

    def _schur(self, w):
        ny, nu = self.D.shape
        out = np.empty((ny, nu, w.size), complex)
        S = -self._T
        d = np.diag_indices_from(S)
        dT = np.diag(S).copy()
        with np.errstate(divide="ignore", invalid="ignore"):
            for k, wk in enumerate(w):
                S[d] = dT + 1j * wk
                X = sla.solve_triangular(S, self._Bt, check_finite=False)
                out[:, :, k] = self._Ct @ X
        return out



_Evaluator = Evaluator   # the old private name (tests)

def _omega(omega) -> np.ndarray:
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    if w.ndim != 1:
        raise ConfigError("omega", w.shape, "must be a scalar or a 1-D array (rad/s)")
    if np.isnan(w).any():
        raise ConfigError("omega", "NaN", "frequencies must be real numbers (rad/s), not NaN")
    return w


@with_blas_threads
def freqresp(sys, omega, method: str = "auto", refine: int | None = None) -> np.ndarray:
    r"""Frequency response :math:`G(j\omega) = D + C (j\omega I - A)^{-1} B`.

    Parameters
    ----------
    sys : GeneralizedPlant, control.StateSpace or (A, B, C, D)
        Continuous-time system (any stability).
    omega : float or array_like
        Frequencies in rad/s (1-D). ``inf`` (or ``-inf``) gives ``D``. Negative frequencies
        give the complex conjugate response.
    method : {"auto", "eig", "schur"}
        ``"eig"``: modal sum from a balanced eigen-decomposition; ``"schur"``: triangular
        solve per frequency in complex Schur coordinates; ``"auto"``: ``"eig"`` when the
        eigenvector matrix is well conditioned, else ``"schur"`` (see module notes).
    refine : int or None
        Steps of iterative refinement of the state response :math:`X` against the residual
        :math:`B - (j\omega I - A) X` computed with ``A`` itself. One step makes the result
        at least as accurate as a dense LU solve per frequency on stiff physical models (a
        200-element beam in physical coordinates: 5x better than LU, 50x better than no
        refinement) for about five extra :math:`O(n^2 n_u)` products per frequency (done as
        matrix-matrix products over all frequencies). ``0`` is the fastest
        (:math:`O(n\,n_y n_u)` per frequency with ``"eig"``). ``None`` (default): one step
        when the ``"schur"`` fallback is used, :math:`\kappa_1(V) > 10^6`, or the model is
        stiff (balanced :math:`\|A\|_1 > 10^6 \min|\lambda|`, e.g. a fine FE mesh in
        physical coordinates), else none.

    Returns
    -------
    ndarray of complex, shape (noutputs, ninputs, len(omega))
        Entries are ``inf``/``nan`` at a pole on the imaginary axis (``omega`` = pole).

    Raises
    ------
    AssumptionError
        If ``sys`` is discrete-time or has NaN/inf entries.
    ConfigError
        If ``omega`` contains NaN or is not 1-D, or ``method`` is unknown.

    Examples
    --------
    >>> import numpy as np, smartbeam as sb
    >>> sys = (np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.0]]))
    >>> g = sb.freqresp(sys, [0.0, 1.0, np.inf])
    >>> g.shape
    (1, 1, 3)
    >>> np.round(g[0, 0], 3).tolist()
    [(1+0j), (0.5-0.5j), 0j]

    References
    ----------
    A. J. Laub, IEEE TAC 26(2) (1981) 407-408 (Hessenberg/Schur evaluation, balance first).
    """
    s = as_arrays(sys)
    w = _omega(omega)
    if refine is not None and not (isinstance(refine, int | np.integer) and 0 <= refine <= 10):
        raise ConfigError("refine", refine, "must be None or an integer in 0..10")
    ev = _evaluator(s.A, s.B, s.C, s.D, method)
    return ev(w, ev.default_refine() if refine is None else refine)


#: factorizations kept for reuse (the mu sweeps evaluate one system at many single
#: frequencies); only systems of at most _CACHE_STATES states are kept
_CACHE: OrderedDict = OrderedDict()
_CACHE_SIZE, _CACHE_STATES = 8, 400
_CACHE_LOCK = threading.Lock()


def _evaluator(A, B, C, D, method: str) -> Evaluator:
    """The :class:`Evaluator` of (A, B, C, D), from a small cache keyed by the arrays'
    contents (the factorization is deterministic, so a cached one gives the same numbers
    to the last bit as a new one)."""
    if A.shape[0] > _CACHE_STATES:
        return Evaluator(A, B, C, D, method)
    key = (method, *((a.shape, a.dtype.str, a.tobytes()) for a in (A, B, C, D)))
    with _CACHE_LOCK:
        ev = _CACHE.get(key)
        if ev is not None:
            _CACHE.move_to_end(key)
            return ev
    ev = Evaluator(A, B, C, D, method)
    with _CACHE_LOCK:
        _CACHE[key] = ev
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return ev


@with_blas_threads
def sigma(sys, omega, method: str = "auto", refine: int | None = None) -> np.ndarray:
    r"""Singular values of :math:`G(j\omega)`, descending, shape (min(ny, nu), len(omega)).

    Same arguments as :func:`freqresp`; MATLAB's ``sigma``.

    Examples
    --------
    >>> import numpy as np
    >>> sys = (-np.eye(2), np.eye(2), np.diag([1.0, 3.0]), np.zeros((2, 2)))
    >>> np.round(sigma(sys, [0.0]), 6).ravel().tolist()
    [3.0, 1.0]
    """
    G = freqresp(sys, omega, method, refine)
    return np.linalg.svd(np.moveaxis(G, -1, 0), compute_uv=False).T
