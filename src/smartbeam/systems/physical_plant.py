r"""The smart beam's plant with physical parameters pulled out as real repeated scalars.

For each parameter :math:`\theta = \theta_0 + h\delta` (:mod:`smartbeam.systems.physical`)
the model is re-assembled at :math:`\delta = -1, 0, +1` (:mod:`smartbeam.systems.
physical_model`, with the damping rule stated there). Its matrices in the model's coordinates
move as :math:`X(\delta) = X_0 + \delta X_1`; the central difference gives :math:`X_1`
exactly when the parameter enters affinely, which is checked: the curvature
:math:`X(1) + X(-1) - 2X(0)` must be below :data:`~smartbeam.systems.physical_model.
AFFINE_TOL` relative to :math:`X_1`, else the parameter is refused (AssumptionError naming
it; e.g. a modulus of a Timoshenko beam with patches, whose shear parameter
:math:`\phi = 12EI/(\kappa GA l^2)` then moves non-linearly).

*Structural* parameters (moduli, densities, tip mass) enter
:math:`M\ddot q + D\dot q + Kq = Fw + B_a u_d` and the measurement :math:`y = C_v\dot q + C_q
q` through the derivative

.. math:: J = \begin{bmatrix} -M_1 & -D_1 & -K_1 & B_{a1} \\ 0 & C_{v1} & C_{q1} & 0
          \end{bmatrix}, \qquad [f_\Delta; y_\Delta^{raw}] = \delta J\,[\ddot q; \dot q; q;
          u_d],

factored as :math:`J = LR` by an SVD of :math:`J` (zero rows and columns left out,
the rest equilibrated row- and column-wise), keeping the singular values above
:data:`RANK_TOL` times the largest: the block is :math:`\delta I_r` with
:math:`r = \mathrm{rank}\,J` and channels :math:`y_\Delta = R[\ddot q; \dot q; q; u_d]`,
:math:`[f_\Delta; y^{raw}_\Delta] = L u_\Delta`. *Coupling* parameters (``piezo.d31``,
``patches[i].d31``, ``beam.sensor_gain``) scale columns of :math:`B_a` and rows of the
measurement by :math:`1 + c\delta` (checked on the re-assembled derivative): they are input
and output multipliers, :math:`u_d = (I + c\delta S^TS)u` before the structure and
:math:`y = (I + c_g\delta)(I + c\delta S^TS)\,y^{raw}` after it (sensor noise excluded), so the
products of :math:`E_p`, :math:`d_{31}` and :math:`G_S` in the coupling are reproduced exactly
and all parameters together close to the re-assembled model. Each channel is then scaled
(within its block, which leaves :math:`\delta I` unchanged) so that its input column and its
output row have equal norms. A block's size is the number of
patches a d31 reaches on each side (input, output) -- the rank of its derivative -- plus
:math:`\mathrm{rank}\,J` for a structural parameter. (A ``reduced(n)`` model with fewer modes
than the patches a d31 reaches has a derivative of smaller rank; the multiplier keeps one
channel per patch and side so that the products stay exact: ``ranks`` then reports the smaller
rank and the block is larger than it.)
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ..errors import AssumptionError, ConfigError
from ._ss import held_system, recipe
from .blocks import RealRepeated
from .lft import lft
from .physical import Parameter, PhysicalUncertainty, pattern
from .physical_model import AFFINE_TOL, Reassembler, coefficients
from .plant import GeneralizedPlant, plant, second_order_realization
from .uncertain import CHANNELS, ParametricUncertainty, UncertainPlant, balanced_factors

__all__ = ["PhysicalUncertainPlant", "physical_uncertain_plant", "RANK_TOL"]

#: singular values of the equilibrated derivative below RANK_TOL * the largest are dropped
RANK_TOL = 1e-9
_COUPLING = ("piezo.d31", "patches[i].d31", "beam.sensor_gain")


@dataclass(frozen=True, eq=False)
class PhysicalUncertainPlant(UncertainPlant):
    """An :class:`~smartbeam.UncertainPlant` whose blocks are physical parameters.

    ``channels`` holds one name per block: the parameter's path (and ``mass``, ``damping``,
    ``stiffness`` for the paper's channels when both kinds were asked for). ``uncertainty``
    is the paper's :class:`~smartbeam.ParametricUncertainty` (all zero unless combined).

    Attributes
    ----------
    physical : PhysicalUncertainty
    parameters : tuple of Parameter
        Resolved on the model's spec (nominal, half-width, unit).
    ranks : mapping path -> int
        Numerical rank of each parameter's derivative (its block size, except for a d31 of
        a model reduced to fewer modes than patches: see the module notes).
    curvature : mapping path -> float
        Relative departure from affinity measured by the third point (round-off level).
    """

    physical: PhysicalUncertainty = None
    parameters: tuple = ()
    ranks: MappingProxyType = None
    curvature: MappingProxyType = None

    @property
    def parameter_names(self) -> tuple:
        return self.channels

    @property
    def units(self) -> dict:
        """``{name: unit}`` (paper channels: box units)."""
        return {c: (self._parameter(c).unit if self._parameter(c) is not None else "x box")
                for c in self.channels}

    def _parameter(self, name: str) -> Parameter | None:
        return next((p for p in self.parameters if p.path == name), None)

    def _delta_dict(self, deltas) -> dict:
        deltas = dict(deltas or {})
        unknown = set(deltas) - set(self.channels)
        if unknown:
            raise ConfigError("deltas", sorted(unknown)[0], "is not a parameter of this plant "
                              f"(one of {', '.join(self.channels)})")
        out = {}
        for c in self.channels:
            d = deltas.get(c, 0.0)
            if isinstance(d, bool) or not isinstance(d, int | float | np.floating) or not (
                    np.isfinite(d)):
                raise ConfigError(c, d, "delta must be a finite real number (1 = the edge of "
                                  "the range)")
            out[c] = float(d)
        return out

    def delta_matrix(self, deltas=None) -> np.ndarray:
        """:math:`\\Delta = \\mathrm{diag}(\\delta_k I_{r_k})` from ``{name: delta}``."""
        d = self._delta_dict(deltas)
        return np.diag(np.concatenate([np.full(b.n, d[c]) for c, b in
                                       zip(self.channels, self.blocks, strict=True)]))

    def lft_at(self, deltas=None):
        """The plant at ``{name: delta}`` (box units) by closing the upper LFT."""
        return lft(self, self.delta_matrix(deltas), kind="upper")

    def values(self, deltas) -> dict:
        """``{path: SI value}`` of ``{name: delta}`` (paper channels stay in box units)."""
        d = self._delta_dict(deltas)
        out = {}
        for c in self.channels:
            p = self._parameter(c)
            out[c] = d[c] if p is None else p.value(d[c])
        return out

    def at(self, values=None) -> GeneralizedPlant:
        """The plant re-assembled at ``{path: SI value}`` (missing paths: the nominal).

        Paper channels (combined plants only) are given as ``{"mass": delta, ...}`` and scale
        the nominal matrices as :meth:`UncertainPlant.at` does.
        """
        values = dict(values or {})
        unknown = set(values) - set(self.channels)
        if unknown:
            raise ConfigError("values", sorted(unknown)[0], "is not a parameter of this plant")
        full = {p.path: float(values.get(p.path, p.nominal)) for p in self.parameters}
        m = Reassembler(self.model).model_at(full)
        paper = {c: float(values.get(c, 0.0)) for c in CHANNELS if c in self.channels}
        if paper:
            nom = self.model
            p = dict(zip(CHANNELS, self.uncertainty.as_tuple(), strict=True))
            from dataclasses import replace
            m = replace(m, M=m.M + p["mass"] * paper.get("mass", 0.0) * nom.M,
                        D=m.D + p["damping"] * paper.get("damping", 0.0) * nom.D,
                        K=m.K + p["stiffness"] * paper.get("stiffness", 0.0) * nom.K,
                        _eig_cache={})
        kw = dict(self.plant_kwargs)
        try:
            return plant(m, **kw)
        except ConfigError:       # K not positive definite: modal coordinates impossible
            kw["coordinates"] = "physical"
            return plant(m, **kw)

    def rebuild(self, deltas) -> GeneralizedPlant:
        """The plant re-assembled at ``{name: delta}`` (box units)."""
        return self.at(self.values(deltas))

    def delta_units(self, deltas) -> dict:
        return self.values(deltas)

    def delta_percent(self, deltas) -> dict:
        d = self._delta_dict(deltas)
        p = dict(zip(CHANNELS, self.uncertainty.as_tuple(), strict=True))
        return {c: (self._parameter(c).percent(d[c]) if self._parameter(c) is not None
                    else 100.0 * p[c] * d[c]) for c in self.channels}

    def delta_physical(self, deltas) -> bool:
        d = self._delta_dict(deltas)
        p = dict(zip(CHANNELS, self.uncertainty.as_tuple(), strict=True))
        return all(self._parameter(c).physical(d[c]) if self._parameter(c) is not None
                   else 1 + p[c] * d[c] > 1e-9 for c in self.channels)

    def recipe_parts(self) -> tuple:
        paper = any(c in CHANNELS for c in self.channels)
        unc = (self.physical, self.uncertainty) if paper else self.physical
        return (self.model, unc, {**dict(self.plant_kwargs), "combine": paper})

    def check_box(self, box: float) -> None:
        """ConfigError when sampling +-box takes a parameter outside physical values."""
        for c in self.channels:
            for sign in (-1.0, 1.0):
                if not self.delta_physical({c: sign * box}):
                    p = self._parameter(c)
                    v = p.value(sign * box) if p is not None else sign * box
                    raise ConfigError("box", box, f"takes {c} to {v:.4g} "
                                      f"{self.units[c]}, which is not physical; sample a "
                                      "smaller box")

    def critical_at_infinity(self, deltas) -> dict:
        return {"pole_distance": np.nan, "max_real_part": np.nan, "verified": None,
                "detail": "critical at infinity: not checked by re-assembly"}


def _factor(J: np.ndarray, rows=None, cols=None):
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


def _scale_of(d: np.ndarray, x0: np.ndarray, axis: int):
    """Indices where d (columns: axis 0 sums rows) is non-zero and the common factor c with
    d = c x0 there; None when d is not such a scaling."""
    mag = np.abs(d).max(axis=axis) if d.size else np.zeros(0)
    ref = np.abs(x0).max() if x0.size else 0.0
    sel = np.flatnonzero(mag > 1e-12 * max(ref, 1e-300))
    if sel.size == 0:
        return sel, 0.0
    take = (lambda a: a[:, sel]) if axis == 0 else (lambda a: a[sel])
    ds, xs = take(d), take(x0)
    c = float(np.sum(ds * xs) / np.sum(xs * xs))
    if np.abs(ds - c * xs).max() > 1e-9 * np.abs(ds).max():
        return None, None
    return sel, c


def _balance(B, C, D, nd):
    """Scale each Delta channel (u -> t u, y -> y / t; Delta = delta I is unchanged) so that
    its input column [B; D_out] and output row [C, D_in] have equal norms (outside the
    Delta-Delta block): the equilibration of :func:`_factor` leaves physical units in the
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


