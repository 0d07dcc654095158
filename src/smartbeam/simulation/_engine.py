"""The sampled-data time-stepping loop with actuator saturation (internal).

Each sample k is one row of a chunk buffer, laid out as
``[s_k (N) | y_k (ny) | u_k (nu) | v_k (nu)]`` with ``s = [plant (omega_1 eta_1, eta_1',
omega_2 eta_2, ...); controller xi]``, y the measurement, u the commanded and
v = clip(u, -limit, limit) the applied voltages. The loop is

    x_{k+1}  = Phi x_k + Gamma_u v_k + l_k              (plant, exact ZOH, 2x2 blocks)
    xi_{k+1} = Phi_K xi_k + Gamma_K y_k                 (controller, ZOH)
    y_{k+1}  = C_y x_{k+1} + n_{k+1},   u_{k+1} = C_K xi_{k+1} + D_K y_{k+1}

Substituting the first two lines into the last gives y_{k+1} and u_{k+1} as linear functions
of row k too, so one sparse product ``M @ row_k`` (plus the precomputed load/noise terms)
yields ``[s; y; u]`` of row k + 1, and a step is two calls to compiled code: that product
and the clip. M has O(n) plant entries (2x2 blocks and the nu actuator columns), the
controller's (O(n_K) in modal form) and (ny + nu) dense rows. The loads' modal forces, their
state increments l_k and the outputs (node displacements, energies) are computed per chunk of
samples with matrix products.

While no command reaches the limit the loop is linear, s_{k+1} = A_cl s_k + f_k with the
closed-loop matrix A_cl (:func:`closed_loop_matrix`) and f_k the load and noise terms. A
chunk is then first computed in the modal coordinates of A_cl, one first-order recursion
w_{k+1} = lambda w_k + g_k per eigenvalue, all eigenvalues at once in blocks of samples
(:func:`first_order_scan`: batched Toeplitz products, no Python loop over samples), about
ten times faster than stepping; if any command of the chunk exceeds the limit, the chunk is
stepped instead (from its first sample, which is exact either way). The modal path is used
only for a stable, diagonalizable A_cl with a well-conditioned eigenvector matrix
(:data:`MAX_COND`), where it agrees with stepping to round-off times that condition number.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps

from ..errors import ConvergenceError

__all__ = ["Discrete", "build", "run", "closed_loop_matrix", "first_order_scan"]

CHUNK = 1024
BLOWUP = 1e100
#: eigenvector-matrix condition number above which chunks are always stepped
MAX_COND = 1e6
#: set False to step every chunk (tests compare the two paths)
MODAL = True
#: loops with more states are always stepped: the modal path costs O(N^2) per sample in
#: dense products (and an O(N^3) eigendecomposition), stepping O(nnz) in one compiled
#: sparse product (the controller in real modal form); measured on the paper beam with its
#: full-order H2 controller, 10 s at 1 kHz: 32 states modal 0.035 s / stepped 0.066 s,
#: 64 states 0.068 / 0.048 s, 224 states 0.48 / 0.14 s, 800 states 3.06 / 0.62 s
MODAL_MAX_STATES = 48

try:                                   # the C kernel behind ``csr_array @ vector``
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:                    # pragma: no cover - fallback for other SciPy layouts
    _csr_matvec = None


@dataclass(frozen=True, eq=False)
class Discrete:
    """Everything the loop needs for one (structure, controller, dt)."""

    M: object                # sparse (N + ny + nu, N + ny + 2 nu): row k -> [s; y; u] of k+1
    Cy: np.ndarray           # (ny, N) measurement (zero on controller states)
    Cu: np.ndarray           # (nu, N) command without the D_K noise term: [D_K C_y, C_K]
    Dk: np.ndarray           # (nu, ny)
    Bm: np.ndarray           # modal actuator forces (n, nu)
    n: int                   # modes
    nK: int
    ny: int
    nu: int

    @property
    def N(self) -> int:
        return self.Cy.shape[1]


def _blocks(Phi, n):
    i = np.arange(n)
    rows = np.concatenate([np.repeat(2 * i, 2), np.repeat(2 * i + 1, 2)])
    cols = np.concatenate([np.tile([0, 1], n) + np.repeat(2 * i, 2)] * 2)
    vals = np.concatenate([Phi[:, 0, :].ravel(), Phi[:, 1, :].ravel()])
    return rows, cols, vals


def build(Phi, gam, Bm, Cy, ctrl) -> Discrete:
    """Assemble the one-step matrix M from the modal ZOH blocks and a controller ZOH."""
    n, nu = Bm.shape
    ny = Cy.shape[0]
    nK = 0 if ctrl is None else ctrl.n
    Np, N = 2 * n, 2 * n + nK
    r, c, v = _blocks(Phi, n)
    Gu = (gam[:, :, None] * Bm[:, None, :]).reshape(Np, nu)
    A = sps.csr_array((v, (r, c)), shape=(N, N))                     # s -> s (no y, no v)
    Bv = sps.csr_array(np.vstack([Gu, np.zeros((nK, nu))]))            # v -> s
    By = sps.csr_array((N, ny))                                        # y -> s
    Cyf = np.zeros((ny, N))
    Cyf[:, :Np] = Cy
    Dk = np.zeros((nu, ny)) if ctrl is None else np.asarray(ctrl.D, float)
    Ck = np.zeros((nu, N))
    if ctrl is not None:
        A = A + sps.csr_array((ctrl.vals, (Np + ctrl.rows, Np + ctrl.cols)), shape=(N, N))
        By = sps.csr_array(np.vstack([np.zeros((Np, ny)), ctrl.Gamma]))
        Ck[:, Np:] = ctrl.C
    # rows of y_{k+1} = C_y s_{k+1} and u_{k+1} = C_K xi_{k+1} + D_K y_{k+1} in terms of row k
    ys, yy, yv = Cyf @ A, Cyf @ By, Cyf @ Bv
    us, uy, uv = Ck @ A + Dk @ ys, Ck @ By + Dk @ yy, Ck @ Bv + Dk @ yv
    M = sps.block_array([
        [A, By, sps.csr_array((N, nu)), Bv],
        [sps.csr_array(ys), sps.csr_array(yy), None, sps.csr_array(yv)],
        [sps.csr_array(us), sps.csr_array(uy), None, sps.csr_array(uv)],
    ], format="csr")
    M = sps.csr_array(M, shape=(N + ny + nu, N + ny + 2 * nu))
    M.sum_duplicates()
    M.eliminate_zeros()
    return Discrete(M=M, Cy=Cyf, Cu=Ck + Dk @ Cyf, Dk=Dk, Bm=Bm, n=n, nK=nK, ny=ny, nu=nu)


def closed_loop_matrix(d: Discrete) -> np.ndarray:
    """Dense one-step matrix of the linear (unsaturated) sampled-data loop."""
    N, ny, nu = d.N, d.ny, d.nu
    M = d.M[:N].toarray()
    return M[:, :N] + M[:, N:N + ny] @ d.Cy + M[:, N + ny + nu:] @ d.Cu


@dataclass(frozen=True, eq=False)
class _Modal:
    """A_cl = V diag(lam) V^{-1}, one eigenvalue of each complex-conjugate pair kept (its
    column of V doubled, so that s = Re(V w)), and the map of the noise e_k into f_k."""

    lam: np.ndarray          # (m,) the real eigenvalues and those with Im > 0
    V: np.ndarray            # (N, m)
    Vinv: np.ndarray         # (m, N): the matching rows of V^{-1}
    Bn: np.ndarray           # (N, ny): f_k = Bn e_k + l_k


def modal_form(d: Discrete) -> _Modal | None:
    """The modal form of the unsaturated loop, or None where it would not be accurate
    (unstable or marginal A_cl, ill-conditioned or defective eigenvectors)."""
    if not MODAL or d.N == 0 or d.N > MODAL_MAX_STATES:
        return None
    Acl = closed_loop_matrix(d)
    with np.errstate(all="ignore"):
        lam, V = np.linalg.eig(Acl)
        if not np.all(np.isfinite(lam)) or np.abs(lam).max() >= 1.0:
            return None
        if np.linalg.cond(V) > MAX_COND:
            return None
        Vinv = np.linalg.inv(V)
    # eig of a real matrix returns exact conjugate pairs: keep Im >= 0 (with real ones)
    keep = lam.imag >= 0
    if 2 * int(np.sum(lam.imag > 0)) + int(np.sum(lam.imag == 0)) != lam.size:
        return None
    scale = np.where(lam.imag[keep] > 0, 2.0, 1.0)
    N, ny, nu = d.N, d.ny, d.nu
    M = d.M[:N].toarray()
    Bn = M[:, N:N + ny] + M[:, N + ny + nu:] @ d.Dk
    return _Modal(lam[keep], np.ascontiguousarray(V[:, keep] * scale), Vinv[keep], Bn)


def first_order_scan(lam, g, w0, block: int = 32):
    """``W[:, k] = lam * W[:, k - 1] + g[:, k]`` with ``W[:, -1] = w0``, one row per eigenvalue.

    Blocks of ``block`` samples: inside a block, one product with the lower-triangular
    Toeplitz matrix of the powers ``lam^0 .. lam^(block-1)`` (all eigenvalues in one batched
    product); the carries between blocks, ``c_b = lam^block c_(b-1) + (last of block b-1)``,
    by a doubling scan (:func:`_doubling_scan`). For ``|lam| < 1`` no term grows: the error is
    a few ulps of the largest partial sum, as for the sequential recursion.

    Examples
    --------
    >>> import numpy as np
    >>> lam, g = np.array([0.5, 0.9j]), np.ones((2, 4), complex)
    >>> W = first_order_scan(lam, g, np.zeros(2))
    >>> np.allclose(W[0], [1, 1.5, 1.75, 1.875])
    True
    """
    lam = np.asarray(lam, dtype=complex)
    m, n = np.shape(g)
    if n == 0:
        return np.zeros((m, 0), dtype=complex)
    L = int(min(block, n))
    nb = -(-n // L)
    G = np.zeros((m, nb * L), dtype=complex)
    G[:, :n] = g
    G[:, 0] += lam * np.asarray(w0, dtype=complex)
    P = lam[:, None] ** np.arange(L + 1)[None, :]                 # lam^0 .. lam^L
    e = np.arange(L)[:, None] - np.arange(L)[None, :]
    T = np.where(e[None] >= 0, P[:, np.maximum(e, 0)], 0.0)       # T[i, a, b] = lam_i^(a-b)
    W = G.reshape(m, nb, L) @ T.transpose(0, 2, 1)
    ends = np.zeros((m, nb), dtype=complex)
    ends[:, 1:] = W[:, :-1, -1]
    W += _doubling_scan(P[:, L], ends)[:, :, None] * P[:, None, 1:]
    return W.reshape(m, nb * L)[:, :n]


def _doubling_scan(p, x):
    """``y[:, k] = p * y[:, k - 1] + x[:, k]`` (``y[:, -1] = 0``) in log2(n) vectorized
    passes: after the pass with shift ``s`` each ``y[:, k]`` sums the last ``2 s`` terms."""
    y, s, n = x.copy(), 1, x.shape[1]
    while s < n:
        y[:, s:] += p[:, None] * y[:, :n - s]
        p, s = p * p, 2 * s
    return y


def _linear_chunk(d, mf: _Modal, Z, rows, last, e, limit) -> bool:
    """Rows 1..nl of Z by the modal recursion, if no command of rows 0..rows-1 exceeds
    ``limit`` (then also V = U); False (Z untouched) otherwise. ``e``: the noise of rows
    1..nl (None: none)."""
    N, ny, nu = d.N, d.ny, d.nu
    iu, iv = N + ny, N + ny + nu
    nl = rows - 1 if last else rows
    if nl == 0:
        return False
    s0 = Z[0, :N]
    e0 = Z[0, N:iu] - d.Cy @ s0
    E = np.zeros((nl, ny))
    E[0] = e0
    if e is not None and nl > 1:
        E[1:] = e[:nl - 1]
    F = E @ mf.Bn.T + Z[1:nl + 1, :N]                 # f_0 .. f_{nl-1} (loads in Z's rows)
    Ft = np.ascontiguousarray(F.T)
    g = (mf.Vinv.real @ Ft) + 1j * (mf.Vinv.imag @ Ft)   # (m, nl): one row per mode
    w0 = mf.Vinv @ s0
    W = first_order_scan(mf.lam, g, w0)
    S = (mf.V.real @ W.real - mf.V.imag @ W.imag).T     # Re(V W), real products only
    En = np.zeros((nl, ny)) if e is None else e[:nl]  # noise of rows 1..nl
    Y = S @ d.Cy.T + En
    U = S @ d.Cu.T + En @ d.Dk.T
    Uc = np.vstack([Z[0, iu:iv], U[:rows - 1]])        # commands of rows 0..rows-1
    if not np.all(np.abs(Uc) <= limit):
        return False
    Z[1:nl + 1, :N] = S
    Z[1:nl + 1, N:iu] = Y
    Z[1:nl + 1, iu:iv] = U
    Z[:rows, iv:] = Uc
    return True


def _steps(d, Z, rows, last, lo, hi):
    """Rows 1..rows of Z from row 0 (rows 1.. hold the load/noise terms on entry); ``last``:
    the chunk's final row is the run's last sample (not stepped)."""
    N, ny, nu = d.N, d.ny, d.nu
    M = d.M
    iu, iv = N + ny, N + ny + nu
    U, V, Out = Z[:, iu:iv], Z[:, iv:], Z[:, :iv]
    n_step = rows - 1 if last else rows
    if _csr_matvec is None:
        for j in range(n_step):
            np.clip(U[j], lo, hi, out=V[j])
            Out[j + 1] += M @ Z[j]
    else:
        mv = _csr_matvec
        clip = np._core.umath.clip if hasattr(np, "_core") else np.clip
        Mp, Mi, Md, nr, nc = M.indptr, M.indices, M.data, M.shape[0], M.shape[1]
        for j in range(n_step):
            clip(U[j], lo, hi, out=V[j])
            mv(nr, nc, Mp, Mi, Md, Z[j], Out[j + 1])
    if last:
        np.clip(U[rows - 1], lo, hi, out=V[rows - 1])


def _quadratic(W, a, b, g):
    """Sum over modes of z^T W_i z with z = (a, b, g) per row (elementwise, W symmetric)."""
    t = W[:, 0, 0] * a
    t += (2.0 * W[:, 0, 1]) * b
    t += (2.0 * W[:, 0, 2]) * g
    q = np.einsum("ij,ij->i", t, a)
    t = W[:, 1, 1] * b
    t += (2.0 * W[:, 1, 2]) * g
    q += np.einsum("ij,ij->i", t, b)
    q += np.einsum("ij,ij,j->i", g, g, W[:, 2, 2])
    return q


def _first_bad(*arrays) -> int | None:
    """First row holding a non-finite or astronomically large value (NaN fails ``<``)."""
    ok = np.ones(arrays[0].shape[0], bool)
    for a in arrays:
        if a.shape[1]:
            ok &= np.abs(a).max(axis=1) < BLOWUP
    idx = np.flatnonzero(~ok)
    return int(idx[0]) if idx.size else None


def run(d: Discrete, s0, signals, Fm, noise, n_steps, limit, Wdiss, omega, gam, out_maps,
        m_design, time_limit):
    """Simulate; returns dict of histories (n_t rows) and the sample of divergence."""
    n, ny, nu, N = d.n, d.ny, d.nu, d.N
    Np = 2 * n
    n_t = n_steps + 1
    Wn, Rn = out_maps
    out = {"displacement": np.empty((n_t, Wn.shape[0])), "rotation": np.empty((n_t, Wn.shape[0])),
           "yu": np.empty((n_t, ny + nu)), "energy": np.empty(n_t),
           "unmodelled": np.empty(n_t), "diss_step": np.zeros(n_t)}
    Z = np.zeros((CHUNK + 1, N + ny + 2 * nu))
    Z[0, :Np] = s0
    Z[0, N:N + ny] = d.Cy @ Z[0, :N] + (noise[0] if noise is not None else 0.0)
    Z[0, N + ny:N + ny + nu] = d.Cu[:, Np:] @ Z[0, Np:N] + d.Dk @ Z[0, N:N + ny]
    Cyp = d.Cy[:, :Np]
    mf = modal_form(d)
    t0 = _time.perf_counter()
    bad_at = None
    for k0 in range(0, n_t, CHUNK):
        rows = min(CHUNK, n_t - k0)
        last = k0 + rows == n_t
        nl = rows - 1 if last else rows          # steps taken from this chunk
        G = np.zeros((nl, n))
        if nl > 0 and Fm.shape[1]:
            G[:] = signals[k0:k0 + nl] @ Fm.T
        # load and noise terms of rows 1..nl: plant increment l_k, and its effect on y and u
        inc = Z[1:nl + 1]
        inc[:] = 0.0
        inc[:, :Np] = (G[:, :, None] * gam[None]).reshape(nl, Np)
        dy = inc[:, :Np] @ Cyp.T
        if noise is not None:
            dy += noise[k0 + 1:k0 + 1 + nl]
        inc[:, N:N + ny] = dy
        inc[:, N + ny:N + ny + nu] = dy @ d.Dk.T
        with np.errstate(over="ignore", invalid="ignore"):
            e = None if noise is None else noise[k0 + 1:k0 + 1 + nl]
            if mf is None or not _linear_chunk(d, mf, Z, rows, last, e, limit):
                _steps(d, Z, rows, last, -limit, limit)
            X = Z[:rows, :Np]
            Y = Z[:rows, N:N + ny + nu]
            bad = _first_bad(X, Y, Z[:rows, Np:N] if d.nK else X)
            out["yu"][k0:k0 + rows] = Y
            eta = X[:, 0::2] / omega
            out["displacement"][k0:k0 + rows] = eta @ Wn.T
            out["rotation"][k0:k0 + rows] = eta @ Rn.T
            out["energy"][k0:k0 + rows] = 0.5 * np.einsum("ij,ij->i", X, X)
            Xu = X[:, 2 * m_design:]
            out["unmodelled"][k0:k0 + rows] = 0.5 * np.einsum("ij,ij->i", Xu, Xu)
            if nl > 0:
                gt = G + Z[:nl, N + ny + nu:] @ d.Bm.T
                out["diss_step"][k0 + 1:k0 + 1 + nl] = _quadratic(
                    Wdiss, X[:nl, 0::2], X[:nl, 1::2], gt)
        if bad is not None:
            bad_at = k0 + bad
            break
        Z[0] = Z[rows]                           # the next chunk starts from sample k0 + rows
        if time_limit is not None and _time.perf_counter() - t0 > time_limit:
            raise ConvergenceError(f"simulation exceeded time_limit = {time_limit} s after "
                                   f"{k0 + rows} of {n_t} samples; use a larger dt or a "
                                   "shorter t_end, or raise time_limit", iterations=k0 + rows,
                                   elapsed=_time.perf_counter() - t0)
    if bad_at is not None:
        for key in out:
            out[key][bad_at:] = np.nan
    return out, bad_at
