r"""Exact search for small purely real structures: two or three real (repeated) scalars.

By Young & Doyle, :math:`\mu(M) = \max\{|\lambda| : \lambda \in \mathbb{R}\setminus\{0\},\
\lambda \in \operatorname{spec}(MQ),\ Q = \operatorname{diag}(q_i I),\ \|q\|_\infty = 1\}`
(0 if there is none): a destabilizing :math:`\Delta` is :math:`Q/\lambda` with ``Q`` on the
surface of the unit cube (:math:`\Delta/\|\Delta\|_\infty`); ``-Q`` gives ``-lambda``, so the
faces :math:`q_i = +1` suffice. With :math:`M = U V^*` (rank ``r``) the nonzero eigenvalues of
:math:`MQ` are those of the ``r x r`` matrix :math:`C(q) = \sum_i q_i C_i`,
:math:`C_i = V_i^* U_i`.

**Edges** (all but one ``q`` fixed): :math:`C_0 + s C_1` has a real eigenvalue :math:`\lambda`
for real ``s`` iff :math:`\lambda` is an eigenvalue of both :math:`C_0 + sC_1` and its
conjugate, i.e. iff the Kronecker matrix
:math:`K(s) = (C_0 + sC_1)\otimes I - I\otimes\overline{(C_0 + sC_1)}` is singular. So the
real points of an edge are among the real generalized eigenvalues ``s`` of the pencil
:math:`(K_0, -K_1)` (``r^2 x r^2``): a finite set, found by QZ, each refined by Newton steps on
:math:`\operatorname{Im}\lambda(s) = 0` and kept if the eigenvalue is real (a real ``s`` can
also come from a conjugate pair :math:`\lambda_j = \bar\lambda_k`, which is discarded). The
pencil is singular when ``M`` is real up to a phase (real eigenvalues on open sets); the
search then reports it cannot decide (``None``) and the general search runs.

**Two scalars**: the square's boundary is two edges (:math:`q_1 = 1` and :math:`q_2 = 1`), so
the real solutions are all found: ``mu`` is exact, and ``mu = 0`` is decided (no real
eigenvalue on either edge) up to the pencil's round-off: the decision is "unresolved" when a
pencil eigenvalue in the edge's range has an imaginary part below 1e-4 that does not refine
to a real solution.

**Three scalars**: on each face the real solutions form curves; each face is scanned at a
fixed number of values of one free parameter (the other one solved exactly as an edge), the
face's edges are solved exactly, and the best points are refined by the local constrained
search of :mod:`._mu_lower`. This is a lower bound (very likely the maximum, not a
certificate); ``mu = 0`` is not decided by it.

Everything is bounded by counts (grid sizes, Newton steps), not by time.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..systems.blocks import Structure
from ._svd import svd

__all__ = ["RealSearch", "applicable", "real_search"]

MAX_RANK_2 = 10     # two scalars: Kronecker pencils of size r^2 <= 100
MAX_RANK_3 = 6      # three scalars: r^2 <= 36, (grid + 2) pencils per face
_IM_AMBIG = 1e-4    # pencil eigenvalues s with |Im s| / (1 + |s|) below this are tried
_LAM_TINY = 1e-9    # |lambda| (M normalized to sigma_max = 1) below this is "zero"


class RealSearch:
    """Result: ``lower`` (normalized units), ``delta`` (verified, or None), ``status``:
    ``"exact"`` (two scalars, all real solutions found), ``"zero"`` (two scalars, none
    exists: mu = 0), ``"unresolved"`` (two scalars, an ambiguous near-real pencil
    eigenvalue: the general search runs), ``"search"`` (three scalars: best point found),
    ``"none found"`` (three scalars, nothing on the scan: mu = 0 is likely, not decided)."""

    def __init__(self, lower, delta, status, detail):
        self.lower, self.delta, self.status, self.detail = lower, delta, status, detail


def applicable(s: Structure) -> bool:
    k = len(s.blocks)
    return (not s.has_complex) and 2 <= k <= 3 and s.is_square


def _compress(M, s: Structure):
    """(C_i): r x r matrices with spec(M Q) \\ {0} = spec(sum q_i C_i) \\ {0}."""
    U, sv, Vh = svd(M)
    r = int(np.sum(sv > 1e-12 * max(sv[0], 1e-300)))
    US = U[:, :r] * sv[:r]
    V = Vh[:r]
    return [V[:, rs] @ US[cs, :] for rs, cs in zip(s.row_slices, s.col_slices, strict=True)]


def _eig_newton(C0, C1, s, lam0, iters=30):
    """Newton steps on Im lambda(s) = 0 for the eigenvalue of C0 + s C1 nearest lam0;
    (s, lam) with lam real to round-off, or None."""
    lam = lam0
    for _ in range(iters):
        w, Y, X = sla.eig(C0 + s * C1, left=True, right=True)
        i = int(np.argmin(np.abs(w - lam)))
        lam, x, y = w[i], X[:, i], Y[:, i]
        if abs(lam) <= _LAM_TINY:
            return None
        if abs(lam.imag) <= 1e-14 * abs(lam):
            return s, lam.real
        yx = np.vdot(y, x)
        if abs(yx) < 1e-14:
            return None
        g = (np.vdot(y, C1 @ x) / yx).imag
        if g == 0 or not np.isfinite(g):
            return None
        s = s - lam.imag / g
        if not np.isfinite(s) or abs(s) > 1 + 1e-6:
            return None
    return (s, lam.real) if abs(lam.imag) <= 1e-10 * abs(lam) else None


def edge_points(C0, C1):
    """Real points (s, lambda), |s| <= 1, of an edge: lambda a real nonzero eigenvalue of
    C0 + s C1. Returns (points, ambiguous) or None if the Kronecker pencil is singular."""
    n = C0.shape[0]
    eye = np.eye(n)
    K0 = np.kron(C0, eye) - np.kron(eye, C0.conj())
    K1 = np.kron(C1, eye) - np.kron(eye, C1.conj())
    try:
        ab = sla.eig(K0, -K1, right=False, homogeneous_eigvals=True)
    except (np.linalg.LinAlgError, ValueError):
        return None
    al, be = ab
    scale = max(np.abs(K0).max(), np.abs(K1).max(), 1e-300)
    if np.any((np.abs(al) <= 1e-10 * scale) & (np.abs(be) <= 1e-10 * scale)):
        return None                                   # singular pencil
    fin = np.abs(be) > 1e-14 * scale
    svals = al[fin] / be[fin]
    pts, ambiguous = [], False
    for sc in svals:
        im = abs(sc.imag) / (1 + abs(sc))
        if im > _IM_AMBIG or abs(sc.real) > 1 + 1e-6:
            continue
        s0 = float(np.clip(sc.real, -1.0, 1.0))
        w = np.linalg.eigvals(C0 + s0 * C1)
        for lam0 in w[np.abs(w) > _LAM_TINY]:
            if abs(lam0.imag) > 1e-3 * abs(lam0):
                continue
            r = _eig_newton(C0, C1, s0, lam0)
            if r is not None:
                pts.append(r)
            elif abs(lam0.imag) <= _IM_AMBIG * abs(lam0):
                ambiguous = True       # nearly real, yet no real eigenvalue nearby
    return pts, ambiguous


def _delta(s: Structure, q, lam):
    return s.delta([qi / lam for qi in q])


def real_search(M: np.ndarray, s: Structure, grid: int | None = None):
    """Exact (two scalars) or scanned (three scalars) search on normalized ``M``; returns a
    :class:`RealSearch`, or None where it does not apply (too large a rank, real ``M``)."""
    if not applicable(s):
        return None
    C = _compress(M, s)
    r, k = C[0].shape[0], len(s.blocks)
    if r == 0 or r > (MAX_RANK_2 if k == 2 else MAX_RANK_3):
        return None
    if k == 3 and grid is None:
        grid = 64 if r <= 3 else 24
    found = _edge_candidates(C, k, grid)
    if found is None:
        return None
    cands, ambiguous = found
    best, best_delta = _best_verified(M, s, cands, k)
    return _outcome(k, best, best_delta, bool(cands), ambiguous, grid)


def _edge(C, q_fixed, j_free, cands: list) -> bool | None:
    """Real points of one edge (the other coordinates fixed at ``q_fixed``) appended to
    ``cands`` as (|lambda|, q, lambda); returns whether some were ambiguous, None if the
    edge's pencil is singular."""
    C0 = sum(qi * C[i] for i, qi in enumerate(q_fixed) if i != j_free)
    res = edge_points(C0, C[j_free])
    if res is None:
        return None
    pts, amb = res
    for sv, lam in pts:
        q = list(q_fixed)
        q[j_free] = sv
        cands.append((abs(lam), q, lam))
    return amb


