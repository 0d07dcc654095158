r"""Mixed-mu upper bound by D and G scalings (Fan, Tits & Doyle 1991), solved as a GEVP.

Works on the square (padded) form with ``M`` normalized to :math:`\bar\sigma(M) = 1`. The
bound :math:`\mu(M) \le \beta` holds if there are structured :math:`D \succ 0` and Hermitian
:math:`G` (real blocks only) with

.. math:: A(D, G) := M^* D M + j(G M - M^* G) \preceq \beta^2 D ,

so :math:`\beta^2 = \lambda_{\max}(A(D,G), D)`, a generalized eigenvalue that is
*quasiconvex* in the linear parameters :math:`x` of ``D`` and ``G`` (Boyd & El Ghaoui 1993):
every local minimum is global. Two parametrizations: ``full=False`` -- diagonal ``D`` and
``G`` (one number per scalar of a repeated block, ``d I`` on a full block; the bound of
slycot's AB13MD on the split structure), ``full=True`` -- full Hermitian ``k x k`` blocks
(never worse). With ``tr D = N`` fixed, the GEVP is solved by a Dinkelbach-type iteration:
at :math:`b = \lambda_{\max}(A(x_k), D(x_k))` the convex eigenvalue problem

.. math:: \min_{x, s} s \quad\text{s.t.}\quad s D(x_k) - A(x) + b D(x) \succeq 0,\ D(x) \succ 0

is solved by a barrier method (Newton steps with analytic Hessians of
:math:`-\log\det`, assembled from a few ``N x N`` products), then
:math:`b \leftarrow \lambda_{\max}(A(x), D(x))`. The value returned is always the true
:math:`\lambda_{\max}` at the returned ``x``; the certificate is re-checked in ``mu.py``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
import scipy.linalg as sla

from ._mu_barrier import Barrier, center
from ._mu_scalings import Param, Work, full_size, normalize, param_for
from ._square import Square

#: barrier: first gap S0 b, weight factor MU, centering decrement DEC; next level's gap
#: GAPF |s|; a level ends once its gap is below ACC |s|
S0, MU, DEC, GAPF, ACC = 0.1, 20.0, 0.5, 0.3, 10.0
#: full Hermitian scalings only up to this many parameters (their Newton system is dense in
#: them: 1,500 parameters = an 18 MB Hessian and ~0.1 s per step); larger structures (e.g.
#: the paper's three repeated blocks beyond ~7 elements) use the diagonal scalings
FULL_MAX_PARAMS = 1500
__all__ = ["UpperState", "upper_bound", "initial_state", "scalings_matrices"]


@dataclass(frozen=True, eq=False)
class UpperState:
    """Scaling parameters in normalized padded coordinates (reusable as a warm start)."""

    full: bool
    x: np.ndarray          # D' parameters (tr D' = N), then G' parameters
    lam: float = np.inf    # lambda_max(A, D) at x (normalized units)
    newton: int = 0        # Newton steps spent
    t: np.ndarray | None = None   # pre-scaling: D = diag(t) D' diag(t), G likewise

    def scaled(self, Msq):
        """The pre-balanced matrix diag(t) M diag(t)^-1 the parameters refer to."""
        return Msq if self.t is None else (self.t[:, None] * Msq) / self.t[None, :]


@lru_cache(maxsize=32)
def _balancing_groups(kinds: tuple, sizes: tuple):
    """(S, g, x0) of :func:`initial_state` for a structure: the group indicator matrix, each
    scalar's group and the balanced start's diagonal parameters (D' = I, G' = 0)."""
    groups = np.concatenate([np.full(k, i) if kind == "f" else
                             np.arange(k) + 0.5 + i * 10**6
                             for i, (kind, k) in enumerate(zip(kinds, sizes, strict=True))])
    _, g = np.unique(groups, return_inverse=True)
    S = np.zeros((len(g), g.max() + 1))
    S[np.arange(len(g)), g] = 1.0
    par = param_for(kinds, sizes, False)
    x = np.zeros(par.size)
    x[:par.pD] = np.linalg.lstsq(par.Ddiag, np.ones(par.N), rcond=None)[0]
    for a in (S, g, x):
        a.setflags(write=False)
    return S, g, normalize(par, x)


def osborne_step(v: np.ndarray, row: np.ndarray, col: np.ndarray):
    """One damped Jacobi step of Osborne's balancing of a nonnegative matrix A along the
    last axis (a stack of problems is balanced at once): v = d^2 per group,
    ``row = A (1/v)``, ``col = A^T v``; returns (the new v, normalized to geometric mean 1;
    whether no entry moved by more than 1 %). Entries without off-diagonal mass stay."""
    ok = (row > 1e-300) & (col > 1e-300)
    if ok.all():                                   # the same values as the general branch
        new = np.sqrt(col / row)
    else:
        new = np.where(ok, np.sqrt(np.where(ok, col, 1.0) / np.where(ok, row, 1.0)), v)
    new = np.sqrt(new * v)                         # damped
    new /= np.exp(np.log(new).sum(axis=-1, keepdims=True) / new.shape[-1])
    return new, float(np.abs(np.log(new / v)).max()) < 1e-2


def initial_state(sq: Square, Msq: np.ndarray, t0: np.ndarray | None = None) -> UpperState:
    """Osborne balancing of |M|^2 per scalar (per block for full blocks), as the fixed
    pre-scaling ``t`` of the state; the parameters start at D' = I, G' = 0. ``t0``: the
    pre-scaling of a nearby problem (a sweep's previous frequency), where the balancing
    iteration starts."""
    S, g, x0 = _balancing_groups(tuple(sq.kinds), tuple(sq.sizes))
    A = S.T @ (np.abs(Msq) ** 2) @ S
    np.fill_diagonal(A, 0.0)
    v = np.ones(A.shape[0])                        # v = d^2 per group
    if t0 is not None:
        first = np.unique(g, return_index=True)[1]
        v = t0[first] ** 2
        v /= np.exp(np.log(v).sum() / v.size)
    for _ in range(40):
        v, done = osborne_step(v, A @ (1.0 / v), A.T @ v)
        if done:
            break
    v = np.clip(v, 1e-12, 1e12)
    return UpperState(False, x0.copy(), t=np.sqrt(v[g]))


def to_full(sq: Square, st: UpperState) -> UpperState:
    """The same (diagonal) scalings in the full parametrization."""
    if st.full:
        return st
    pd, pf = param_for(sq.kinds, sq.sizes, False), param_for(sq.kinds, sq.sizes, True)
    D, G = pd.mats(st.x)
    x = np.zeros(pf.size)
    pinv_D, pinv_G = _pinvs(sq.kinds, sq.sizes)
    x[:pf.pD] = (pinv_D @ D[pf.rD, pf.cD]).real
    if pf.pG:
        x[pf.pD:] = (pinv_G @ G[pf.rG, pf.cG]).real
    return UpperState(True, x, st.lam, t=st.t)


@lru_cache(maxsize=32)
def _pinvs(kinds: tuple, sizes: tuple):
    """Pseudo-inverses of the full parametrization's entry maps C_D, C_G (x -> entries):
    the least-squares parameters of given entries, one product each (a least-squares solve
    per call cost 6 ms at the paper's 386 parameters). The maps' columns are orthogonal
    (each parameter sets its own entries), so the pseudo-inverse is C^* scaled by the
    columns' squared norms, exactly: a diagonal scaling maps to its exact parameters."""
    pf = param_for(kinds, sizes, True)
    out = []
    for C in (pf.CD, pf.CG):
        H = C.conj().T @ C
        d = np.real(np.diag(H)).copy()
        orthogonal = np.array_equal(H, np.diag(np.diag(H))) and (d.size == 0 or d.min() > 0)
        P = C.conj().T / d[:, None] if orthogonal else np.linalg.pinv(C)
        P.setflags(write=False)
        out.append(P)
    return tuple(out)


def _level(par: Param, M, x, lam, b, gap, R2, tol, target2, budget, centered=False,
           work=None):
    """One level: the barrier path of psi(b) from x (D_k = D(x), lambda(x) = lam) at
    barrier gap ``gap``, tightened by MU until accurate enough for the outer iteration.

    Returns (z, fac, tau, Dk, infeasible, steps); ``fac`` is None if the start failed."""
    Dk = par.mats(x)[0]
    a = np.real(par.CD.T @ np.linalg.inv(Dk)[par.cD, par.rD])     # tr(D_k^-1 D(x)) = a @ x
    bar = Barrier(par, M, Dk, b, R2, a, work)
    deg = 2 * par.N + 1
    scale = max(abs(b), abs(lam), 1e-300)     # b may be a target far below lam (or ~0)
    g = min(max(gap, 1e-3 * tol * scale), S0 * scale)
    z = np.concatenate([x, [lam - b + g]])     # lambda_max(A - b D, D_k) = lam - b at x
    tau = deg / g
    val, fac = bar.value(z, tau)
    used, infeasible = 0, False
    # S > 0 means A(x) < b D(x) + s D_k, and D_k >= D(x) / N under tr(D_k^-1 D(x)) = N: so
    # s < -N |b| proves lambda_max(A(x), D(x)) < 0, a zero bound (psi can be unbounded below
    # then, as G grows, and the centering would crawl towards the |g| bound)
    s_zero = -par.N * abs(b) - 1e-300
    while fac is not None and used < budget:
        # a target level is decided once s < 0 (lambda_max < target at x); ``centered``
        # goes on to the central point (scalings deep inside the feasible set, which the
        # interval certificates need: they stay valid over a longer frequency interval)
        stop = 0.0 if b == target2 and not centered else s_zero
        z, val, fac, k = center(bar, z, tau, val, fac, budget - used, DEC, stop)
        used += k
        g, s = deg / tau, z[-1]
        if s - g > 0:
            infeasible = True            # psi(b) > 0 (duality): b is below the optimum
            break
        if s < 0 and (b == target2 or g < ACC * -s or s < s_zero) or g < 0.3 * tol * scale:
            break
        # a target level with s > 0 (the target is likely below the optimum) descends from
        # the value reached instead of spending the budget on certifying that; a Dinkelbach
        # level (b achieved, psi(b) <= 0) goes on until s < 0
        if b == target2 and g < ACC * s:
            break
        tau *= MU
        val, fac = bar.retau(z, tau, fac)
    return z, fac, tau, Dk, infeasible, used


def gevp(par: Param, M, x0, *, target2: float = -np.inf, tol: float = 1e-4,
         max_newton: int = 300, deadline: float = np.inf, outer: int = 40,
         centered: bool = False, lam0: float | None = None):
    """Minimize lambda_max(A(x), D(x)) from x0; returns (lam, x, newton steps).

    Dinkelbach iteration with the reference scaling D_k = D(x_k): the level
    b_k = lambda_max(A(x_k), D(x_k)) is an achieved value, and the barrier solution x of
    psi(b_k) = min_x lambda_max(A(x) - b_k D(x), D_k) < 0 has lambda_max(A(x), D(x)) < b_k
    unless b_k is optimal (psi(b) = 0 exactly at the optimum, for any D_k > 0). The first
    level may be ``target2`` itself (a feasibility test; s - gap > 0 there certifies that
    the target is below the optimum). Each level's first barrier gap is a fraction of the
    previous level's progress |s|, so it starts near its central path. Stops when |s| + gap
    is below ``tol`` b times the slope of psi, when a level no longer improves, or once
    lambda < 0 (the LMI then holds at beta = 0). ``lam0``: lambda_max at ``x0`` if the
    caller has it (used when the normalization leaves ``x0`` unchanged).
    """
    N = par.N
    x = normalize(par, x0)
    lam = lam0 if lam0 is not None and np.array_equal(x, x0) else par.lam(M, x)
    best_lam, best_x, used = lam, x.copy(), 0
    if not np.isfinite(lam):
        return best_lam, best_x, used
    R2 = max(1e8 * N, 1e2 * float(x[par.pD:] @ x[par.pD:]))
    b = target2 if 0 < target2 < lam else lam
    # a target-stopped solve's first gap is relative to the value it starts from, not to
    # the (lower) target: it starts on a looser central path and needs fewer Newton steps
    # (the study's six mu analyses: 9 % fewer diagonal, 18 % fewer full-scaling steps, no
    # bound looser than the polish's goal). A centred solve keeps the target-relative gap:
    # its scalings feed interval certificates, and the looser start certified shorter
    # intervals (the H2 loop's whole-axis cover needed 1.1 x its peak instead of 1.05 x)
    gap = S0 * (abs(b) if centered else max(abs(b), lam))
    work = Work()                 # the full Hessian's scratch, shared by the levels
    for _ in range(outer):
        if best_lam < max(target2, 0.0) or used >= max_newton or time.monotonic() > deadline:
            break                 # lambda < 0: the LMI holds at beta = 0, the bound is 0
        prev = best_lam
        z, fac, tau, Dk, infeasible, k = _level(par, M, best_x, prev, b, gap, R2, tol,
                                                target2, max_newton - used, centered, work)
        used += k
        if fac is None:           # the barrier could not start (a target level ~0): go on
            if b == prev:         # from the achieved value, else stop
                break
            b = prev
            continue
        y, s = z[:-1], z[-1]
        gap = max((2 * N + 1) / tau, GAPF * abs(s))
        lam = par.lam(M, y)
        if lam < best_lam:
            best_lam, best_x = lam, y.copy()
        if b >= prev and not infeasible:          # a Dinkelbach level: converged?
            W = sla.cho_solve((fac[0], True), np.eye(N), check_finite=False)
            D = par.mats(y)[0]
            slope = np.real(np.sum(W * D.T)) / np.real(np.sum(W * Dk.T))
            if abs(s) + gap < tol * abs(b) * slope or best_lam > prev * (1 - 0.1 * tol):
                break
        b = best_lam
    return best_lam, best_x, used


def _cornered(par: Param, st: UpperState, floor: float = 1e-6) -> bool:
    """Whether a diagonal D entry sits near the barrier's floor (D_i -> EPS tr D / N).

    There G_i / D_i is large: a degenerate corner where a real scalar is handled by G
    alone. It can be a plateau that the barrier iteration does not leave (measured on the
    paper's structure: 0.1 % above the optimum from a balanced start), so such points are
    not trusted as warm starts and are re-solved from the balanced start.
    """
    if st.full:
        return False
    d = par.diag(st.x)[0]
    return bool(d.min() < floor * d.mean())


def _repeated(sq: Square) -> bool:
    return any(k > 1 and kind != "f" for kind, k in zip(sq.kinds, sq.sizes, strict=True))


def full_skipped(sq: Square) -> int:
    """Parameters of the full Hermitian scalings when the structure has repeated blocks but
    exceeds ``FULL_MAX_PARAMS`` (so only diagonal scalings are optimized), else 0."""
    n = full_size(sq)
    return n if _repeated(sq) and n > FULL_MAX_PARAMS else 0


def upper_bound(sq: Square, Msq: np.ndarray, *, warm: UpperState | None = None,
                full: bool = False, max_time: float = 60.0, target: float = 0.0,
                tol: float = 1e-4, max_newton: int = 300, centered: bool = False
                ) -> UpperState:
    """Minimize the D-G upper bound of the normalized square problem ``Msq``.

    Diagonal scalings first (from ``warm`` or an Osborne balancing), then, if ``full`` (and
    the full parametrization has at most ``FULL_MAX_PARAMS`` parameters), full Hermitian
    blocks from the diagonal optimum; without ``warm``, full blocks directly from the
    balanced start. Stops once :math:`\\lambda_{\\max} <`
    ``target**2`` (at the first point found below it; ``centered``: at the central point
    of that barrier level). ``lam`` of the result is the squared normalized bound before
    certification.
    """
    deadline = time.monotonic() + max_time
    t2 = target**2 if target > 0 else -np.inf
    full = full and _repeated(sq) and full_size(sq) <= FULL_MAX_PARAMS
    pd = param_for(sq.kinds, sq.sizes, False)

    def lam_of(st):
        par = param_for(sq.kinds, sq.sizes, True) if st.full else pd
        return par.lam(st.scaled(Msq), st.x)

    def diagonal_from(st):
        lam, x, k = gevp(pd, st.scaled(Msq), st.x, target2=t2, tol=tol,
                         max_newton=max_newton, deadline=deadline, centered=centered,
                         lam0=st.lam)
        return UpperState(False, x, lam, k, t=st.t)

    used = 0
    if warm is not None:
        warm = UpperState(warm.full, warm.x, t=warm.t)
        warm = replace(warm, lam=lam_of(warm))
    if warm is not None and warm.full and full:
        best = warm
    elif warm is None and full:
        # one-off bound: the full parametrization straight from the balanced start (its
        # optimum is global and never above the diagonal one; measured on the benchmark
        # corpus: 20-30 % faster than diagonal first on 12 of 15 matrices, bounds within 1e-5)
        cold = initial_state(sq, Msq)
        best = replace(cold, lam=lam_of(cold))
    else:
        cold = initial_state(sq, Msq, None if warm is None else warm.t)
        cold = replace(cold, lam=lam_of(cold))
        start = cold
        if warm is not None and not warm.full and warm.lam < cold.lam \
                and not _cornered(pd, warm):
            start = warm
        best = diagonal_from(start)
        used = best.newton
        if start is not cold and best.lam >= t2 and _cornered(pd, best):
            again = diagonal_from(cold)
            used += again.newton
            best = again if again.lam < best.lam else best
        if warm is not None and warm.full and warm.lam < best.lam:
            best = warm
    if full and best.lam >= t2 and time.monotonic() < deadline:
        fs = to_full(sq, best)
        lam, x, k = gevp(param_for(sq.kinds, sq.sizes, True), fs.scaled(Msq), fs.x,
                         target2=t2, tol=tol, max_newton=max_newton, deadline=deadline,
                         centered=centered, lam0=fs.lam if fs is best else None)
        used += k
        if lam < best.lam:
            best = UpperState(True, x, lam, used, t=fs.t)
    return replace(best, newton=used)


def scalings_matrices(sq: Square, st: UpperState):
    """(D, G) padded, normalized coordinates."""
    D, G = param_for(sq.kinds, sq.sizes, st.full).mats(st.x)
    if st.t is not None:
        tt = np.outer(st.t, st.t)
        D, G = D * tt, G * tt
    return D, G
