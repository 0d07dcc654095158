"""Beam specification: materials, piezoelectric patches, damping and the beam itself.

All quantities are SI (m, kg, N, Pa, V, C, A, s). Every dataclass is frozen and validated on
construction; a bad value raises :class:`~smartbeam.errors.ConfigError` naming the field as it
appears in a configuration file (``beam.thickness``, ``patches[1].end``, ...).
``dataclasses.replace`` works on all of them and re-validates.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Literal

from ..errors import ConfigError

__all__ = [
    "Material",
    "PiezoMaterial",
    "PiezoPatch",
    "RayleighDamping",
    "ModalDamping",
    "SmartBeam",
    "THEORIES",
    "BOUNDARIES",
]

THEORIES = ("euler-bernoulli", "timoshenko")
BOUNDARIES = ("clamped-free", "simply-supported", "clamped-clamped")
#: most elements of a mesh (the design, truth and convergence models of a study)
MAX_ELEMENTS = 200_000


def check_number(path: str, value, *, positive=True, allow_zero=False, unit="") -> float:
    """Validate a real scalar; return it as float."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(path, value, "must be a real number" + (f" ({unit})" if unit else ""))
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(path, value, "must be finite")
    if positive and (v < 0 or (v == 0 and not allow_zero)):
        cmp = ">= 0" if allow_zero else "> 0"
        raise ConfigError(path, value, f"must be {cmp}" + (f" ({unit})" if unit else ""))
    return v


@dataclass(frozen=True)
class Material:
    """Isotropic elastic host material.

    Parameters
    ----------
    youngs_modulus : float
        E in Pa.
    density : float
        rho in kg/m^3.
    poisson_ratio : float
        nu, used for the shear modulus G = E / (2 (1 + nu)) of the Timoshenko theory.
    shear_coefficient : float
        Timoshenko shear correction factor kappa (5/6 for a rectangle).

    Examples
    --------
    >>> Material(youngs_modulus=6.94e10, density=2712.6).shear_modulus
    26090225563.909775
    """

    youngs_modulus: float
    density: float
    poisson_ratio: float = 0.33
    shear_coefficient: float = 5 / 6

    _table = "material"

    def __post_init__(self):
        t = self._table
        check_number(f"{t}.youngs_modulus", self.youngs_modulus, unit="Pa")
        check_number(f"{t}.density", self.density, unit="kg/m^3")
        nu = check_number(f"{t}.poisson_ratio", self.poisson_ratio, positive=False)
        if not -1.0 < nu < 0.5:
            raise ConfigError(f"{t}.poisson_ratio", self.poisson_ratio, "must be in (-1, 0.5)")
        k = check_number(f"{t}.shear_coefficient", self.shear_coefficient)
        if k > 1.0:
            raise ConfigError(f"{t}.shear_coefficient", self.shear_coefficient,
                              "must be in (0, 1]")

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) in Pa."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


def check_d31(path: str, value) -> float:
    """Validate a piezoelectric charge constant d31 (m/V): finite, non-zero, plausible."""
    d = check_number(path, value, positive=False, unit="m/V")
    if d == 0.0:
        raise ConfigError(path, value, "must be non-zero (m/V)")
    if abs(d) > 1e-8:
        raise ConfigError(path, value, "is implausibly large: piezo d31 is of order 1e-10 m/V")
    return d


@dataclass(frozen=True)
class PiezoMaterial:
    """Piezoelectric layer material (poled through the thickness, 31-mode).

    Parameters
    ----------
    youngs_modulus : float
        E_p = Q11 in Pa.
    d31 : float
        Piezoelectric charge constant in m/V (C/N); negative for PZT.
    density : float
        kg/m^3. The paper assumes it equals the host's.
    poisson_ratio : float
        For the layer's shear modulus (Timoshenko).
    g31, k31 : float, optional
        Voltage constant (V m/N) and coupling coefficient; informative only (Table 1), they do
        not enter the model because the sensor is read as charge/current.
    """

    youngs_modulus: float
    d31: float
    density: float
    poisson_ratio: float = 0.3
    g31: float | None = None
    k31: float | None = None

    def __post_init__(self):
        check_number("piezo.youngs_modulus", self.youngs_modulus, unit="Pa")
        check_d31("piezo.d31", self.d31)
        check_number("piezo.density", self.density, unit="kg/m^3")
        nu = check_number("piezo.poisson_ratio", self.poisson_ratio, positive=False)
        if not -1.0 < nu < 0.5:
            raise ConfigError("piezo.poisson_ratio", self.poisson_ratio, "must be in (-1, 0.5)")
        for name in ("g31", "k31"):
            v = getattr(self, name)
            if v is not None:
                check_number(f"piezo.{name}", v, positive=False)

    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


