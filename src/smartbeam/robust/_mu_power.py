r"""Mixed-mu lower bound by the power iteration of Young & Doyle (1990) / Packard & Doyle (1993).

Convention of :mod:`smartbeam.robust.mu`: ``M`` is ``m x n``, a structured ``Q`` is ``n x m``.
By Young & Doyle, :math:`\mu(M) = \max_{Q} \rho_R(MQ)` over structured ``Q`` with real blocks
:math:`q_i I`, :math:`q_i \in [-1, 1]`, complex scalars :math:`|q_i| = 1` and full blocks
:math:`Q_i^* Q_i \preceq I`; a real eigenvalue :math:`\beta` of :math:`MQ` gives the
destabilizing :math:`\Delta = Q/\beta` with :math:`\bar\sigma(\Delta) = 1/|\beta|`.

With :math:`b = Qa` and :math:`w = Q^*z`, a right eigenvector ``a`` of ``MQ`` and the vector
``z`` with :math:`z^* QM = \beta z^*` satisfy :math:`Mb = \beta a`, :math:`M^*w = \beta z`.
At a local maximum (first-order conditions of max Re e^{-i theta} beta s.t. Im beta = 0, the
phase absorbed into ``z``) each block is aligned with ``(a_i, z_i)``:

* full: :math:`Q_i = z_i a_i^*/(|z_i||a_i|)`, i.e. :math:`b_i = (|a_i|/|z_i|) z_i`,
  :math:`w_i = (|z_i|/|a_i|) a_i`;
* complex scalar: :math:`q_i = a_i^* z_i / |a_i^* z_i|`;
* real scalar: :math:`q_i = \operatorname{sign}\operatorname{Re}(z_i^* a_i)`, or
  :math:`|q_i| < 1` and :math:`\operatorname{Re}(z_i^* a_i) = 0`.

The iteration alternates :math:`a \leftarrow Mb/|Mb|`, :math:`z \leftarrow M^*w/|M^*w|`
(positive normalizations only, so that a fixed point has a real positive eigenvalue: a complex
eigenvalue :math:`|\beta|e^{i\varphi}` turns :math:`z^*a` by :math:`e^{2i\varphi}` per step),
refreshing the blocks from the current ``(a, z)`` in between; real scalars take the projected
step :math:`q_i \leftarrow \Pi_{[-1,1]}(q_i + \operatorname{Re}(z_i^*a_i)/(|z_i||a_i|))`. For
complex structures this is Packard & Doyle's iteration. Each final ``Q`` gives
:math:`\Delta = Q/\beta` with the Rayleigh quotient :math:`\beta`; Newton steps on a common
phase :math:`\psi` of the complex blocks (norm preserving; on the real scalars when there is
no complex block) make the eigenvalue of :math:`M\Delta` nearest 1 real, and a real rescaling
makes it 1. Only perturbations passing :func:`verify_perturbation` are returned.
"""

from __future__ import annotations

import time

import numpy as np

from ..systems.blocks import ComplexFull, RealRepeated, Structure
from ._lapack import lu_factor, lu_solve, vnorm
from ._svd import norm2, svd

__all__ = ["power_lower", "power_search", "verify_perturbation"]

_TINY = 1e-300


def verify_perturbation(M: np.ndarray, delta: np.ndarray, tol: float = 1e-8) -> bool:
    """True if ``I - M delta`` is singular to ``tol * (1 + |M| |delta|)``."""
    smin = svd(np.eye(M.shape[0]) - M @ delta, compute_uv=False)[-1]
    return bool(smin <= tol * (1.0 + norm2(M) * norm2(delta)))


