r"""Mixed-mu lower bound: a structured perturbation of small norm that makes I - M Delta singular.

By Young & Doyle's characterization, :math:`\mu(M) = \max_{Q} \rho_R(QM)` over structured
``Q`` of norm at most one; each real eigenvalue :math:`\lambda` of :math:`MQ` gives the
destabilizing :math:`\Delta = Q/\lambda`. We search it as the nonlinear program

.. math:: \min_{t,\,p} t \quad \text{s.t.} \quad \lambda_1(M\Delta(p)) = 1,
          \quad \|\Delta_i(p)\| \le t,

where :math:`\lambda_1` is the eigenvalue of :math:`M\Delta` nearest 1 (two real equations;
its gradient comes from the left and right eigenvectors), real blocks are :math:`\delta_i I`,
complex scalars :math:`\delta_i I`, and full blocks rank one, :math:`u v^*` with
:math:`\|v\| = 1`. SLSQP is started from several structured directions (all sign patterns of
the real blocks when there are few, the principal singular pair of each full block's diagonal
part of ``M``, a warm start). This works for purely real structures, where the power
iteration does not converge. Each result is polished by Newton steps on
:math:`\operatorname{Im}\lambda_1 = 0`, rescaled by the (real) :math:`1/\lambda_1`, and
verified: :math:`\sigma_{\min}(I - M\Delta) \le 10^{-8}(1 + \bar\sigma(M)\bar\sigma(\Delta))`.

:func:`lower_bound` first runs the (much cheaper) power iteration of :mod:`._mu_power` when the
structure has a complex block; SLSQP then polishes its result, and runs from all its starts
only for cold starts, purely real structures, or when the power iteration found nothing.
"""

from __future__ import annotations

import itertools
import time

import numpy as np
import scipy.linalg as sla

from ..systems.blocks import ComplexFull, RealRepeated, Structure
from ._mu_power import inverse_iteration, power_search, verify_perturbation
from ._svd import svd

__all__ = ["lower_bound", "verify_perturbation"]

_POLISH_MAX = 40   # warm starts: SLSQP polish of the power result only up to this size


