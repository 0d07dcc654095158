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
from .physical_lft import RANK_TOL, factor, horner, interconnect, label
from .physical_model import AFFINE_TOL, Reassembler, coefficients
from .plant import GeneralizedPlant, plant, second_order_realization
from .uncertain import CHANNELS, ParametricUncertainty, UncertainPlant, balanced_factors

__all__ = ["PhysicalUncertainPlant", "physical_uncertain_plant", "RANK_TOL"]

_COUPLING = ("piezo.d31", "patches[i].d31", "beam.sensor_gain")


@dataclass(frozen=True, eq=False, repr=False)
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

    def _channel_text(self, name: str) -> str:
        prm = self._parameter(name)
        if prm is None:
            return super()._channel_text(name)
        return f"{name} {prm.nominal:.4g} +- {prm.half_width:.4g} {prm.unit}".rstrip()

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


_POLYNOMIAL = {"patches[i].thickness": 3}
#: parameters that multiply a layer thickness's polynomial (E_p h_p^3, rho_p h_p): their joint
#: LFT would need the products' cross terms, which the separate blocks do not carry
_TIMES_THICKNESS = ("piezo.youngs_modulus", "piezo.density")


def _check_products(paths) -> None:
    thick = [p for p in paths if pattern(p) == "patches[i].thickness"]
    other = [p for p in paths if p in _TIMES_THICKNESS]
    if thick and other:
        raise ConfigError(thick[0], other[0], f"{thick[0]} and {other[0]} multiply in the "
                          "layer's stiffness or mass, and their cross terms are not in the "
                          "LFT: uncertain together they are not supported (take one of them)")
#: the polynomial's coefficients are fitted at these deltas (and delta = 0)
_NODES = (-1.0, -0.5, 0.5, 1.0)


def _polynomial_channels(rb, prm, nominal, meas, n, ny, nu):
    """[J_1, ..., J_k] of a parameter entering as a polynomial of degree k in delta, and the
    relative residual of the fit (checked: the polynomial is exact to round-off)."""
    deg = _POLYNOMIAL[pattern(prm.path)]
    c0 = coefficients(rb.model_at({**nominal}), meas)
    cs = [coefficients(rb.model_at({**nominal, prm.path: prm.value(d)}), meas) for d in _NODES]
    V = np.array([[d**k for k in range(1, deg + 1)] for d in _NODES])
    coef, rel = [], 0.0
    for part in range(6):
        x0 = c0.parts()[part]
        Y = np.stack([c.parts()[part] - x0 for c in cs]).reshape(len(_NODES), -1)
        X = np.linalg.lstsq(V, Y, rcond=None)[0]
        ref = float(np.abs(X).max()) + 1e-13 * float(np.abs(x0).max()) if Y.size else 0.0
        if ref > 0:
            rel = max(rel, float(np.abs(V @ X - Y).max()) / ref)
        coef.append(X.reshape((deg,) + x0.shape))
    if not rel <= AFFINE_TOL:
        raise AssumptionError(
            f"{prm.path} is not a polynomial of degree {deg} in the model (relative residual "
            f"{rel:.3g} > {AFFINE_TOL:g}); a Timoshenko beam's shear parameter makes it "
            "rational")
    Js = []
    for k in range(deg):
        dM, dD, dK, dBa, dCv, dCq = (c[k] for c in coef)
        Js.append(np.block([[-dM, -dD, -dK, dBa],
                            [np.zeros((ny, n)), dCv, dCq, np.zeros((ny, nu))]]))
    return Js, rel


def physical_uncertain_plant(model, uncertainty: PhysicalUncertainty,
                             parametric: ParametricUncertainty | None = None,
                             **plant_kwargs) -> PhysicalUncertainPlant:
    """Build the plant of the module notes (called by :func:`~smartbeam.uncertain_plant`)."""
    params = uncertainty.resolve(model.spec)
    _check_products(uncertainty.paths)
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
        if pattern(prm.path) in _POLYNOMIAL:
            Js, rel = _polynomial_channels(rb, prm, nominal, meas, n, ny, nu)
            curv[prm.path] = rel
            group = horner(Js)
            ranks[prm.path] = int(sum(g[2].shape[0] for g in group))
            segs.append((prm.path, group))
            continue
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
        _, _, sv, _ = factor(J, rows, cols)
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
            L, R, _, _ = factor(J, rows, cols)
            segs.append((prm.path, [("J", L, R, [], 1)]))
    if parametric is not None:
        Lp = balanced_factors(model)
        for c, p in zip(CHANNELS, parametric.as_tuple(), strict=True):
            if p <= 0 or Lp[c].shape[1] == 0:
                continue
            k, sq = Lp[c].shape[1], np.sqrt(p)
            L = np.vstack([-sq * Lp[c], np.zeros((ny, k))])
            R = np.zeros((k, 3 * n + nu))
            R[:, cols[CHANNELS.index(c)]] = sq * Lp[c].T
            segs.append((c, [("J", L, R, [], 1)]))
            ranks[c] = k
    return _assemble(model, P, s, uncertainty, parametric, params, segs, ranks, curv,
                     (A, Tq, Tv, Tf), plant_kwargs)


def _assemble(model, P, s, uncertainty, parametric, params, segs, ranks, curv, real, kw):
    A, B, C, D, sizes = interconnect(model, P, s, segs, real)
    names = [name for name, _ in segs]
    tags = [label(nm) for nm in names]
    ins = [f"u_{nm}[{i}]" for nm, sz in zip(tags, sizes, strict=True) for i in range(sum(sz))]
    outs = [f"y_{nm}[{i}]" for nm, sz in zip(tags, sizes, strict=True)
            for i in range(sum(sz))]
    sys = recipe(A, B, C, D, inputs=ins + list(s.input_labels),
                 outputs=outs + list(s.output_labels), name="smartbeam_physical")
    return PhysicalUncertainPlant(
        sys=sys, nominal=P, uncertainty=parametric or ParametricUncertainty(),
        channels=tuple(names), blocks=tuple(RealRepeated(int(sum(sz))) for sz in sizes),
        factors=MappingProxyType({}), plant_kwargs=MappingProxyType(dict(kw)),
        physical=uncertainty, parameters=tuple(params), ranks=MappingProxyType(ranks),
        curvature=MappingProxyType(curv))