class _Blocks:
    """Index bookkeeping: kinds ('r', 'c', 'f') with row slices (of Q) and column slices."""

    def __init__(self, s: Structure):
        self.s = s
        self.kinds = ["r" if isinstance(b, RealRepeated) else "f" if isinstance(b, ComplexFull)
                      else "c" for b in s.blocks]
        self.rs, self.cs = s.row_slices, s.col_slices
        self.real = [i for i, k in enumerate(self.kinds) if k == "r"]
        self.has_complex = len(self.real) < len(self.kinds)

    def align(self, parts, a, z, step: bool):
        """Refresh the complex blocks from (a, z); real ones by the projected step if ``step``."""
        out = list(parts)
        for i, k in enumerate(self.kinds):
            ai, zi = a[self.cs[i]], z[self.rs[i]]
            if k == "f":
                na, nz = vnorm(ai), vnorm(zi)
                if na > _TINY and nz > _TINY:
                    out[i] = (zi / nz, ai / na)
            elif k == "c":
                g = np.vdot(ai, zi)
                if abs(g) > _TINY:
                    out[i] = g / abs(g)
            elif step:
                den = vnorm(ai) * vnorm(zi)
                if den > _TINY:
                    # min/max: np.clip's value on a scalar (NaN included) at a seventh
                    # of its cost (tens of thousands of calls per sweep)
                    out[i] = float(min(max(out[i] + np.vdot(zi, ai).real / den, -1.0), 1.0))
        return out

    def apply(self, parts, x, adjoint: bool = False):
        """b = Q x, or w = Q^* x with ``adjoint`` (full blocks are rank one u v^*)."""
        out_rows, in_rows = (self.cs, self.rs) if adjoint else (self.rs, self.cs)
        out = np.empty(self.s.delta_shape[1 if adjoint else 0], dtype=complex)
        for i, k in enumerate(self.kinds):
            xi = x[in_rows[i]]
            if k == "f":
                u, v = parts[i][::-1] if adjoint else parts[i]
                out[out_rows[i]] = u * np.vdot(v, xi)
            else:
                out[out_rows[i]] = (np.conj(parts[i]) if adjoint else parts[i]) * xi
        return out

    def matrices(self, parts):
        """(Q_real, Q_complex): the real-block and the complex-block parts of Q."""
        qr, qc = [], []
        for i, k in enumerate(self.kinds):
            if k == "f":
                u, v = parts[i]
                val = np.outer(u, v.conj())
            else:
                val = parts[i]
            zero = np.zeros(self.s.blocks[i].shape) if k == "f" else 0.0
            qr.append(val if k == "r" else zero)
            qc.append(zero if k == "r" else val)
        return self.s.delta(qr), self.s.delta(qc)

    def from_delta(self, delta):
        """Blocks of a previous perturbation, scaled to norm one (warm start)."""
        nrm = self.s.delta_norm(delta)
        parts = []
        for i, k in enumerate(self.kinds):
            blk = delta[self.rs[i], self.cs[i]] / max(nrm, _TINY)
            if k == "f":
                U, _, Vh = svd(blk)
                parts.append((U[:, 0], Vh[0].conj()))
            elif k == "c":
                g = blk[0, 0]
                parts.append(g / abs(g) if abs(g) > _TINY else 1.0)
            else:
                parts.append(float(np.clip(blk[0, 0].real, -1.0, 1.0)))
        return parts


def inverse_iteration(A, x, y, iters: int = 8, strict: bool = False):
    """Eigenvalue of A nearest 1 by two-sided inverse iteration from (x, y), stopped when the
    Rayleigh quotient y^* A x / y^* x settles to 1e-15 (at least 2 steps); (lam, x, y).
    ``strict``: None unless it settled within ``iters`` steps."""
    n = A.shape[0]
    try:
        lu = lu_factor(A - np.eye(n))
    except (ValueError, np.linalg.LinAlgError):
        return None
    x, y = np.asarray(x), np.asarray(y)
    lam = None
    for j in range(iters):
        x = lu_solve(lu, x)
        y = lu_solve(lu, y, trans=2)
        nx, ny = vnorm(x), vnorm(y)
        if not (np.isfinite(nx) and np.isfinite(ny)) or nx == 0 or ny == 0:
            return None
        x, y = x / nx, y / ny
        yx = np.vdot(y, x)
        if abs(yx) < 1e-14:
            return None
        new = np.vdot(y, A @ x) / yx
        if j >= 1 and abs(new - lam) <= 1e-15 * abs(new):
            return new, x, y
        lam = new
    return None if strict else (lam, x, y)


