r"""Parametric uncertainty of mass, damping and stiffness as an LFT (paper Eqs. 3.10-3.17).

The true matrices are :math:`M(1 + p_M\delta_M)`, :math:`\Lambda(1 + p_\Lambda\delta_\Lambda)`,
:math:`K(1 + p_K\delta_K)` with :math:`\delta \in [-1, 1]` (Eqs. 3.10-3.12; :math:`\Lambda`
is the damping matrix, ``model.D``). Each perturbation is pulled out of the equation of motion
through a *balanced factorization* :math:`X = L_X L_X^T` built from the mass-normalized modes
:math:`\Phi` (:math:`\Phi^T M \Phi = I`, :math:`\Phi^T K \Phi = \Omega^2`):

.. math::  L_M = M\Phi, \qquad L_K = M\Phi\,\Omega, \qquad L_\Lambda = M\Phi\,R,
           \quad R R^T = \Phi^T \Lambda \Phi

(:math:`R` the symmetric square root, or the rank-revealing one when :math:`\Lambda` is
singular). With :math:`\eta = \Phi^T M q` the modal amplitudes, the channels are

.. math::  y_M = \sqrt{p_M}\,\ddot\eta,\quad y_\Lambda = \sqrt{p_\Lambda}\,R^T\dot\eta,\quad
           y_K = \sqrt{p_K}\,\Omega\eta, \qquad u = \delta\,y,

    M\ddot q + \Lambda\dot q + K q = f - \sqrt{p_M}L_M u_M - \sqrt{p_\Lambda}L_\Lambda u_\Lambda
           - \sqrt{p_K}L_K u_K,

so :math:`u_X = \delta_X y_X` reproduces :math:`p_X\delta_X X` exactly (the mass loop has the
feedthrough :math:`-p_M I` of Eq. 3.15). Each block is a real repeated scalar
:math:`\delta_X I_{r_X}` with :math:`r_X = \mathrm{rank}\,X`. The factorization is balanced:
:math:`\sqrt{p}` on each side and the same :math:`L_X` in and out, so the open-loop channel of
mode :math:`i` has gain exactly :math:`p_K` at DC (stiffness), :math:`p_\Lambda` at its
resonance (damping) and :math:`p_M` at high frequency (mass); :math:`\mu` does not depend on
the split (it is a D-scaling), the unstructured bound :math:`\bar\sigma` of Figure 18 does,
and with this choice it compares perturbations in the units of the uncertainty box.

References
----------
Zhou, Doyle & Glover, *Robust and Optimal Control* (1996), section 10.2 (pulling out the
Deltas); Skogestad & Postlethwaite (2005), section 7.7 (parametric uncertainty as LFT).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sps

from .._frozen import Frozen
from .._summary_repr import Summary, SummaryRepr
from .._threads import with_blas_threads
from ..beam.eigen import generalized_eigh
from ..beam.model import StructuralModel
from ..errors import AssumptionError, ConfigError
from ._ss import held_system, lazy_statespace, recipe
from .blocks import RealRepeated
from .lft import lft
from .plant import GeneralizedPlant, plant, second_order_realization

if TYPE_CHECKING:
    from control import StateSpace

__all__ = ["ParametricUncertainty", "UncertainPlant", "uncertain_plant", "CHANNELS"]

CHANNELS = ("mass", "damping", "stiffness")


@dataclass(frozen=True)
class ParametricUncertainty:
    """Relative uncertainty of mass, damping and stiffness (paper Eq. 3.12).

    Each value is a fraction: ``mass=0.1`` means the true mass matrix is
    :math:`M(1 + 0.1\\,\\delta_M)` for some :math:`\\delta_M \\in [-1, 1]`, i.e. within
    +-10 %. 0 means certain (the channel is left out of the LFT).

    Examples
    --------
    >>> ParametricUncertainty(mass=0.1, stiffness=0.2).as_tuple()
    (0.1, 0.0, 0.2)
    """

    mass: float = 0.0
    damping: float = 0.0
    stiffness: float = 0.0

    def __post_init__(self):
        for name in CHANNELS:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating) or not (
                    np.isfinite(v) and 0 <= v < 1):
                raise ConfigError(f"uncertainty.{name}", v, "must be a fraction in [0, 1) "
                                  "(0.1 means +-10 %; 1 or more would allow a zero or "
                                  "negative matrix inside the box)")
            object.__setattr__(self, name, float(v))

    def as_tuple(self) -> tuple[float, float, float]:
        """(p_M, p_Lambda, p_K)."""
        return (self.mass, self.damping, self.stiffness)


@lazy_statespace("sys", system="sys")
@dataclass(frozen=True, eq=False, repr=False)
class UncertainPlant(SummaryRepr, Frozen):
    """The nominal generalized plant with the perturbation channels pulled out.

    ``sys`` has inputs ``[u_Delta; w; u]`` and outputs ``[y_Delta; z; y]``, with
    ``u_Delta = Delta y_Delta`` and ``Delta = diag(delta_M I, delta_Lambda I, delta_K I)``
    (channels with zero uncertainty omitted). ``lft(up, K)`` closes the controller (positive
    feedback ``u = K y``) and gives the ``[u_Delta; w] -> [y_Delta; z]`` system.

    Attributes
    ----------
    sys : control.StateSpace
        Signals ``u_mass[i]``, ``u_damping[i]``, ``u_stiffness[i]``, ``w[i]``, ``u[i]``;
        ``y_mass[i]``, ..., ``z[i]``, ``y[i]``. Same states as ``nominal.sys``. Built on first
        access (python-control is imported then; the analyses read the arrays).
    nominal : GeneralizedPlant
    uncertainty : ParametricUncertainty
    channels : tuple of str
        Names of the channels present, in order (a subset of mass, damping, stiffness).
    blocks : tuple of RealRepeated
        The block structure of ``Delta`` (one real repeated scalar per channel).
    factors : mapping str -> ndarray
        :math:`L_X` (coords x rank) with :math:`X = L_X L_X^T`, per channel present.
    plant_kwargs : mapping
        Keyword arguments of :func:`~smartbeam.plant` (used again by :meth:`at`).
    """

    sys: StateSpace = field(repr=False)     # not built by repr
    nominal: GeneralizedPlant
    uncertainty: ParametricUncertainty
    channels: tuple
    blocks: tuple
    factors: MappingProxyType
    plant_kwargs: MappingProxyType

    @property
    def model(self) -> StructuralModel:
        return self.nominal.model

    def _summary(self) -> Summary:
        n, k = self.nominal, len(self.blocks)
        s = Summary(f"{type(self).__name__}: {self.n_delta} x {self.n_delta} Delta, {k} real "
                    f"repeated block{'s' if k != 1 else ''}; w {n.nw}, u {n.nu} -> z {n.nz}, "
                    f"y {n.ny}")
        s.text("Uncertain: " + ", ".join(self._channel_text(c) for c in self.channels)
               + "." if self.channels else "No uncertain channel.")
        for c, b in zip(self.channels, self.blocks, strict=True):
            s.row(c, f"delta I_{b.shape[0]} (real, |delta| <= 1)")
        s.row("nominal", n._safe_summary().title)
        s.row("model", f"{type(self.model).__name__}, {self.model.n_coords} coordinates")
        return s

    def _channel_text(self, name: str) -> str:
        """``mass +-10 %``: one uncertain channel."""
        return f"{name} +-{100 * getattr(self.uncertainty, name, 0.0):g} %"

    @property
    def n_delta(self) -> int:
        """Total size of Delta (number of u_Delta inputs = y_Delta outputs)."""
        return int(sum(b.n for b in self.blocks))

    @property
    def nw(self) -> int:
        return self.nominal.nw

    @property
    def nz(self) -> int:
        return self.nominal.nz

    @property
    def nu(self) -> int:
        return self.nominal.nu

    @property
    def ny(self) -> int:
        return self.nominal.ny

    # -- generic protocol of the analyses (robstab, sample_robustness) ------------------
    @property
    def parameter_names(self) -> tuple:
        """Names of every parameter reported by the analyses (all three channels)."""
        return CHANNELS

    def rebuild(self, deltas) -> GeneralizedPlant:
        """:meth:`at` from ``{channel: delta}``."""
        return self.at(*(float(deltas.get(c, 0.0)) for c in CHANNELS))

    def delta_units(self, deltas) -> dict:
        """The perturbation in the parameters' own units (box units for these channels)."""
        return {c: float(deltas.get(c, 0.0)) for c in CHANNELS}

    def delta_percent(self, deltas) -> dict:
        """Percent change of each matrix, 100 p delta."""
        p = dict(zip(CHANNELS, self.uncertainty.as_tuple(), strict=True))
        return {c: 100.0 * p[c] * float(deltas.get(c, 0.0)) for c in CHANNELS}

    def delta_physical(self, deltas, tol: float = 1e-9) -> bool:
        """Whether every factor 1 + p delta stays above ``tol``."""
        p = dict(zip(CHANNELS, self.uncertainty.as_tuple(), strict=True))
        return all(1 + p[c] * float(deltas.get(c, 0.0)) > tol for c in CHANNELS)

    def recipe_parts(self) -> tuple:
        """``(model, uncertainty, kwargs)`` with ``uncertain_plant(model, uncertainty,
        **kwargs)`` rebuilding this plant (picklable: the study's worker processes)."""
        return (self.model, self.uncertainty, dict(self.plant_kwargs))

    def check_box(self, box: float) -> None:
        """Sampling +-box is always possible here (:meth:`at` takes any factor but 0)."""

    def critical_at_infinity(self, deltas) -> dict:
        """Check of a perturbation critical at infinite frequency (mass factor 0)."""
        f = 1 + self.uncertainty.mass * float(deltas.get("mass", 0.0))
        return {"pole_distance": np.nan, "max_real_part": np.nan, "verified": bool(
            abs(f) < 1e-6), "detail": f"critical at infinity: mass factor 1 + p_M d_M = {f:.3g}"}

    def _deltas(self, delta_mass, delta_damping, delta_stiffness) -> dict[str, float]:
        out = {}
        for name, d in zip(CHANNELS, (delta_mass, delta_damping, delta_stiffness),
                           strict=True):
            if isinstance(d, bool) or not isinstance(d, int | float | np.floating) or not (
                    np.isfinite(d)):
                raise ConfigError(f"delta_{name}", d, "must be a finite real number "
                                  "(1 = the edge of the uncertainty box)")
            out[name] = float(d)
        return out

    def delta_matrix(self, delta_mass=0.0, delta_damping=0.0, delta_stiffness=0.0
                     ) -> np.ndarray:
        """:math:`\\Delta = \\mathrm{diag}(\\delta_X I_{r_X})` over the channels present."""
        d = self._deltas(delta_mass, delta_damping, delta_stiffness)
        return np.diag(np.concatenate([np.full(b.n, d[c])
                                       for c, b in zip(self.channels, self.blocks,
                                                       strict=True)]))

    def lft_at(self, delta_mass=0.0, delta_damping=0.0, delta_stiffness=0.0) -> StateSpace:
        """The perturbed plant by closing the upper LFT with :meth:`delta_matrix`.

        Returns a ``control.StateSpace`` with inputs ``[w; u]`` and outputs ``[z; y]`` in the
        nominal plant's states.
        """
        d = self._deltas(delta_mass, delta_damping, delta_stiffness)
        if "mass" in self.channels and 1 + self.uncertainty.mass * d["mass"] == 0:
            raise AssumptionError("delta_mass = -1/p_M makes the mass matrix zero")
        return lft(self, self.delta_matrix(**{f"delta_{k}": v for k, v in d.items()}),
                   kind="upper")

    def at(self, delta_mass=0.0, delta_damping=0.0, delta_stiffness=0.0) -> GeneralizedPlant:
        """The perturbed plant built directly from the scaled matrices.

        :math:`M(1 + p_M\\delta_M)`, :math:`\\Lambda(1 + p_\\Lambda\\delta_\\Lambda)` and
        :math:`K(1 + p_K\\delta_K)` are assembled into a new model and passed to
        :func:`~smartbeam.plant` with the same options. Values outside the box are allowed;
        when a mass or stiffness factor is <= 0 (not physical) the plant is built in
        physical coordinates, since modal coordinates need positive-definite M and K.
        """
        d = self._deltas(delta_mass, delta_damping, delta_stiffness)
        f = {c: 1.0 + p * d[c] for c, p in zip(CHANNELS, self.uncertainty.as_tuple(),
                                                strict=True)}
        if f["mass"] == 0:
            raise AssumptionError("delta_mass = -1/p_M makes the mass matrix zero")
        m = self.model
        perturbed = replace(m, M=m.M * f["mass"], D=m.D * f["damping"],
                            K=m.K * f["stiffness"], _eig_cache={})
        kw = dict(self.plant_kwargs)
        if f["mass"] < 0 or f["stiffness"] <= 0:
            kw["coordinates"] = "physical"
        return plant(perturbed, **kw)


