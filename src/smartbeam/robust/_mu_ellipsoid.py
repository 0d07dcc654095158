r"""Diagonal D-scaling mu upper bounds of many matrices at once (complex blocks only).

For a structure of complex blocks (full blocks and complex scalars, repeated or not) the
diagonal D-scaling upper bound is

.. math:: \mu(M) \le \min_y f(y), \qquad f(y) = \bar\sigma(e^{Y} M e^{-Y}),
          \quad Y = \operatorname{diag}(y_{g(i)}),

one log-scaling per group (a full block, or one scalar of a repeated block). :math:`f` is
convex in :math:`y` (Sezginer & Overton 1990), with the subgradient
:math:`\partial f / \partial y_j = \sigma\,(\|u_j\|^2 - \|v_j\|^2)` from the top singular
pair :math:`(\sigma, u, v)` of the scaled matrix. The last group's scaling is fixed (the bound
is invariant to a common factor), and the central-cut ellipsoid method (Shor 1977; Bland,
Goldfarb & Todd 1981) minimizes :math:`f` over a ball of radius :data:`RADIUS` around the
Osborne-balanced start -- for all matrices of a frequency grid at once, in stacked numpy
calls (the per-matrix barrier method of :mod:`._mu_upper` is dominated by call overhead on
small problems). Every cut at a centre :math:`c` gives the lower bound
:math:`f(c) - \sqrt{g^T P g}` on the ball's minimum, so the iteration stops with a
certificate: best value minus best lower bound :math:`\le` ``tol`` times the best value. One
free parameter is bisection on the sign of the derivative (the same formulas).

The bounds are then certified one by one as every other mu upper bound
(:class:`~smartbeam.robust.mu.MuBounds`, the LMI residual of the scalings), and carry an
:class:`~smartbeam.robust._mu_upper.UpperState` so they warm-start the general solver.
Matrices the iteration did not settle within its count are returned as None (the caller
solves those with the general method), so the result is never silently looser.
"""

from __future__ import annotations

import numpy as np

from ..systems.blocks import ComplexFull, ComplexRepeated, Structure
from ._mu_power import verify_perturbation
from ._mu_upper import UpperState, _balancing_groups, osborne_step
from ._square import square_form
from .mu import _INFLATE, MuBounds, _certify, _scalings_from_state

__all__ = ["eligible", "barrier_tol", "d_scaling_bound", "d_scaling_bounds", "RADIUS",
           "MAX_GROUPS"]

#: the ball (natural-log units of the sigma-form scalings) around the balanced start searched:
#: scaling ratios up to e^12 ~ 1.6e5 (D ratios ~ 2.7e10)
RADIUS = 12.0
#: at most this many scaling groups (free parameters + 1): the ellipsoid method needs
#: O(n^2 log(1/tol)) iterations in n free parameters
MAX_GROUPS = 5


def eligible(s: Structure, repeated: bool = True, max_groups: int = MAX_GROUPS) -> bool:
    """Whether ``s`` is complex (no real block) with 2 to ``max_groups`` scaling groups;
    ``repeated=False``: and no repeated block (its diagonal D scalings are then the full
    ones, so the bound is the structure's D-scaling bound, not only the diagonal one)."""
    if not all(isinstance(b, ComplexFull | ComplexRepeated) for b in s.blocks):
        return False
    if not repeated and any(isinstance(b, ComplexRepeated) and b.n > 1 for b in s.blocks):
        return False
    groups = sum(1 if isinstance(b, ComplexFull) else b.n for b in s.blocks)
    return 2 <= groups <= min(max_groups, MAX_GROUPS)


def barrier_tol(rtol: float) -> float:
    """The tolerance on beta matching the barrier method's (``min(1e-4, rtol / 10)`` on
    beta^2, :func:`~smartbeam.robust.mu.solve`)."""
    return 0.5 * min(1e-4, 0.1 * rtol)


def d_scaling_bound(M: np.ndarray, s: Structure, *, tol: float, lower: bool = True,
                    repeated: bool = True, max_groups: int = MAX_GROUPS):
    """:func:`d_scaling_bounds` of one matrix, or None (not :func:`eligible`, or not
    settled)."""
    if not eligible(s, repeated, max_groups):
        return None
    return d_scaling_bounds(np.asarray(M, dtype=complex)[:, :, None], s, tol=tol,
                            lower=lower)[0]


