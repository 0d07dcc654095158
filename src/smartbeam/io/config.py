"""TOML configuration of a smart beam, validated with pydantic (the config boundary).

The file mirrors the dataclasses of :mod:`smartbeam.beam.spec`::

    [beam]       length, width, thickness, n_elements, theory, boundary, rotary_inertia,
                 sensor_gain, tip_mass, tip_inertia
    [material]   youngs_modulus, density, poisson_ratio, shear_coefficient
    [piezo]      youngs_modulus, d31, density, poisson_ratio, g31, k31
    [[patches]]  start, end, width, thickness, d31     (one table per patch pair; d31
                 optional, overrides piezo.d31 for that pair)
    [damping]    kind = "rayleigh" | "modal", ratios, modes

Every table or key left out takes the paper's value (Table 1, four patch pairs at the
quarters of the beam length), so ``[beam]\\nn_elements = 16`` alone is a complete file.
Every error is a :class:`~smartbeam.errors.ConfigError` naming the dotted field path.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, ValidationError

from ..beam.paper import PAPER_TABLE_1, paper_beam
from ..beam.spec import (
    ModalDamping,
    PiezoPatch,
    RayleighDamping,
    SmartBeam,
    check_number,
)
from ..errors import ConfigError
from .tables import beam_to_dict
from .toml import dumps

__all__ = ["BeamFile", "beam_from_dict", "load_beam", "read_toml", "beam_to_dict",
           "example_toml", "validation_error"]

_STRICT = ConfigDict(extra="forbid", strict=True)


class BeamTable(BaseModel):
    model_config = _STRICT
    length: float | None = None
    width: float | None = None
    thickness: float | None = None
    n_elements: int | None = None
    theory: Literal["euler-bernoulli", "timoshenko"] | None = None
    boundary: Literal["clamped-free", "simply-supported", "clamped-clamped"] | None = None
    rotary_inertia: bool | None = None
    sensor_gain: float | None = None
    tip_mass: float | None = None
    tip_inertia: float | None = None


class MaterialTable(BaseModel):
    model_config = _STRICT
    youngs_modulus: float | None = None
    density: float | None = None
    poisson_ratio: float | None = None
    shear_coefficient: float | None = None


class PiezoTable(BaseModel):
    model_config = _STRICT
    youngs_modulus: float | None = None
    d31: float | None = None
    density: float | None = None
    poisson_ratio: float | None = None
    g31: float | None = None
    k31: float | None = None


class PatchTable(BaseModel):
    model_config = _STRICT
    start: float
    end: float
    width: float = PAPER_TABLE_1["piezo_width"]
    thickness: float = PAPER_TABLE_1["piezo_thickness"]
    d31: float | None = None


class DampingTable(BaseModel):
    model_config = _STRICT
    kind: Literal["rayleigh", "modal"] = "rayleigh"
    ratios: list[float] | None = None
    modes: list[int] | None = None
    alpha: float | None = None
    beta: float | None = None


class BeamFile(BaseModel):
    """Schema of a beam configuration file (all tables optional)."""

    model_config = _STRICT
    beam: BeamTable = BeamTable()
    material: MaterialTable = MaterialTable()
    piezo: PiezoTable = PiezoTable()
    patches: list[PatchTable] | None = None
    damping: DampingTable = DampingTable()


def _path(loc) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif str(part) in {"float", "int", "bool", "str", "list[float]", "list[int]"}:
            continue  # pydantic's union-branch markers
        elif str(part).startswith("literal["):
            continue
        else:
            out += ("." if out else "") + str(part)
    return out or "config"


def validation_error(exc: ValidationError) -> ConfigError:
    """The first pydantic error as a ConfigError naming the dotted field path."""
    err = exc.errors()[0]
    path = _path(err["loc"])
    if err["type"] == "extra_forbidden":
        return ConfigError(path, err.get("input"), "unknown key (check the spelling; "
                           "`smartbeam config --example` lists every key)")
    return ConfigError(path, err.get("input"), err["msg"])


def read_toml(path) -> dict:
    """Parse a TOML file; syntax and I/O errors become ConfigError."""
    p = Path(path)
    try:
        text = p.read_bytes()
    except OSError as e:
        raise ConfigError("config", str(path), f"cannot be read ({e.strerror})") from None
    try:
        return tomllib.loads(text.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigError("config", str(path), f"is not valid TOML: {e}") from None


def _set(d: dict) -> dict:
    return {k: v for k, v in d.items() if v is not None}


def beam_from_dict(data: dict) -> SmartBeam:
    """Build a validated :class:`~smartbeam.SmartBeam` from parsed TOML tables.

    Examples
    --------
    >>> spec = beam_from_dict({"beam": {"n_elements": 16}})
    >>> spec.n_elements, spec.length, len(spec.patches)
    (16, 1.023, 4)
    """
    try:
        f = BeamFile.model_validate(data)
    except ValidationError as e:
        raise validation_error(e) from None
    base = paper_beam()
    beam = _set(f.beam.model_dump())
    length = check_number("beam.length", beam.get("length", base.length), unit="m")
    material = dataclasses.replace(base.material, **_set(f.material.model_dump()))
    piezo = dataclasses.replace(base.piezo, **_set(f.piezo.model_dump()))
    if f.patches is None:
        patches = paper_beam(length=length).patches
    else:
        patches = tuple(_patch(i, p) for i, p in enumerate(f.patches))
    damping = _damping(f.damping)
    return dataclasses.replace(base, **beam, material=material, piezo=piezo, patches=patches,
                               damping=damping)


def _patch(i: int, table: PatchTable) -> PiezoPatch:
    try:
        return PiezoPatch(**table.model_dump())
    except ConfigError as e:
        raise ConfigError(e.field.replace("patch", f"patches[{i}]", 1), e.value,
                          e.reason) from None


def _damping(t: DampingTable):
    if t.kind == "rayleigh":
        kw = {}
        if t.ratios is not None:
            kw["ratios"] = tuple(t.ratios)
        if t.modes is not None:
            kw["modes"] = tuple(t.modes)
        if t.alpha is not None or t.beta is not None:
            kw.update(alpha=t.alpha, beta=t.beta)
        return RayleighDamping(**kw)
    if t.alpha is not None or t.beta is not None:
        raise ConfigError("damping.alpha", t.alpha, 'is only used with kind = "rayleigh"')
    if t.modes is not None:
        raise ConfigError("damping.modes", t.modes, 'is only used with kind = "rayleigh"')
    return ModalDamping(**({"ratios": tuple(t.ratios)} if t.ratios is not None else {}))


def load_beam(path) -> SmartBeam:
    """Read and validate a beam configuration file."""
    return beam_from_dict(read_toml(path))


COMMENTS = {
    "beam.length": "m (Table 1)",
    "beam.width": "m (Table 1)",
    "beam.thickness": "m (Table 1)",
    "beam.n_elements": "uniform elements; refined so patch ends are nodes",
    "beam.theory": '"euler-bernoulli" (paper) or "timoshenko"',
    "beam.boundary": '"clamped-free" (paper), "simply-supported", "clamped-clamped"',
    "beam.rotary_inertia": "Euler-Bernoulli only; Timoshenko always has it",
    "beam.sensor_gain": "V/A, current-amplifier gain G_S (assumption: not in the paper)",
    "beam.tip_mass": "kg, point mass at the free end (clamped-free only); default 0",
    "beam.tip_inertia": "kg m^2, rotary inertia of the tip mass; default 0",
    "material.youngs_modulus": "Pa (Table 1)",
    "material.density": "kg/m^3 (Table 1 prints kg/m)",
    "material.poisson_ratio": "assumption (aluminium); Timoshenko shear modulus only",
    "material.shear_coefficient": "Timoshenko shear correction, 5/6 for a rectangle",
    "piezo.youngs_modulus": "Pa (Table 1, E_S = E_A)",
    "piezo.d31": "m/V (Table 1)",
    "piezo.density": "kg/m^3, equal to the host's as the paper assumes",
    "piezo.poisson_ratio": "assumption; Timoshenko shear modulus only",
    "piezo.g31": "V m/N (Table 1; informative)",
    "piezo.k31": "(Table 1; informative)",
    "damping.kind": '"rayleigh" or "modal"',
    "damping.ratios": "assumption: 1 % (the paper gives no damping)",
    "damping.modes": "Rayleigh fit modes",
}


def example_toml() -> str:
    """The paper's configuration as TOML (what ``smartbeam config --example`` prints)."""
    header = ("smartbeam configuration: the paper's example (Stavroulakis et al., ECCOMAS 2004,\n"
              "Table 1). Every table or key may be left out; it then takes this value.\n"
              "SI units. [[patches]]: one table per collocated sensor/actuator pair; a patch\n"
              "may set d31 = -2.0e-10 (m/V) to override piezo.d31 for that pair only\n"
              "(default: piezo.d31).")
    return dumps(beam_to_dict(paper_beam()), COMMENTS, header)