def physical_uncertain_plant(model, uncertainty: PhysicalUncertainty,
                             parametric: ParametricUncertainty | None = None,
                             **plant_kwargs) -> PhysicalUncertainPlant:
    """Build the plant of the module notes (called by :func:`~smartbeam.uncertain_plant`)."""
    params = uncertainty.resolve(model.spec)
    P = plant(model, **plant_kwargs)
    rb = Reassembler(model)
    meas = P.measurement
    A, Tq, Tv, Tf = second_order_realization(model, P.coordinates)
    s = held_system(P, "sys")
    n, nu, ny, nz = model.n_coords, P.nu, P.ny, P.nz
    nominal = {p.path: p.nominal for p in params}
    c0 = coefficients(model, meas)
    C2 = s.C[nz:]
    if not np.allclose(C2, c0.Cv @ Tv + c0.Cq @ Tq, rtol=0,
                       atol=1e-10 * max(np.abs(C2).max(), 1e-300)):
        raise AssumptionError("internal: the plant's measurement rows do not match the "
                              "model's coefficients")  # pragma: no cover
    segs, ranks, curv = [], {}, {}
    rows = [slice(0, n), slice(n, n + ny)]
    cols = [slice(0, n), slice(n, 2 * n), slice(2 * n, 3 * n), slice(3 * n, 3 * n + nu)]
    for prm in params:
        vals = [{**nominal, prm.path: prm.value(d)} for d in (-1.0, 0.0, 1.0)]
        dX, rel, _ = rb.derivative(prm.path, *vals, measurement=meas)
        curv[prm.path] = rel
        if not rel <= AFFINE_TOL:
            raise AssumptionError(
                f"{prm.path} does not enter the model affinely (relative curvature {rel:.3g} "
                f"over its range > {AFFINE_TOL:g}), so it has no exact LFT here (a modulus "
                "of a Timoshenko beam with patches moves its shear parameter non-linearly)")
        J = np.block([[-dX.M, -dX.D, -dX.K, dX.Ba],
                      [np.zeros((ny, n)), dX.Cv, dX.Cq, np.zeros((ny, nu))]])
        _, _, sv, _ = _factor(J, rows, cols)
        rank = int(sv.size)
        if rank == 0:
            raise ConfigError(prm.path, prm.nominal, "does not enter the plant (its derivative "
                              f"is zero with measurement = {meas!r})")
        ranks[prm.path] = rank
        if pattern(prm.path) in _COUPLING:
            moved = max(np.abs(x).max() for x in (dX.M, dX.D, dX.K))
            sin, cin = _scale_of(dX.Ba, c0.Ba, 0)
            sout, cout = _scale_of(dX.Cv + dX.Cq, c0.Cv + c0.Cq, 1)
            if moved > 0 or sin is None or sout is None or (sin.size and sout.size and not
                                                             np.isclose(cin, cout)):
                raise AssumptionError(f"internal: {prm.path} is not a pure coupling "
                                      "scaling")  # pragma: no cover
            c = cin if sin.size else cout
            group = []
            if sin.size:
                group.append(("in", sin, c))
            if sout.size:
                group.append(("gain" if prm.path == "beam.sensor_gain" else "out", sout, c))
            segs.append((prm.path, group))
        else:
            L, R, _, _ = _factor(J, rows, cols)
            segs.append((prm.path, [("J", L, R)]))
    if parametric is not None:
        Lp = balanced_factors(model)
        for c, p in zip(CHANNELS, parametric.as_tuple(), strict=True):
            if p <= 0 or Lp[c].shape[1] == 0:
                continue
            k, sq = Lp[c].shape[1], np.sqrt(p)
            L = np.vstack([-sq * Lp[c], np.zeros((ny, k))])
            R = np.zeros((k, 3 * n + nu))
            R[:, cols[CHANNELS.index(c)]] = sq * Lp[c].T
            segs.append((c, [("J", L, R)]))
            ranks[c] = k
    return _assemble(model, P, s, uncertainty, parametric, params, segs, ranks, curv,
                     (A, Tq, Tv, Tf), plant_kwargs)


