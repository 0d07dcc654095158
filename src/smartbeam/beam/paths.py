"""Dotted paths of study fields (``material.youngs_modulus``, ``patches[2].d31``) on a spec.

One grammar serves the study TOML, sweeps (:mod:`smartbeam.sweep.spec`, which edits TOML
tables with it) and physical uncertainty (:class:`~smartbeam.PhysicalUncertainty`, which reads
and sets values of a :class:`~smartbeam.SmartBeam` with it): segments ``name`` or
``name[index]`` joined by dots. The tables of a beam map onto the spec as ``beam`` -> the
:class:`~smartbeam.SmartBeam` itself, ``material`` -> ``spec.material``, ``piezo`` ->
``spec.piezo``, ``patches[i]`` -> ``spec.patches[i]``, ``damping`` -> ``spec.damping``.
"""

from __future__ import annotations

import re
from dataclasses import replace

from ..errors import NO_VALUE, ConfigError
from .spec import SmartBeam

__all__ = ["split_path", "spec_value", "with_values"]

_SEGMENT = re.compile(r"^([A-Za-z0-9_-]+)(?:\[(\d+)\])?$")
_TABLES = ("beam", "material", "piezo", "patches", "damping")


def split_path(path: str):
    """``[(name, index or None), ...]`` of a dotted path, or None if it is malformed.

    Examples
    --------
    >>> split_path("patches[2].d31")
    [('patches', 2), ('d31', None)]
    >>> split_path("beam..x") is None
    True
    """
    parts = []
    for seg in path.split("."):
        m = _SEGMENT.match(seg)
        if m is None:
            return None
        parts.append((m.group(1), None if m.group(2) is None else int(m.group(2))))
    return parts


def _target(spec: SmartBeam, path: str):
    """(owner object, attribute name, patch index or None) of a two-segment spec path."""
    parts = split_path(path) if isinstance(path, str) else None
    if parts is None or len(parts) != 2 or parts[0][0] not in _TABLES or parts[1][1] is not None:
        raise ConfigError(path, NO_VALUE, "is not a dotted path of a beam field (e.g. "
                          "material.youngs_modulus, patches[0].d31)")
    (table, index), (attr, _) = parts
    if (table == "patches") != (index is not None):
        raise ConfigError(path, NO_VALUE, "only patches take an index, as in patches[0].d31")
    if table == "beam":
        owner = spec
    elif table == "patches":
        if index >= spec.n_patches:
            raise ConfigError(path, NO_VALUE, f"the beam has {spec.n_patches} patch(es), "
                              f"patches[0] to patches[{spec.n_patches - 1}]")
        owner = spec.patches[index]
    else:
        owner = getattr(spec, table)
        if owner is None:
            raise ConfigError(path, NO_VALUE, f"the beam has no {table} table")
    if attr.startswith("_") or attr not in getattr(type(owner), "__dataclass_fields__", {}):
        raise ConfigError(path, NO_VALUE, f"{table} has no field {attr!r}")
    return owner, attr, index


def spec_value(spec: SmartBeam, path: str):
    """The value of ``path`` in ``spec`` (a patch's ``d31`` of None reads as the material's).

    Examples
    --------
    >>> import smartbeam as sb
    >>> spec = sb.paper_beam()
    >>> spec_value(spec, "patches[1].d31") == spec_value(spec, "piezo.d31")
    True
    """
    owner, attr, index = _target(spec, path)
    v = getattr(owner, attr)
    if index is not None and attr == "d31" and v is None:
        return spec.piezo.d31
    return v


def with_values(spec: SmartBeam, values: dict) -> SmartBeam:
    """A copy of ``spec`` with ``{path: value}`` set (re-validated by the dataclasses).

    Examples
    --------
    >>> import smartbeam as sb
    >>> s = with_values(sb.paper_beam(), {"beam.tip_mass": 0.01, "patches[0].d31": -2e-10})
    >>> s.tip_mass, s.patches[0].d31, s.patches[1].d31
    (0.01, -2e-10, None)
    """
    tables: dict = {}
    patches = list(spec.patches)
    for path, value in values.items():
        owner, attr, index = _target(spec, path)
        if index is not None:
            patches[index] = replace(patches[index], **{attr: value})
        else:
            table = split_path(path)[0][0]
            tables.setdefault(table, {})[attr] = value
    kw = tables.pop("beam", {})
    for table, fields in tables.items():
        kw[table] = replace(getattr(spec, table), **fields)
    if patches != list(spec.patches):
        kw["patches"] = tuple(patches)
    return replace(spec, **kw) if kw else spec