def _edge_lines(k: int, grid: int | None):
    """(q_fixed, j_free) of the lines searched: the box's edges (two scalars), or each face's
    edges both ways and ``grid`` - 2 lines across it (three scalars)."""
    if k == 2:
        for i in (0, 1):
            q = [0.0, 0.0]
            q[i] = 1.0
            yield q, 1 - i
        return
    for i in range(3):
        j, jj = [x for x in range(3) if x != i]
        for fixed_free in ((j, jj), (jj, j)):     # the face's edges, both ways
            f, free = fixed_free
            for sg in (-1.0, 1.0):
                q = [0.0] * 3
                q[i], q[f] = 1.0, sg
                yield q, free
        for sg in np.linspace(-1, 1, grid)[1:-1]:
            q = [0.0] * 3
            q[i], q[j] = 1.0, float(sg)
            yield q, jj


def _edge_candidates(C, k: int, grid: int | None):
    """(candidates, ambiguous) over the lines of :func:`_edge_lines`, None if a pencil is
    singular."""
    cands, ambiguous = [], False      # (|lambda|, q, lambda)
    for q, free in _edge_lines(k, grid):
        amb = _edge(C, q, free, cands)
        if amb is None:
            return None
        ambiguous |= amb
    return cands, ambiguous


def _best_verified(M, s: Structure, cands: list, k: int):
    """The largest verified 1/||delta|| of the candidates (largest |lambda| first; two
    scalars: the first verified one, three: the best of four, locally refined)."""
    from ._mu_power import verify_perturbation

    cands.sort(key=lambda c: -c[0])
    best, best_delta = 0.0, None
    tried = []
    for _val, q, lam in cands:
        if len(tried) >= (4 if k == 3 else len(cands)):
            break
        if any(np.allclose(q, t, atol=1e-6) for t in tried):
            continue
        d = _delta(s, q, lam)
        if k == 3:
            d = _refine(M, s, d)
        tried.append(q)
        nrm = s.delta_norm(d)
        if nrm > 0 and 1.0 / nrm > best and verify_perturbation(M, d):
            best, best_delta = 1.0 / nrm, d
        if k == 2 and best_delta is not None:
            break                                       # sorted: the first verified is mu
    return best, best_delta