def _dense(X) -> np.ndarray:
    return X.toarray() if sps.issparse(X) else np.asarray(X, dtype=float)


def _damping_root(Dm: np.ndarray) -> np.ndarray:
    """R with R R^T = Dm: symmetric square root, or rank-revealing when Dm is singular."""
    Dm = 0.5 * (Dm + Dm.T)
    s, U = np.linalg.eigh(Dm)
    top = max(float(np.abs(s).max()), np.finfo(float).tiny)
    tol = 100 * Dm.shape[0] * np.finfo(float).eps * top
    if s.min() < -tol:
        raise AssumptionError(
            f"the damping matrix is indefinite (modal eigenvalue {s.min():.3g}): damping must "
            "dissipate energy for a +-p damping uncertainty to make sense")
    keep = s > tol
    R = U[:, keep] * np.sqrt(s[keep])
    return R @ U[:, keep].T if keep.all() else R


def balanced_factors(model: StructuralModel) -> dict[str, np.ndarray]:
    """:math:`L_M, L_\\Lambda, L_K` (coords x rank) of the module notes."""
    n = model.n_coords
    M, D = _dense(model.M), _dense(model.D)
    lam, phi = generalized_eigh(model.K, model.M, n)
    if np.any(lam <= 0):
        raise AssumptionError("the stiffness matrix is not positive definite (rigid-body or "
                              "mechanism modes); the stiffness uncertainty needs K > 0")
    MPhi = M @ phi
    R = _damping_root(phi.T @ D @ phi)
    return {"mass": MPhi, "damping": MPhi @ R, "stiffness": MPhi * np.sqrt(lam)}