def _balanced(absM2: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Osborne balancing of ``|M|^2`` per group, for a stack (K, N, N): log v (K, F) with
    v = d^2 (the iteration of :func:`~smartbeam.robust._mu_upper.initial_state`)."""
    A = np.einsum("ia,kij,jb->kab", S, absM2, S)
    F = A.shape[1]
    A[:, np.arange(F), np.arange(F)] = 0.0
    v = np.ones(A.shape[:2])
    for _ in range(40):
        v, done = osborne_step(v, np.einsum("kab,kb->ka", A, 1.0 / v),
                               np.einsum("kba,kb->ka", A, v))
        if done:
            break
    return np.log(np.clip(v, 1e-12, 1e12))


def _top_pair(Mn: np.ndarray, y: np.ndarray, g: np.ndarray):
    """(sigma, u, v) of the scaled matrices at group log-scalings ``y`` (K, F): A v = sigma u,
    |v| = 1, from the top eigenpair of A^* A (stacked Hermitian eigh is several times faster
    than stacked SVDs of small matrices; the top singular value keeps its relative
    accuracy)."""
    Y = y[:, g]
    A = Mn * np.exp(Y[:, :, None] - Y[:, None, :])
    w, V = np.linalg.eigh(np.conj(np.swapaxes(A, 1, 2)) @ A)
    sig = np.sqrt(np.maximum(w[:, -1], 0.0))
    v = V[:, :, -1]
    u = np.einsum("kij,kj->ki", A, v) / np.where(sig > 0, sig, 1.0)[:, None]
    return sig, u, v


def _value_and_subgradient(Mn: np.ndarray, y: np.ndarray, g: np.ndarray, S: np.ndarray):
    """f and its subgradient per group (K, F): sigma (|u_j|^2 - |v_j|^2) summed per group."""
    sig, u, v = _top_pair(Mn, y, g)
    return sig, (sig[:, None] * (np.abs(u) ** 2 - np.abs(v) ** 2)) @ S


def _minimize(Mn: np.ndarray, g: np.ndarray, S: np.ndarray, tol: float, max_iter: int):
    """(best y (K, F), best f (K,), converged (K,), iterations) of the ellipsoid method;
    each iteration evaluates only the matrices not yet converged."""
    K, F = Mn.shape[0], S.shape[1]
    n = F - 1
    y0 = 0.5 * _balanced(np.abs(Mn) ** 2, S)
    y0 -= y0[:, -1:]                                 # the last group's scaling fixed
    c = y0[:, :n].copy()
    P = np.broadcast_to(RADIUS**2 * np.eye(n), (K, n, n)).copy()
    best_f = np.full(K, np.inf)
    best_y = y0.copy()
    low = np.full(K, -np.inf)
    done = np.zeros(K, dtype=bool)
    grow = n * n / (n * n - 1.0) if n > 1 else 0.25
    act = np.arange(K)
    it = 0
    while act.size and it < max_iter:
        it += 1
        y = np.concatenate([c[act], np.zeros((act.size, 1))], axis=1)
        f, gf = _value_and_subgradient(Mn[act], y, g, S)
        gz = gf[:, :n]
        better = f < best_f[act]
        best_f[act[better]] = f[better]
        best_y[act[better]] = y[better]
        Pa = P[act]
        Pg = np.einsum("kij,kj->ki", Pa, gz)
        width = np.sqrt(np.maximum(np.einsum("ki,ki->k", gz, Pg), 0.0))
        low[act] = np.maximum(low[act], f - width)
        fin = (best_f[act] - low[act] <= tol * best_f[act]) | (best_f[act] == 0.0)
        done[act[fin]] = True
        step = Pg / np.where(width > 0, width, 1.0)[:, None]
        c[act] -= step / (n + 1)
        if n > 1:
            Pa = grow * (Pa - (2.0 / (n + 1)) * step[:, :, None] * step[:, None, :])
            P[act] = 0.5 * (Pa + np.swapaxes(Pa, 1, 2))
        else:
            P[act] = grow * Pa
        act = act[~fin]
    return best_y, best_f, done, it


def _perturbation(sq, sig: float, u: np.ndarray, v: np.ndarray):
    """The padded block-diagonal Delta with Delta u = v / sigma (so det(I - A Delta) = 0, and
    det(I - M Delta) = 0 since Delta commutes with the scaling), or None: a full block's
    slot gets v_i u_i^* / (sigma |u_i|^2), a complex scalar v_i / (sigma u_i) (a repeated
    one the least-squares scalar; the verification decides). At a smooth optimum
    |u_i| = |v_i| for every block, and sigma_max(Delta) = 1 / sigma: the bound is exact."""
    N = u.size
    D = np.zeros((N, N), dtype=complex)
    for kind, sl in zip(sq.kinds, sq.slices, strict=True):
        ui, vi = u[sl], v[sl]
        nu = float(np.vdot(ui, ui).real)
        if nu <= 1e-30:
            return None
        if kind == "f":
            D[sl, sl] = np.outer(vi, ui.conj()) / (sig * nu)
        else:
            D[sl, sl] = np.eye(ui.size) * (np.vdot(ui, vi) / (sig * nu))
    return D


def _bounds(M, s, sq, st, smax: float, pert):
    """The certified MuBounds of one matrix (None if the scalings certify nothing), with the
    verified lower bound of ``pert`` (padded, normalized units) when it is one."""
    sc = _scalings_from_state(sq, st, smax)
    cert = _certify(M, sc, smax)
    if cert is None or cert[0] > smax * _INFLATE:
        return None
    beta, resid = cert
    lo, delta, dn = 0.0, None, None
    if pert is not None:
        d = sq.unpad_delta(pert) / smax
        nrm = s.delta_norm(d)
        if nrm > 0 and np.all(np.isfinite(d)) and verify_perturbation(M, d):
            lo, delta, dn = 1.0 / nrm, d, d * smax
    if lo > beta:                    # round-off of an exact bound: the certificate at lo
        beta, resid = lo, _scalings_from_state(sq, st, smax).residual(M, lo)
    return MuBounds(float(beta), float(lo), delta, sc, s, smax, float(resid),
                    "D scaling (diagonal; ellipsoid method)", (st, dn))


def d_scaling_bounds(G: np.ndarray, s: Structure, *, tol: float = 5e-5,
                     max_iter: int | None = None, lower: bool = True) -> list:
    """Certified diagonal D-scaling upper bounds of ``G[:, :, k]`` for every k.

    Parameters
    ----------
    G : (m, n, K) complex array
        The matrices (e.g. a frequency response).
    s : Structure
        Complex blocks only, at most :data:`MAX_GROUPS` groups (:func:`eligible`).
    tol : float
        Relative accuracy of each bound with respect to the diagonal D-scaling optimum
        (on the ball of radius :data:`RADIUS` around the balanced start), certified by the
        ellipsoid method's lower bound.
    max_iter : int, optional
        Iteration count (default: 40 for one free parameter, 150 n^2 for n).
    lower : bool
        Also build and verify the singular vectors' perturbation (else ``lower`` is 0).

    Returns
    -------
    list of MuBounds or None
        One per matrix: the certified upper bound, with a warm-start state, and the lower
        bound of the perturbation built from the optimal scaling's top singular vectors
        (exact at a smooth optimum; 0 without a perturbation when it does not verify);
        None where the iteration did not reach ``tol`` (and for a zero matrix).

    Examples
    --------
    Two complex scalars: mu = sqrt(|m12 m21|) for a zero diagonal, reached by the scaling
    sqrt(|m21| / |m12|) (there sigma_max is double, a non-smooth optimum: the singular
    vectors give no perturbation, the lower bound is 0); a smooth one, where they give mu:

    >>> import numpy as np
    >>> from smartbeam.systems.blocks import as_structure
    >>> s = as_structure([[1, 1], [1, 1]])
    >>> M = np.array([[0.0, 4.0], [1.0, 0.0]], dtype=complex)[:, :, None]
    >>> b = d_scaling_bounds(M, s)[0]
    >>> round(b.upper, 4), b.lower, b.method
    (2.0, 0.0, 'D scaling (diagonal; ellipsoid method)')
    >>> b = d_scaling_bounds(np.array([[1.0, 4.0], [1.0, 1.0]], dtype=complex)[:, :, None],
    ...                      s, tol=1e-9)[0]
    >>> round(b.upper, 6), round(b.lower, 4)    # mu = 1 + sqrt(4 * 1) = 3
    (3.0, 3.0)
    """
    if not eligible(s):
        raise ValueError("d_scaling_bounds: complex blocks with 2 to "
                         f"{MAX_GROUPS} scaling groups only")
    sq = square_form(s)
    S, g, x0 = _balancing_groups(tuple(sq.kinds), tuple(sq.sizes))
    n = S.shape[1] - 1
    max_iter = (40 if n == 1 else 150 * n * n) if max_iter is None else int(max_iter)
    G = np.asarray(G, dtype=complex)
    K = G.shape[2]
    if K == 0:
        return []
    mats = [s.check_matrix(G[:, :, k]) for k in range(K)]
    smax = np.linalg.svd(np.moveaxis(G, 2, 0), compute_uv=False)[:, 0] if K else np.zeros(0)
    Msq = np.stack([sq.pad(M / x) if x > 0 else sq.pad(M) for M, x in zip(mats, smax,
                                                                          strict=True)])
    y, f, done, it = _minimize(Msq, g, S, tol, max_iter)
    sig, u, v = _top_pair(Msq, y, g)
    out = []
    for k in range(K):
        if smax[k] == 0.0 or not done[k]:
            out.append(None)
            continue
        st = UpperState(False, x0.copy(), float(f[k]) ** 2, it, t=np.exp(y[k][g]))
        pert = _perturbation(sq, float(sig[k]), u[k], v[k]) if lower and sig[k] > 0 \
            else None
        out.append(_bounds(mats[k], s, sq, st, float(smax[k]), pert))
    return out