def _outcome(k: int, best, best_delta, any_cands: bool, ambiguous: bool, grid):
    if k == 2:
        if best_delta is not None:
            return RealSearch(best, best_delta, "exact", "two real scalars: exact (edges)")
        if any_cands or ambiguous:
            return RealSearch(0.0, None, "unresolved",
                              "two real scalars: near-real solutions not verified")
        return RealSearch(0.0, None, "zero", "two real scalars: no real solution")
    if best_delta is not None:
        return RealSearch(best, best_delta, "search",
                          f"three real scalars: face scan ({grid} lines) and local search")
    return RealSearch(0.0, None, "none found", "three real scalars: no real solution on "
                      f"the face scan ({grid} lines; mu = 0 not decided)")


def _refine(M, s: Structure, d):
    """Local constrained search of :mod:`._mu_lower` from ``d``; the better verified one."""
    from ._mu_lower import Problem, local_search

    prob = Problem(M, s)
    try:
        d2 = local_search(prob, d, 100)
    except (np.linalg.LinAlgError, ValueError):
        d2 = None
    if d2 is None or not np.all(np.isfinite(d2)):
        return d
    from ._mu_power import verify_perturbation
    if s.delta_norm(d2) < s.delta_norm(d) and verify_perturbation(M, d2):
        return d2
    return d

