r"""Physical parameters as uncertain real parameters: the ranges and their validation.

A :class:`PhysicalUncertainty` maps study fields, named by their dotted path as in the study
TOML and sweeps, to ranges. Each parameter :math:`\theta` becomes
:math:`\theta = \theta_0 + h\,\delta` with :math:`\delta \in [-1, 1]`, :math:`\theta_0` the
study's value (so the design model does not move) and :math:`h` the half-width. A range is a
fraction ``p`` (:math:`h = p|\theta_0|`) or a table ``{"half_width": h}`` in SI units, with an
optional ``"nominal"`` that must equal the study's value (a parameter whose study value is 0,
the tip mass, needs the table form).

Supported paths (:data:`PARAMETERS`) and how they enter the model
(:mod:`smartbeam.systems.physical_plant` builds the LFT):

=========================  ==========  =========================================================
path                       unit        enters
=========================  ==========  =========================================================
material.youngs_modulus    Pa          K (host part), affine
material.density           kg/m^3      M (host part), affine
piezo.youngs_modulus       Pa          K (layers) and the actuator/sensor coupling, affine
piezo.density              kg/m^3      M (layers), affine
piezo.d31                  m/V         actuator column and sensor row of every patch without its
                                       own d31, a factor (1 + c delta)
patches[i].d31             m/V         that patch's actuator column and sensor row
beam.sensor_gain           V/A         every sensor row (voltage measurement only)
beam.tip_mass              kg          the tip node's w entry of M, affine
patches[i].thickness       m           that patch's EI (cubic), mass (linear) and coupling
                                       arm (h + h_p)/2 (linear): a cubic in delta
=========================  ==========  =========================================================
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from ..beam.paths import spec_value, split_path
from ..beam.spec import SmartBeam
from ..errors import ConfigError

__all__ = ["PhysicalUncertainty", "Parameter", "PARAMETERS"]

#: path pattern (patch index as ``[i]``) -> (unit, lower limit kind)
PARAMETERS = MappingProxyType({
    "material.youngs_modulus": ("Pa", "positive"),
    "material.density": ("kg/m^3", "positive"),
    "piezo.youngs_modulus": ("Pa", "positive"),
    "piezo.density": ("kg/m^3", "positive"),
    "piezo.d31": ("m/V", "same-sign"),
    "patches[i].d31": ("m/V", "same-sign"),
    "beam.sensor_gain": ("V/A", "positive"),
    "beam.tip_mass": ("kg", "non-negative"),
    "patches[i].thickness": ("m", "positive"),
})
_LATER: dict = {}
_LIMIT_TEXT = {"positive": "must stay > 0", "same-sign": "must keep its sign and stay non-zero",
               "non-negative": "must stay >= 0"}


def pattern(path: str) -> str | None:
    """The :data:`PARAMETERS` key of ``path`` (``patches[3].d31`` -> ``patches[i].d31``)."""
    parts = split_path(path) if isinstance(path, str) else None
    if parts is None or len(parts) != 2:
        return None
    (t, i), (a, j) = parts
    if j is not None or (t == "patches") != (i is not None):
        return None
    return f"{t}[i].{a}" if t == "patches" else f"{t}.{a}"


@dataclass(frozen=True)
class Parameter:
    """One uncertain parameter resolved against a beam: value = nominal + half_width delta.

    Examples
    --------
    >>> p = Parameter("beam.tip_mass", 0.01, 0.01, "kg", "non-negative")
    >>> p.value(-1.0), p.physical(-1.0), p.physical(-1.5)
    (0.0, True, False)
    """

    path: str
    nominal: float
    half_width: float
    unit: str
    limit: str

    def value(self, delta: float) -> float:
        """The parameter in SI units at ``delta`` (box units)."""
        return self.nominal + self.half_width * float(delta)

    def percent(self, delta: float) -> float:
        """Change from the nominal in percent of it (nan when the nominal is 0)."""
        if self.nominal == 0:
            return float("nan")
        return 100.0 * self.half_width * float(delta) / abs(self.nominal)

    def physical(self, delta: float) -> bool:
        """Whether the value at ``delta`` is physical (see :data:`PARAMETERS`)."""
        v = self.value(delta)
        if self.limit == "positive":
            return v > 0
        if self.limit == "non-negative":
            return v >= -1e-12 * max(abs(self.nominal), self.half_width)
        return v != 0 and math.copysign(1.0, v) == math.copysign(1.0, self.nominal)


def _number(path, v, what):
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ConfigError(path, v, f"{what} must be a finite real number")
    return float(v)


def _range(path: str, r) -> tuple[float | None, float | None, float | None]:
    """(fraction, nominal, half_width) of a range as given."""
    if isinstance(r, Mapping):
        extra = set(r) - {"nominal", "half_width"}
        if extra or "half_width" not in r:
            raise ConfigError(path, dict(r), 'a range table takes "half_width" (SI units) and '
                              'optionally "nominal"')
        hw = _number(path, r["half_width"], "half_width")
        if hw <= 0:
            raise ConfigError(path, dict(r), "half_width must be > 0 (an empty range)")
        nom = None if r.get("nominal") is None else _number(path, r["nominal"], "nominal")
        return None, nom, hw
    p = _number(path, r, "the range (a fraction, 0.1 = +-10 %)")
    if p <= 0:
        raise ConfigError(path, r, "the range must be a fraction > 0 (an empty or negative "
                          "range)")
    return p, None, None


@dataclass(frozen=True)
class PhysicalUncertainty:
    """Uncertain physical parameters: ``{path: range}`` (see the module notes).

    Parameters
    ----------
    ranges : mapping
        ``{path: fraction}`` or ``{path: {"half_width": h, "nominal": v}}`` (SI units);
        ``path`` as in the study TOML, e.g. ``"piezo.d31"``, ``"patches[0].d31"``.

    Examples
    --------
    >>> import smartbeam as sb
    >>> pu = sb.PhysicalUncertainty({"piezo.d31": 0.2,
    ...                              "beam.tip_mass": {"nominal": 0.0, "half_width": 0.01}})
    >>> pu.paths
    ('piezo.d31', 'beam.tip_mass')
    >>> try:
    ...     sb.PhysicalUncertainty({"piezo.d31": 1.5}).resolve(sb.paper_beam())
    ... except sb.ConfigError as e:
    ...     print(e.field, e.value)
    piezo.d31 1.05e-10
    """

    ranges: Mapping

    def __post_init__(self):
        if not isinstance(self.ranges, Mapping) or not self.ranges:
            raise ConfigError("uncertainty.physical", self.ranges,
                              "must be a non-empty {path: range} table")
        clean = {}
        for path, r in self.ranges.items():
            pat = pattern(path)
            if pat in _LATER:
                raise ConfigError(path, r, _LATER[pat])
            if pat not in PARAMETERS:
                known = ", ".join(PARAMETERS)
                raise ConfigError(path, r, f"is not an uncertain physical parameter (one of "
                                  f"{known}; patches[i] with the patch number)")
            _range(path, r)
            clean[path] = dict(r) if isinstance(r, Mapping) else float(r)
        object.__setattr__(self, "ranges", MappingProxyType(clean))

    def __reduce__(self):          # a mapping proxy does not pickle (worker processes)
        return (type(self), ({k: dict(v) if isinstance(v, Mapping) else v
                              for k, v in self.ranges.items()},))

    @property
    def paths(self) -> tuple[str, ...]:
        return tuple(self.ranges)

    def resolve(self, spec: SmartBeam) -> tuple[Parameter, ...]:
        """The parameters on ``spec``: nominal = the spec's value, checked to stay physical
        over the whole range (else ConfigError naming the path and the offending value)."""
        out = []
        for path, r in self.ranges.items():
            unit, limit = PARAMETERS[pattern(path)]
            nominal = float(spec_value(spec, path))
            p, nom, hw = _range(path, r)
            if nom is not None and not math.isclose(nom, nominal, rel_tol=1e-12,
                                                    abs_tol=1e-300):
                raise ConfigError(path, nom, f"the nominal differs from the study's value "
                                  f"{nominal:g} {unit}: delta = 0 is the design model, so set "
                                  f"{path} = {nom:g} in the study or leave nominal out")
            if p is not None:
                if nominal == 0:
                    raise ConfigError(path, r, "the study's value is 0, so a fraction is an "
                                      'empty range: give {"half_width": ...} in ' + unit)
                hw = p * abs(nominal)
            prm = Parameter(path, nominal, hw, unit, limit)
            for d in (-1.0, 1.0):
                if not prm.physical(d):
                    given = r if p is not None else hw
                    raise ConfigError(path, prm.value(d), f"the range {given:g} gives this "
                                      f"value at delta = {d:+g}; {path} {_LIMIT_TEXT[limit]} "
                                      f"({unit})")
            out.append(prm)
        return tuple(out)