@dataclass(frozen=True)
class PiezoPatch:
    """A collocated sensor/actuator pair bonded over ``[start, end]`` (m from the root).

    The sensor layer is on the top surface, the actuator layer on the bottom (paper, Fig. 1);
    both layers have the given ``width`` and ``thickness``. ``d31`` (m/V) overrides the piezo
    material's d31 for this pair only (actuator and sensor layer); ``None`` uses the material's.
    """

    start: float
    end: float
    width: float
    thickness: float
    d31: float | None = None

    def __post_init__(self):
        self.validate("patch")

    def validate(self, path: str) -> None:
        check_number(f"{path}.start", self.start, allow_zero=True, unit="m")
        check_number(f"{path}.end", self.end, unit="m")
        check_number(f"{path}.width", self.width, unit="m")
        check_number(f"{path}.thickness", self.thickness, unit="m")
        if self.end <= self.start:
            raise ConfigError(f"{path}.end", self.end, f"must be > start = {self.start} (m)")
        if self.d31 is not None:
            check_d31(f"{path}.d31", self.d31)

    @property
    def length(self) -> float:
        return self.end - self.start


@dataclass(frozen=True)
class RayleighDamping:
    """Rayleigh damping D = alpha M + beta K fitted to two modal damping ratios.

    The paper gives no damping; the default (1 % on modes 1 and 2) is a documented assumption
    typical of a bare aluminium cantilever. ``alpha`` (1/s) and ``beta`` (s) give the
    coefficients directly instead (both or neither; ``ratios`` and ``modes`` are then not
    used): a model re-assembled with other masses or stiffnesses keeps the same coefficients
    (the damping rule of :class:`~smartbeam.PhysicalUncertainty`).

    Examples
    --------
    >>> RayleighDamping(alpha=0.5, beta=1e-5).direct
    True
    """

    ratios: tuple[float, float] = (0.01, 0.01)
    modes: tuple[int, int] = (1, 2)
    alpha: float | None = None
    beta: float | None = None

    @property
    def direct(self) -> bool:
        """Whether the coefficients are given directly (``alpha`` and ``beta``)."""
        return self.alpha is not None

    def __post_init__(self):
        if (self.alpha is None) != (self.beta is None):
            raise ConfigError("damping.alpha" if self.alpha is None else "damping.beta", None,
                              "give both damping.alpha and damping.beta, or neither")
        if self.alpha is not None:
            object.__setattr__(self, "alpha", check_number("damping.alpha", self.alpha,
                                                           allow_zero=True, unit="1/s"))
            object.__setattr__(self, "beta", check_number("damping.beta", self.beta,
                                                          allow_zero=True, unit="s"))
        if len(self.ratios) != 2 or len(self.modes) != 2:
            raise ConfigError("damping", (self.ratios, self.modes),
                              "Rayleigh damping needs two ratios and two mode numbers")
        for i, z in enumerate(self.ratios):
            check_number(f"damping.ratios[{i}]", z, allow_zero=True)
        for i, m in enumerate(self.modes):
            if isinstance(m, bool) or not isinstance(m, int) or m < 1:
                raise ConfigError(f"damping.modes[{i}]", m, "must be a mode number >= 1")
        if self.modes[0] == self.modes[1]:
            raise ConfigError("damping.modes", self.modes, "must be two different modes")
        object.__setattr__(self, "ratios", tuple(float(z) for z in self.ratios))
        object.__setattr__(self, "modes", tuple(self.modes))


@dataclass(frozen=True)
class ModalDamping:
    """Modal damping: ratio ``ratios[i]`` on mode i+1; the last ratio applies to all higher
    modes. D = M Phi diag(2 zeta_i omega_i) Phi^T M with mass-normalized modes Phi."""

    ratios: tuple[float, ...] = (0.01,)

    def __post_init__(self):
        if len(self.ratios) == 0:
            raise ConfigError("damping.ratios", self.ratios, "must hold at least one ratio")
        for i, z in enumerate(self.ratios):
            check_number(f"damping.ratios[{i}]", z, allow_zero=True)
        object.__setattr__(self, "ratios", tuple(float(z) for z in self.ratios))


