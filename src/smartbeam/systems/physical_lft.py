"""The interconnection of the physical-parameter LFT (internal to
:mod:`smartbeam.systems.physical_plant`): channels -> state-space arrays.

A parameter's *group* is a list of channels, each one of

* ``("J", L, R, links, level)``: ``y_Delta = R [q''; q'; q; u_d] + sum P u_Delta(level')``
  over ``links = [(P, level'), ...]``; ``L`` (or None for an inner Horner level) writes
  ``L u_Delta`` into the generalized forces (first ``n`` rows) and the raw measurement;
* ``("in", S, c)``, ``("out", S, c)``, ``("gain", S, c)``: the multipliers
  ``u_d = (I + c delta S^T S) u``, then ``y <- (I + c delta S^T S) y`` and the sensor gain's
  ``y <- (1 + c delta) y`` (``S`` the patch indices).

A parameter entering as a polynomial of degree k in delta (layer thickness: cubic) is written
in Horner form, :math:`\\delta J_1 + \\delta^2 J_2 + \\delta^3 J_3 =
\\delta(J_1 + \\delta(J_2 + \\delta J_3))`: level k reads the structure, level j reads it and
level j+1's :math:`u_\\Delta`, and only level 1 writes into it -- one real repeated block of
size :math:`r_1 + r_2 + r_3` (:func:`horner`), exact to round-off.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RANK_TOL", "factor", "horner", "interconnect", "label"]

#: singular values of the equilibrated derivative below RANK_TOL * the largest are dropped
RANK_TOL = 1e-9


def factor(J: np.ndarray, rows=None, cols=None):
    """(L, R, kept singular values, first dropped / largest) with J ~= L R (module notes).

    The SVD is taken of J without its zero rows and columns (kept exactly zero) after a
    bounded Ruiz equilibration (rows and columns scaled to unit max-norm, 30 sweeps), so that
    entries of very different units and sizes (w and theta DOFs, forces and voltages) are all
    resolved to round-off; the rank tolerance :data:`RANK_TOL` applies to that matrix.
    ``rows`` and ``cols`` are accepted for the callers' documentation only.
    """
    nzr = np.flatnonzero(np.abs(J).max(axis=1) > 0)
    nzc = np.flatnonzero(np.abs(J).max(axis=0) > 0)
    L = np.zeros((J.shape[0], 0))
    R = np.zeros((0, J.shape[1]))
    if nzr.size == 0:
        return L, R, np.zeros(0), 0.0
    Js = J[np.ix_(nzr, nzc)]
    dr, dc = np.ones(nzr.size), np.ones(nzc.size)
    for _ in range(30):
        r = np.sqrt(np.abs(Js).max(axis=1))
        c = np.sqrt(np.abs(Js).max(axis=0))
        Js = Js / r[:, None] / c[None, :]
        dr, dc = dr / r, dc / c
        if max(abs(r - 1).max(), abs(c - 1).max()) < 1e-3:
            break
    U, S, Vt = np.linalg.svd(Js, full_matrices=False)
    k = int(np.sum(S > RANK_TOL * S[0]))
    sq = np.sqrt(S[:k])
    L = np.zeros((J.shape[0], k))
    R = np.zeros((k, J.shape[1]))
    L[nzr] = (U[:, :k] * sq) / dr[:, None]
    R[:, nzc] = (sq[:, None] * Vt[:k]) / dc[None, :]
    dropped = float(S[k] / S[0]) if k < S.size else 0.0
    return L, R, S[:k], dropped


def horner(Js: list) -> list:
    """The channel group of :math:`\\sum_k \\delta^k J_k` (module notes); ``Js[0]`` is J_1."""
    groups, inner = [], None
    for level in range(len(Js), 0, -1):
        J = Js[level - 1]
        M = J if inner is None else np.hstack([J, inner[0]])
        L, R, _, _ = factor(M)
        if R.shape[0] == 0:
            inner = None
            continue
        links = [] if inner is None else [(R[:, J.shape[1]:], inner[1])]
        groups.append(("J", L if level == 1 else None, R[:, :J.shape[1]], links, level))
        inner = (L, level)
    return groups[::-1]


def _balance(B, C, D, nd):
    """Scale each Delta channel (u -> t u, y -> y / t; Delta = delta I is unchanged) so that
    its input column [B; D_out] and output row [C, D_in] have equal norms (outside the
    Delta-Delta block): the equilibration of :func:`factor` leaves physical units in the
    channels that make the feedthroughs between blocks needlessly large."""
    B, C, D = B.copy(), C.copy(), D.copy()
    for i in range(nd):
        b = np.hypot(np.linalg.norm(B[:, i]), np.linalg.norm(D[nd:, i]))
        c = np.hypot(np.linalg.norm(C[i]), np.linalg.norm(D[i, nd:]))
        if b > 0 and c > 0:
            t = np.sqrt(c / b)
            B[:, i] *= t
            D[:, i] *= t
            C[i] /= t
            D[i] /= t
    return B, C, D


def label(path: str) -> str:
    """Signal-name form of a path (python-control allows no dots): patches[1].d31 ->
    patches1_d31."""
    return path.replace("[", "").replace("]", "").replace(".", "_")


def _multiplied(signal, placed, kind):
    """``signal`` (rows over xi) plus the multiplier channels of ``kind`` acting on it."""
    out = signal.copy()
    for _, g, E in placed:
        if g[0] == kind:
            S = np.eye(signal.shape[0])[g[1]]
            out += np.sign(g[2]) * np.sqrt(abs(g[2])) * S.T @ E
    return out


def _size(g) -> int:
    return g[2].shape[0] if g[0] == "J" else g[1].size


def interconnect(model, P, s, segs, real):
    """``(A, B, C, D, sizes)`` of ``[u_Delta; w; u] -> [y_Delta; z; y]`` for the channel groups
    ``segs = [(name, group), ...]`` around the plant ``P`` (recipe ``s``) whose first-order
    realization is ``real = (A, Tq, Tv, Tf)``. Every signal is a matrix over
    ``xi = [x; u_Delta; w; u]``."""
    A, Tq, Tv, Tf = real
    n, nu, nw, nz = model.n_coords, P.nu, P.nw, P.nz
    nx = A.shape[0]
    sizes = [[_size(g) for g in group] for _, group in segs]
    nd = int(sum(map(sum, sizes)))
    eye = np.eye(nx + nd + nw + nu)
    Ex, Ew, Eu = eye[:nx], eye[nx + nd:nx + nd + nw], eye[nx + nd + nw:]
    placed, where, start = [], {}, nx
    for (name, group), sz in zip(segs, sizes, strict=True):
        for g, k in zip(group, sz, strict=True):
            placed.append((name, g, eye[start:start + k]))
            if g[0] == "J":
                where[name, g[4]] = eye[start:start + k]
            start += k
    Ud = _multiplied(Eu, placed, "in")
    F = model.force_matrix(P.disturbance_nodes)
    f = F @ Ew[:F.shape[1]] + model.actuator_matrix @ Ud
    ysig = s.C[nz:] @ Ex
    for _, g, E in placed:
        if g[0] == "J" and g[1] is not None:
            f += g[1][:n] @ E
            ysig += g[1][n:] @ E
    xdot = A @ Ex + Tf @ f
    V = np.vstack([Tv @ xdot, Tv @ Ex, Tq @ Ex, Ud])
    y1 = _multiplied(ysig, placed, "out")
    y2 = _multiplied(y1, placed, "gain")
    WU = np.vstack([Ew, Eu])
    ydelta = []
    for name, g, _E in placed:
        if g[0] == "J":
            ydelta.append(g[2] @ V + sum((Pm @ where[name, lev] for Pm, lev in g[3]),
                                         np.zeros((g[2].shape[0], eye.shape[0]))))
        else:
            src = {"in": Eu, "out": ysig, "gain": y1}[g[0]]
            ydelta.append(np.sqrt(abs(g[2])) * np.eye(src.shape[0])[g[1]] @ src)
    out = np.vstack([*ydelta, s.C[:nz] @ Ex + s.D[:nz] @ WU, y2 + s.D[nz:] @ WU])
    B, C, D = _balance(xdot[:, nx:], out[:, :nx], out[:, nx:], nd)
    return A, B, C, D, sizes