def _channel_rows(name, L, Tq, Tv, A, Tf):
    """(C, acceleration?) of y_X / sqrt(p_X): L^T q'' (mass), L^T q' (damping), L^T q."""
    if name == "mass":
        return L.T @ Tv @ A, L.T @ Tv @ Tf
    if name == "damping":
        return L.T @ Tv, None
    return L.T @ Tq, None


def _dispatch(model, uncertainty, combine, plant_kwargs):
    """The physical (or combined) plant, or None for a ParametricUncertainty alone."""
    from .physical import PhysicalUncertainty
    from .physical_plant import physical_uncertain_plant

    if isinstance(uncertainty, PhysicalUncertainty):
        return physical_uncertain_plant(model, uncertainty, None, **plant_kwargs)
    if isinstance(uncertainty, tuple | list):
        kinds = {type(u).__name__: u for u in uncertainty}
        phys, par = kinds.get("PhysicalUncertainty"), kinds.get("ParametricUncertainty")
        if len(uncertainty) != 2 or phys is None or par is None:
            raise ConfigError("uncertainty", tuple(kinds), "must be a ParametricUncertainty, "
                              "a PhysicalUncertainty, or one of each (with combine=True)")
        if not combine:
            raise ConfigError("uncertainty", "both kinds", "the paper's mass/damping/stiffness "
                              "and physical parameters overlap (the moduli and stiffness "
                              "perturb the same matrix): use one kind, or pass combine=True "
                              "to take both at once")
        return physical_uncertain_plant(model, phys, par, **plant_kwargs)
    return None