@dataclass(frozen=True)
class SmartBeam:
    """A beam with bonded collocated piezoelectric sensor/actuator pairs.

    Parameters
    ----------
    length, width, thickness : float
        Host beam L, b, h in m.
    material : Material
        Host material.
    piezo : PiezoMaterial, optional
        Material of the patch layers; required when ``patches`` is not empty.
    patches : tuple of PiezoPatch
        Non-overlapping, inside ``[0, length]``.
    n_elements : int
        Number of uniform elements; the mesh is refined so that every patch end is a node.
    theory : {"euler-bernoulli", "timoshenko"}
    boundary : {"clamped-free", "simply-supported", "clamped-clamped"}
    damping : RayleighDamping or ModalDamping
    sensor_gain : float
        G_S of the current amplifier, V/A (Eq. 2.8): sensor voltage = G_S dq/dt.
    rotary_inertia : bool
        Add rotary inertia to the Euler-Bernoulli mass matrix (Rayleigh beam). The Timoshenko
        theory always includes it.
    tip_mass : float
        Point mass in kg at the tip, the node at x = length (clamped-free beams only: another
        boundary with a non-zero tip mass or inertia is refused). Added to the w DOF of the tip
        node in the global mass matrix.
    tip_inertia : float
        Rotary inertia in kg m^2 of that point mass, added to the theta DOF of the tip node.

    Examples
    --------
    >>> import smartbeam as sb
    >>> spec = sb.paper_beam()
    >>> spec.n_elements, len(spec.patches), spec.theory
    (4, 4, 'euler-bernoulli')
    """

    length: float
    width: float
    thickness: float
    material: Material
    piezo: PiezoMaterial | None = None
    patches: tuple[PiezoPatch, ...] = ()
    n_elements: int = 4
    theory: Literal["euler-bernoulli", "timoshenko"] = "euler-bernoulli"
    boundary: Literal["clamped-free", "simply-supported", "clamped-clamped"] = "clamped-free"
    damping: RayleighDamping | ModalDamping = field(default_factory=RayleighDamping)
    sensor_gain: float = 1.0e4
    rotary_inertia: bool = False
    tip_mass: float = 0.0
    tip_inertia: float = 0.0

    def __post_init__(self):
        L = check_number("beam.length", self.length, unit="m")
        check_number("beam.width", self.width, unit="m")
        h = check_number("beam.thickness", self.thickness, unit="m")
        if h >= L:
            raise ConfigError("beam.thickness", self.thickness,
                              f"must be smaller than beam.length = {L} (m)")
        if L > 50.0:
            raise ConfigError("beam.length", self.length,
                              "is implausibly long for a smart beam; lengths are in metres "
                              "(was it given in millimetres?)")
        if not isinstance(self.material, Material):
            raise ConfigError("material", self.material, "must be a Material")
        n = self.n_elements
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError("beam.n_elements", n, "must be an integer >= 1")
        if n > MAX_ELEMENTS:
            raise ConfigError("beam.n_elements", n, f"is too large (at most {MAX_ELEMENTS})")
        if self.theory not in THEORIES:
            raise ConfigError("beam.theory", self.theory, f"must be one of {THEORIES}")
        if self.boundary not in BOUNDARIES:
            raise ConfigError("beam.boundary", self.boundary, f"must be one of {BOUNDARIES}")
        if not isinstance(self.damping, RayleighDamping | ModalDamping):
            raise ConfigError("damping", self.damping, "must be RayleighDamping or ModalDamping")
        check_number("beam.sensor_gain", self.sensor_gain, unit="V/A")
        if not isinstance(self.rotary_inertia, bool):
            raise ConfigError("beam.rotary_inertia", self.rotary_inertia, "must be true or false")
        for name in ("tip_mass", "tip_inertia"):
            v = check_number(f"beam.{name}", getattr(self, name), allow_zero=True,
                             unit="kg" if name == "tip_mass" else "kg m^2")
            if v != 0.0 and self.boundary != "clamped-free":
                raise ConfigError(f"beam.{name}", getattr(self, name),
                                  "must be 0 unless beam.boundary = \"clamped-free\" (the tip "
                                  f"is the free end; here the beam is {self.boundary})")
        object.__setattr__(self, "patches", tuple(self.patches))
        self._validate_patches()
        if self.theory == "euler-bernoulli" and L / h < 10.0:
            warnings.warn(f"beam.length / beam.thickness = {L / h:.3g} < 10: the beam is thick "
                          "and Euler-Bernoulli theory overestimates its frequencies; consider "
                          'theory = "timoshenko"', UserWarning, stacklevel=3)

    def _validate_patches(self) -> None:
        if self.patches and not isinstance(self.piezo, PiezoMaterial):
            raise ConfigError("piezo", self.piezo, "a PiezoMaterial is required with patches")
        if self.piezo is not None and not isinstance(self.piezo, PiezoMaterial):
            raise ConfigError("piezo", self.piezo, "must be a PiezoMaterial or None")
        tol = 1e-12 * self.length
        for i, p in enumerate(self.patches):
            if not isinstance(p, PiezoPatch):
                raise ConfigError(f"patches[{i}]", p, "must be a PiezoPatch")
            p.validate(f"patches[{i}]")
            if p.end > self.length + tol:
                raise ConfigError(f"patches[{i}].end", p.end,
                                  f"lies outside the beam (length {self.length} m)")
        order = sorted(range(len(self.patches)), key=lambda i: self.patches[i].start)
        for a, b in zip(order, order[1:], strict=False):
            if self.patches[b].start < self.patches[a].end - tol:
                raise ConfigError(f"patches[{b}].start", self.patches[b].start,
                                  f"overlaps patches[{a}] ({self.patches[a].start} to "
                                  f"{self.patches[a].end} m)")

    @property
    def n_patches(self) -> int:
        return len(self.patches)