def _refine(M, B: _Blocks, Qr, Qc, lam, a, w, iters: int = 12):
    """Delta = Q / lam made exactly singular: Newton on Im(lambda) then a real rescaling."""
    sgn = 1.0 if lam.real >= 0 else -1.0
    rot = (sgn * lam) / abs(lam)                  # phase the complex blocks must absorb
    Dr, Dc = sgn * Qr / abs(lam), sgn * Qc / (abs(lam) * rot)
    x, y = a.astype(complex), w.astype(complex)
    real_par = [] if B.has_complex else B.real
    for _ in range(iters):
        delta = Dr + Dc
        ev = inverse_iteration(M @ delta, x, y)
        if ev is None:
            return delta
        lam1, x, y = ev
        if abs(lam1.imag) <= 1e-15 * abs(lam1) or lam1.real == 0:
            return delta / lam1.real if lam1.real != 0 else None
        yx = np.vdot(y, x)
        if B.has_complex:                        # d lam / d psi for Dc -> exp(i psi) Dc
            g = np.array([(1j * np.vdot(y, M @ (Dc @ x)) / yx).imag])
        else:                                    # d lam / d q_i for the real scalars
            g = np.array([(np.vdot(y[None, :] @ M[:, B.rs[i]], x[B.cs[i]]) / yx).imag
                          for i in real_par])
        gg = float(g @ g)
        if gg == 0 or not np.isfinite(gg):
            return None
        step = -lam1.imag * g / gg
        if B.has_complex:
            Dc = Dc * np.exp(1j * step[0])
        else:
            for i, d in zip(real_par, step, strict=True):
                Dr[B.rs[i], B.cs[i]] += d * np.eye(B.s.blocks[i].n)
    ev = inverse_iteration(M @ (Dr + Dc), x, y)
    if ev is None or abs(ev[0].imag) > 1e-10 * abs(ev[0]) or ev[0].real == 0:
        return None
    return (Dr + Dc) / ev[0].real


def _iterate(M, B: _Blocks, parts, a, z, n_iter: int, deadline: float, tol: float,
             rtol: float):
    """At most ``n_iter`` power iterations from (parts, a, z); stops when the vectors move by
    less than ``tol`` or both normalizations |Mb|, |M^*w| change by less than ``rtol``
    (relative) over two iterations. Returns (parts, a, z, iterations, converged)."""
    Mh = M.conj().T
    k, done, prev, calm = 0, False, (0.0, 0.0), 0
    for k in range(1, n_iter + 1):  # noqa: B007 (k is returned)
        parts = B.align(parts, a, z, step=True)
        an = M @ B.apply(parts, a)
        na = vnorm(an)
        if na <= _TINY:
            break
        an /= na
        parts = B.align(parts, an, z, step=False)
        zn = Mh @ B.apply(parts, z, adjoint=True)
        nz = vnorm(zn)
        if nz <= _TINY:
            break
        zn /= nz
        calm = calm + 1 if (abs(na - prev[0]) <= rtol * na
                            and abs(nz - prev[1]) <= rtol * nz) else 0
        done = calm >= 2 or vnorm(an - a) + vnorm(zn - z) < tol
        a, z, prev = an, zn, (na, nz)
        if done or time.monotonic() > deadline:
            break
    return B.align(parts, a, z, step=False), a, z, k, done


def _run(M, B: _Blocks, parts, a, z, max_iter: int, deadline: float, tol: float,
         first: int = 16, rtol: float = 1e-7):
    """Power iteration with candidates at convergence and at iterations first, 2 first,
    4 first, ...; stops when converged, or when two consecutive candidates agree to ``rtol``.
    Returns (lower, delta, iterations)."""
    best, best_delta, total, prev, chunk = 0.0, None, 0, -1.0, first
    while total < max_iter and time.monotonic() <= deadline:
        parts, a, z, k, done = _iterate(M, B, parts, a, z, min(chunk, max_iter - total),
                                        deadline, tol, rtol)
        total += k
        chunk = total
        delta = _candidate(M, B, parts, a, z)
        val = 0.0 if delta is None else 1.0 / B.s.delta_norm(delta)
        if val > best:
            best, best_delta = val, delta
        if done or k == 0 or (val > 0 and abs(val - prev) <= rtol * val):
            break
        prev = val
    return best, best_delta, total


def _candidate(M, B: _Blocks, parts, a, z):
    """Verified Delta from the final iterate, or None."""
    Qr, Qc = B.matrices(parts)
    Q = Qr + Qc
    b, w = Q @ a, Q.conj().T @ z
    zb = np.vdot(z, b)
    if abs(zb) <= 1e-12:
        return None
    lam = np.vdot(z, Q @ (M @ b)) / zb            # Rayleigh quotient of MQ
    if abs(lam) <= 1e-12:
        return None
    delta = _refine(M, B, Qr, Qc, lam, a, w)
    if delta is None or not np.all(np.isfinite(delta)) or not verify_perturbation(M, delta):
        return None
    return delta