@with_blas_threads
def uncertain_plant(model: StructuralModel, uncertainty: ParametricUncertainty,
                    *, combine: bool = False, **plant_kwargs) -> UncertainPlant:
    r"""The smart beam's plant with mass, damping and stiffness uncertainty pulled out.

    Parameters
    ----------
    model : StructuralModel
        The design model (small: the factorization uses all of its modes).
    uncertainty : ParametricUncertainty, PhysicalUncertainty or a pair of both
        Fractions :math:`p_M, p_\Lambda, p_K` (channels with 0 are omitted), or physical
        parameters (a :class:`~smartbeam.systems.physical_plant.PhysicalUncertainPlant` is
        returned; see :mod:`smartbeam.systems.physical_plant`).
    combine : bool
        Required to take both kinds at once (they overlap); else a ConfigError.
    **plant_kwargs
        Passed to :func:`~smartbeam.plant` (disturbance_nodes, measurement, ...).

    Returns
    -------
    UncertainPlant
        Inputs ``[u_Delta; w; u]``, outputs ``[y_Delta; z; y]`` (paper Eqs. 3.14-3.15 with
        the balanced factorization of the module notes); ``u_Delta = Delta y_Delta``.

    Examples
    --------
    >>> import numpy as np, smartbeam as sb
    >>> model = sb.assemble(sb.paper_beam())
    >>> up = sb.uncertain_plant(model, sb.ParametricUncertainty(0.1, 0.2, 0.1))
    >>> [b.n for b in up.blocks], up.sys.ninputs, up.sys.noutputs
    ([8, 8, 8], 36, 36)
    >>> g1 = sb.freqresp(up.at(0.5, -1.0, 0.3), [20.0])
    >>> g2 = sb.freqresp(up.lft_at(0.5, -1.0, 0.3), [20.0])
    >>> bool(np.abs(g1 - g2).max() <= 1e-10 * np.abs(g1).max())
    True

    References
    ----------
    Stavroulakis et al., ECCOMAS 2004, Eqs. 3.10-3.17; Zhou, Doyle & Glover (1996), 10.2.
    """
    other = _dispatch(model, uncertainty, combine, plant_kwargs)
    if other is not None:
        return other
    if not isinstance(uncertainty, ParametricUncertainty):
        raise ConfigError("uncertainty", type(uncertainty).__name__,
                          "must be a ParametricUncertainty or a PhysicalUncertainty")
    P = plant(model, **plant_kwargs)
    A, Tq, Tv, Tf = second_order_realization(model, P.coordinates)
    s = held_system(P, "sys")
    Fin = np.hstack([model.force_matrix(P.disturbance_nodes),
                     np.zeros((model.n_coords, P.nw - P.n_disturbance)),
                     model.actuator_matrix])
    scale = max(1.0, float(np.abs(s.A).max()))
    if not (np.allclose(A, s.A, rtol=0, atol=1e-12 * scale)
            and np.allclose(Tf @ Fin, s.B, rtol=1e-12, atol=1e-12 * np.abs(s.B).max())):
        raise AssumptionError("internal: the plant's realization does not match "
                              "second_order_realization")  # pragma: no cover
    L = balanced_factors(model)
    names = [c for c, p in zip(CHANNELS, uncertainty.as_tuple(), strict=True)
             if p > 0 and L[c].shape[1] > 0]
    sq = {c: np.sqrt(getattr(uncertainty, c)) for c in names}
    Fdelta = (np.hstack([-sq[c] * L[c] for c in names]) if names
              else np.zeros((model.n_coords, 0)))
    Cd, Dd = [], []
    for c in names:
        C, acc = _channel_rows(c, L[c], Tq, Tv, A, Tf)
        Cd.append(sq[c] * C)
        Dd.append(sq[c] * acc @ np.hstack([Fdelta, Fin]) if acc is not None
                  else np.zeros((C.shape[0], Fdelta.shape[1] + Fin.shape[1])))
    nd = Fdelta.shape[1]
    Cd = np.vstack(Cd) if Cd else np.zeros((0, A.shape[0]))
    Dd = np.vstack(Dd) if Dd else np.zeros((0, nd + Fin.shape[1]))
    B = np.hstack([Tf @ Fdelta, s.B])
    C = np.vstack([Cd, s.C])
    D = np.vstack([Dd, np.hstack([np.zeros((s.D.shape[0], nd)), s.D])])
    sizes = [L[c].shape[1] for c in names]
    ins = [f"u_{c}[{i}]" for c, k in zip(names, sizes, strict=True) for i in range(k)]
    outs = [f"y_{c}[{i}]" for c, k in zip(names, sizes, strict=True) for i in range(k)]
    sys = recipe(A, B, C, D, inputs=ins + list(s.input_labels),
                 outputs=outs + list(s.output_labels), name="smartbeam_uncertain")
    factors = {c: np.array(L[c]) for c in names}
    return UncertainPlant(sys=sys, nominal=P, uncertainty=uncertainty, channels=tuple(names),
                          blocks=tuple(RealRepeated(k) for k in sizes),
                          factors=MappingProxyType(factors),
                          plant_kwargs=MappingProxyType(dict(plant_kwargs)))