class _Param:
    """Map between the parameter vector p and the structured Delta(p)."""

    def __init__(self, s: Structure):
        self.s = s
        self.idx = []
        p = 0
        for b in s.blocks:
            if isinstance(b, RealRepeated):
                n = 1
            elif isinstance(b, ComplexFull):
                n = 2 * (b.rows + b.cols)
            else:
                n = 2
            self.idx.append(slice(p, p + n))
            p += n
        self.size = p

    def delta(self, p: np.ndarray) -> np.ndarray:
        parts = []
        for b, sl in zip(self.s.blocks, self.idx, strict=True):
            q = p[sl]
            if isinstance(b, RealRepeated):
                parts.append(q[0])
            elif isinstance(b, ComplexFull):
                r, c = b.rows, b.cols
                u = q[:r] + 1j * q[r:2 * r]
                v = q[2 * r:2 * r + c] + 1j * q[2 * r + c:]
                parts.append(np.outer(u, v.conj()))
            else:
                parts.append(q[0] + 1j * q[1])
        return self.s.delta(parts)

    def from_delta(self, delta: np.ndarray) -> np.ndarray:
        """Parameters of a structured delta (real parts taken for real blocks)."""
        p = np.zeros(self.size)
        for b, sl, rs, cs in zip(self.s.blocks, self.idx, self.s.row_slices,
                                 self.s.col_slices, strict=True):
            blk = delta[rs, cs]
            if isinstance(b, RealRepeated):
                p[sl] = blk[0, 0].real
            elif isinstance(b, ComplexFull):
                U, sv, Vh = svd(blk)
                u, v = U[:, 0] * sv[0], Vh[0].conj()
                p[sl] = np.concatenate([u.real, u.imag, v.real, v.imag])
            else:
                p[sl] = [blk[0, 0].real, blk[0, 0].imag]
        return p

    def dlam(self, w: np.ndarray, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Complex gradient d(lambda)/dp for d(lambda) = w^* dDelta x."""
        g = np.zeros(self.size, dtype=complex)
        for b, sl, rs, cs in zip(self.s.blocks, self.idx, self.s.row_slices,
                                 self.s.col_slices, strict=True):
            wi, xi, q = w[rs], x[cs], p[sl]
            if isinstance(b, RealRepeated):
                g[sl] = np.vdot(wi, xi)
            elif isinstance(b, ComplexFull):
                r, c = b.rows, b.cols
                u = q[:r] + 1j * q[r:2 * r]
                v = q[2 * r:2 * r + c] + 1j * q[2 * r + c:]
                alpha, beta = np.vdot(v, xi), np.vdot(wi, u)
                g[sl] = np.concatenate([wi.conj() * alpha, 1j * wi.conj() * alpha,
                                        beta * xi, -1j * beta * xi])
            else:
                s_ = np.vdot(wi, xi)
                g[sl] = [s_, 1j * s_]
        return g


def _eig_near_one(M, delta, start=None):
    """Eigenvalue of M delta nearest 1 with w = (y^* M / y^* x)^* and x (d lam = w^* dD x),
    and (x, y) for the next call. From ``start`` = (x, y) of a nearby Delta (the previous
    evaluation of a local search) by two-sided inverse iteration about 1 (one LU instead of a
    full eigendecomposition with both eigenvector sets); the full decomposition if that does
    not settle within 12 steps."""
    A = M @ delta
    ev = None if start is None else inverse_iteration(A, *start, iters=12, strict=True)
    if ev is not None:
        lam, x, y = ev
    else:
        lams, Y, X = sla.eig(A, left=True, right=True)
        i = int(np.argmin(np.abs(lams - 1.0)))
        lam, x, y = lams[i], X[:, i], Y[:, i]
    w = (M.conj().T @ y) / np.conj(np.vdot(y, x))
    return lam, w, x, (x, y)


class Problem:
    def __init__(self, M, s: Structure):
        self.M, self.s, self.par = M, s, _Param(s)
        self._key, self._val, self._vecs = None, None, None
        # real M and real structure: real eigenvalues persist on open sets, the Im(lambda) = 0
        # constraint is degenerate there and is dropped (realness is checked on the result)
        self.real = not s.has_complex and not np.any(M.imag)

    def _eval(self, z):
        key = z.tobytes()
        if key != self._key:
            p = z[1:]
            lam, w, x, self._vecs = _eig_near_one(self.M, self.par.delta(p), self._vecs)
            self._key, self._val = key, (lam, self.par.dlam(w, x, p))
        return self._val

    def eq(self, z):
        lam, _ = self._eval(z)
        out = [lam.real - 1.0] if self.real else [lam.real - 1.0, lam.imag]
        out += [np.sum(z[1:][sl][2 * b.rows:] ** 2) - 1.0
                for b, sl in zip(self.s.blocks, self.par.idx, strict=True)
                if isinstance(b, ComplexFull)]
        return np.array(out)

    def eq_jac(self, z):
        _, g = self._eval(z)
        rows = [np.concatenate([[0.0], g.real])]
        if not self.real:
            rows.append(np.concatenate([[0.0], g.imag]))
        for b, sl in zip(self.s.blocks, self.par.idx, strict=True):
            if isinstance(b, ComplexFull):
                r = np.zeros(len(z))
                r[1 + sl.start + 2 * b.rows:1 + sl.stop] = 2 * z[1 + sl.start + 2 * b.rows:
                                                                 1 + sl.stop]
                rows.append(r)
        return np.array(rows)

    def ineq(self, z):
        t, p, out = z[0], z[1:], []
        for b, sl in zip(self.s.blocks, self.par.idx, strict=True):
            q = p[sl]
            if isinstance(b, RealRepeated):
                out += [t - q[0], t + q[0]]
            elif isinstance(b, ComplexFull):
                out.append(t * t - np.sum(q[:2 * b.rows] ** 2))
            else:
                out.append(t * t - q[0] ** 2 - q[1] ** 2)
        return np.array(out)

    def ineq_jac(self, z):
        t, p, rows = z[0], z[1:], []
        for b, sl in zip(self.s.blocks, self.par.idx, strict=True):
            q = p[sl]
            if isinstance(b, RealRepeated):
                for sgn in (-1.0, 1.0):
                    r = np.zeros(len(z))
                    r[0], r[1 + sl.start] = 1.0, sgn
                    rows.append(r)
            else:
                n = 2 * b.rows if isinstance(b, ComplexFull) else 2
                r = np.zeros(len(z))
                r[0] = 2 * t
                r[1 + sl.start:1 + sl.start + n] = -2 * q[:n]
                rows.append(r)
        return np.array(rows)


def _polish(prob: Problem, p: np.ndarray, iters: int = 8):
    """Newton steps on Im(lambda) = 0, then rescale Delta by the real 1/lambda."""
    for _ in range(iters):
        lam, w, x, _ = _eig_near_one(prob.M, prob.par.delta(p))
        if abs(lam.imag) <= 1e-15 * max(abs(lam), 1e-300):
            break
        g = prob.par.dlam(w, x, p).imag
        gg = float(g @ g)
        if gg == 0:
            break
        p = p - lam.imag * g / gg
    lam, _, _, _ = _eig_near_one(prob.M, prob.par.delta(p))
    if lam.real == 0:
        return None
    return prob.par.delta(p) / lam.real


def _starts(M, s: Structure, n_random: int, rng):
    """Structured directions Q with |Q| <= 1 used to seed the search."""
    nreal = sum(isinstance(b, RealRepeated) for b in s.blocks)
    full = []
    for b, rs, cs in zip(s.blocks, s.row_slices, s.col_slices, strict=True):
        if isinstance(b, ComplexFull):
            U, _, Vh = svd(M[cs, rs])
            full.append(np.outer(Vh[0].conj(), U[:, 0].conj()))
    if nreal <= 4:
        signs = [(1.0, *c) for c in itertools.product((1.0, -1.0), repeat=max(nreal - 1, 0))]
    else:
        signs = [tuple(rng.choice([-1.0, 1.0], nreal)) for _ in range(8)]
    out = []
    for sg in signs:
        it_s, it_f, parts = iter(sg), iter(full), []
        for b in s.blocks:
            if isinstance(b, RealRepeated):
                parts.append(float(next(it_s)))
            elif isinstance(b, ComplexFull):
                parts.append(next(it_f))
            else:
                parts.append(1.0)
        out.append(s.delta(parts))
    for _ in range(n_random):
        parts = []
        for b in s.blocks:
            if isinstance(b, RealRepeated):
                parts.append(rng.uniform(-1, 1))
            elif isinstance(b, ComplexFull):
                u = rng.standard_normal(b.rows) + 1j * rng.standard_normal(b.rows)
                v = rng.standard_normal(b.cols) + 1j * rng.standard_normal(b.cols)
                parts.append(np.outer(u, v.conj()) / np.linalg.norm(u) / np.linalg.norm(v))
            else:
                parts.append(np.exp(2j * np.pi * rng.uniform()))
        out.append(s.delta(parts))
    return out


def _seed_points(M, Q, n_eigs: int = 2):
    """Starting Deltas Q / lambda for the largest eigenvalues of M Q."""
    lam = np.linalg.eigvals(M @ Q)
    order = np.argsort(-np.abs(lam))[:n_eigs]
    return [Q / lam[i] for i in order if abs(lam[i]) > 1e-12 * max(1.0, np.abs(lam).max())]


def local_search(prob: Problem, delta0: np.ndarray, maxiter: int):
    # imported here: scipy.optimize costs ~0.2 s of imports, which a process that only
    # unpickles mu results (the study's parent) need not pay; the pool's workers preload it
    from scipy.optimize import minimize

    p0 = prob.par.from_delta(delta0)
    t0 = max(prob.s.delta_norm(prob.par.delta(p0)), 1e-12)
    z0 = np.concatenate([[t0], p0])
    cons = [{"type": "eq", "fun": prob.eq, "jac": prob.eq_jac},
            {"type": "ineq", "fun": prob.ineq, "jac": prob.ineq_jac}]
    try:
        res = minimize(lambda z: z[0], z0, jac=lambda z: np.eye(1, len(z))[0],
                       constraints=cons, method="SLSQP",
                       options={"maxiter": maxiter, "ftol": 1e-12})
        z = res.x
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(z)):
        return None
    return _polish(prob, z[1:])


def lower_bound(M: np.ndarray, s: Structure, *, warm: np.ndarray | None = None,
                n_random: int = 4, maxiter: int = 100, max_time: float = 30.0,
                seed: int = 0, target: float | None = None, patience: int = 6,
                max_starts: int | None = None, power: bool = True, polish: bool = True,
                power_only: bool = False, start: tuple | None = None):
    """Best verified destabilizing perturbation found, as ``(lower, delta)``; ``(0, None)``
    if none is found.

    With ``power`` (and a complex block in the structure) the power iteration
    (:func:`~smartbeam.robust._mu_power.power_search`, warm-started from ``warm``) runs first;
    if it finds a verified perturbation, one SLSQP run from it (``polish``; with a warm start
    only for matrices of at most 40 rows) refines it and, with
    a warm start (frequency sweeps), the multi-start search is skipped. Otherwise (cold starts,
    purely real structures, or no convergence) SLSQP runs from several starts (keeping the
    power iteration's result) and stops early once ``lower >= target`` (e.g. the upper bound),
    or after ``patience`` further starts that did not improve the best one (2 when a warm start
    succeeded), or after ``max_starts`` starts.

    The search can run in two stages: ``power_only`` returns the power iteration's result
    (``(0, None)`` without a complex block); ``start`` (that result) continues from it
    without repeating it, e.g. once an upper bound is known as ``target``."""
    deadline = time.monotonic() + max_time
    p_best, p_delta = (0.0, None) if start is None else start
    if start is None and power and s.has_complex:
        p_best, p_delta = _power(M, s, warm, seed, polish, min(1.0, 0.25 * max_time))
    if power_only:
        return p_best, p_delta
    prob = Problem(M, s)
    if power and s.has_complex:
        if p_delta is not None:
            if target is not None and p_best >= target * (1 - 1e-6):
                return p_best, p_delta
            # measured on the paper's RP chains: the polish gains up to ~1 % at 28 x 28 and
            # nothing at 76 x 76, where it costs 0.1-2 s per frequency
            if polish and (warm is None or M.shape[0] <= _POLISH_MAX):
                p_best, p_delta = _better(prob, p_best, p_delta,
                                          local_search(prob, p_delta, maxiter))
            if warm is not None:
                return p_best, p_delta
    best, best_delta = _multistart(prob, warm, n_random, maxiter, deadline, seed, target,
                                   patience, max_starts)
    return (best, best_delta) if best >= p_best else (p_best, p_delta)


def _power(M, s: Structure, warm, seed: int, polish: bool, max_time: float):
    """(lower, delta) of the power iteration: from ``warm``, the principal singular pair
    and a random start; four starts without ``warm``. Without ``polish`` (the steps of a
    golden-section search along frequency, which polish their final point with every
    start) no random start, unless the others find no verified point."""
    if warm is not None and not polish:
        best, delta, _ = power_search(M, s, warm=warm, seed=seed, n_starts=1,
                                      max_time=max_time)
        if delta is not None:
            return best, delta
    best, delta, _ = power_search(M, s, warm=warm, seed=seed,
                                  n_starts=2 if warm is not None else 4, max_time=max_time)
    return best, delta


def _multistart(prob: Problem, warm, n_random, maxiter, deadline, seed, target, patience,
                max_starts):
    M, s = prob.M, prob.s
    best, best_delta = 0.0, None
    rng = np.random.default_rng(seed)
    seeds = [warm] if warm is not None else []
    for Q in _starts(M, s, n_random, rng):
        seeds += _seed_points(M, Q)
    if max_starts is not None:
        seeds = seeds[:max(int(max_starts), 1)]
    stale = 0
    for i, d0 in enumerate(seeds):
        if time.monotonic() > deadline or stale >= patience:
            break
        if i == 1 and warm is not None and best_delta is not None:
            patience = min(patience, 2)
        stale += best_delta is not None
        b0 = best
        best, best_delta = _better(prob, best, best_delta, local_search(prob, d0, maxiter))
        if best > b0:
            stale = 0
            if target is not None and best >= target * (1 - 1e-6):
                break
    return best, best_delta


def _better(prob: Problem, best: float, best_delta, delta):
    """(lower, delta) of the better of the current best and a verified new ``delta``."""
    if delta is None or not np.all(np.isfinite(delta)):
        return best, best_delta
    nrm = prob.s.delta_norm(delta)
    if nrm > 0 and 1.0 / nrm > best * (1 + 1e-6) and verify_perturbation(prob.M, delta):
        return 1.0 / nrm, delta
    return best, best_delta