def _starts(M, B: _Blocks, n_starts: int, rng):
    """Starting (parts, a, z): principal singular pair, then random vectors."""
    U, _, Vh = svd(M)
    vecs = [(U[:, 0], Vh[0].conj())]
    m, n = M.shape
    for _ in range(max(n_starts - 1, 0)):
        vecs.append((rng.standard_normal(m) + 1j * rng.standard_normal(m),
                     rng.standard_normal(n) + 1j * rng.standard_normal(n)))
    out = []
    for a, z in vecs:
        a, z = a / np.linalg.norm(a), z / np.linalg.norm(z)
        parts = [0.0 if k == "r" else None for k in B.kinds]
        parts = [p if p is not None else _default(B, i) for i, p in enumerate(parts)]
        out.append((B.align(parts, a, z, step=True), a, z))
    return out


def _default(B: _Blocks, i: int):
    if B.kinds[i] == "f":
        r, c = B.s.blocks[i].shape
        return (np.ones(r) / np.sqrt(r), np.ones(c) / np.sqrt(c))
    return 1.0


def _warm_start(M, B: _Blocks, delta):
    """(parts, a, z) from a previous perturbation: its blocks and the near-null vectors of
    I - M delta refined by inverse iteration."""
    delta = np.asarray(delta, dtype=complex)
    parts = B.from_delta(delta)
    A = M @ delta
    U, _, Vh = svd(np.eye(A.shape[0]) - A)
    ev = inverse_iteration(A, Vh[-1].conj(), U[:, -1], 2)
    if ev is None:
        return None
    _, a, y = ev
    z = M.conj().T @ y
    nz = np.linalg.norm(z)
    if nz <= _TINY:
        return None
    # the eigenvectors' relative phase is arbitrary; the fixed point has z^* Q_c a > 0
    g = np.vdot(z, B.matrices(parts)[1] @ a)
    if abs(g) > _TINY:
        z = z * (g / abs(g))
    return parts, a, z / nz


def power_lower(M: np.ndarray, s: Structure, *, warm: np.ndarray | None = None,
                max_iter: int = 200, max_time: float = 1.0, seed: int = 0,
                n_starts: int = 4, tol: float = 1e-9):
    """Lower bound of mu by the mixed power iteration, as ``(lower, delta)``.

    Runs the iteration from the warm start (a previous perturbation ``warm``, if given), the
    principal singular vectors of ``M`` and ``n_starts - 1`` random vectors (from ``seed``),
    each for at most ``max_iter`` iterations, all within ``max_time`` seconds. Returns the
    verified perturbation of smallest norm (``lower = 1/|delta|``), or ``(0.0, None)``.

    Examples
    --------
    >>> import numpy as np
    >>> from smartbeam.systems.blocks import as_structure, ComplexFull, RealRepeated
    >>> M = np.array([[1.0, 2.0], [0.5, -1.0]])
    >>> lo, d = power_lower(M, as_structure([RealRepeated(1), ComplexFull(1, 1)]))
    >>> round(lo, 6), bool(verify_perturbation(M, d))     # mussv: [1.414214, 1.414214]
    (1.414214, True)

    References
    ----------
    Young & Doyle, "Computation of mu with real and complex uncertainties", CDC 1990;
    Packard & Doyle, Automatica 29(1) (1993) 71-109.
    """
    best, best_delta, _ = power_search(M, s, warm=warm, max_iter=max_iter,
                                       max_time=max_time, seed=seed, n_starts=n_starts,
                                       tol=tol)
    return best, best_delta


def power_search(M, s: Structure, *, warm=None, max_iter: int = 200, max_time: float = 1.0,
                 seed: int = 0, n_starts: int = 4, tol: float = 1e-9, rtol: float = 1e-7):
    """:func:`power_lower` that also returns the iteration count of each start run."""
    deadline = time.monotonic() + max_time
    B = _Blocks(s)
    rng = np.random.default_rng(seed)
    starts = []
    if warm is not None and np.any(warm):
        ws = _warm_start(M, B, warm)
        if ws is not None:
            starts.append(ws)
    starts += _starts(M, B, n_starts, rng)
    best, best_delta, iters = 0.0, None, []
    for parts, a, z in starts:
        if time.monotonic() > deadline:
            break
        val, delta, k = _run(M, B, parts, a, z, max_iter, deadline, tol, rtol=rtol)
        iters.append(k)
        if delta is not None and val > best * (1 + 1e-9):
            best, best_delta = val, delta
    return best, best_delta, iters