def _label(path: str) -> str:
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


def _assemble(model, P, s, uncertainty, parametric, params, segs, ranks, curv, real, kw):
    A, Tq, Tv, Tf = real
    n, nu, nw, nz = model.n_coords, P.nu, P.nw, P.nz
    nx = A.shape[0]
    sizes = []
    for _, group in segs:
        sizes.append([g[1].size if g[0] != "J" else g[1].shape[1] for g in group])
    nd = int(sum(map(sum, sizes)))
    N = nx + nd + nw + nu
    eye = np.eye(N)
    Ex, Ew, Eu = eye[:nx], eye[nx + nd:nx + nd + nw], eye[nx + nd + nw:]
    placed, start = [], nx
    for (name, group), sz in zip(segs, sizes, strict=True):
        for g, k in zip(group, sz, strict=True):
            placed.append((name, g, eye[start:start + k]))
            start += k
    Ud = _multiplied(Eu, placed, "in")
    F = model.force_matrix(P.disturbance_nodes)
    f = F @ Ew[:F.shape[1]] + model.actuator_matrix @ Ud
    ysig = s.C[nz:] @ Ex
    for _, g, E in placed:
        if g[0] == "J":
            f += g[1][:n] @ E
            ysig += g[1][n:] @ E
    xdot = A @ Ex + Tf @ f
    V = np.vstack([Tv @ xdot, Tv @ Ex, Tq @ Ex, Ud])
    y1 = _multiplied(ysig, placed, "out")
    y2 = _multiplied(y1, placed, "gain")
    WU = np.vstack([Ew, Eu])
    ydelta = []
    for _, g, _E in placed:
        kind = g[0]
        if kind == "J":
            ydelta.append(g[2] @ V)
        else:
            src = {"in": Eu, "out": ysig, "gain": y1}[kind]
            rows_of = np.eye(src.shape[0])[g[1]]
            ydelta.append(np.sqrt(abs(g[2])) * rows_of @ src)
    out = np.vstack([*ydelta, s.C[:nz] @ Ex + s.D[:nz] @ WU, y2 + s.D[nz:] @ WU])
    B, C, D = _balance(xdot[:, nx:], out[:, :nx], out[:, nx:], nd)
    names = [name for name, _ in segs]
    tags = [_label(nm) for nm in names]
    ins = [f"u_{nm}[{i}]" for nm, sz in zip(tags, sizes, strict=True) for i in range(sum(sz))]
    outs = [f"y_{nm}[{i}]" for nm, sz in zip(tags, sizes, strict=True)
            for i in range(sum(sz))]
    sys = recipe(A, B, C, D,
                 inputs=ins + list(s.input_labels), outputs=outs + list(s.output_labels),
                 name="smartbeam_physical")
    return PhysicalUncertainPlant(
        sys=sys, nominal=P, uncertainty=parametric or ParametricUncertainty(),
        channels=tuple(names), blocks=tuple(RealRepeated(int(sum(sz))) for sz in sizes),
        factors=MappingProxyType({}), plant_kwargs=MappingProxyType(dict(kw)),
        physical=uncertainty, parameters=tuple(params), ranks=MappingProxyType(ranks),
        curvature=MappingProxyType(curv))
