"""Sweep files: a study file plus a ``[sweep]`` table of axes (dotted TOML paths).

::

    [analysis]                      # any study table; left out -> the paper's values
    t_end = 1.0

    [sweep]
    mode = "product"                # or "zip" (axes of equal length)
    axes = { "uncertainty.stiffness" = [0.05, 0.1, 0.2], "beam.n_elements" = [4, 8] }
    placement = { candidates = 8, choose = 4, sample = 0, seed = 1 }   # optional
    # or, instead of axes: points = [{ "uncertainty.mass" = 0.1 }, { "uncertainty.mass" = 0.2 }]

A point's study is built by setting each dotted path in the file's own TOML tables and calling
:func:`smartbeam.io.study_config.study_from_dict`, so a point is validated exactly like a
``smartbeam run`` file. The placement axis cuts the beam into ``candidates`` equal segments,
each a candidate position for one patch pair of the study's patch width and thickness; a point
places ``choose`` of them (every combination, or ``sample`` seeded random ones). Segments are
numbered from 0 at the root.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from functools import cached_property

from ..beam.paths import split_path as _split
from ..errors import ConfigError
from ..io.config import read_toml
from ..io.study_config import LOAD_FIELDS, StudyFile, study_from_dict, study_to_dict
from .placement import Placement

__all__ = ["Placement", "SweepSpec", "sweep_from_dict", "load_sweep", "MAX_POINTS"]

MAX_POINTS = 1_000_000

_SWEEP_KEYS = ("axes", "mode", "placement", "points")


def _tables() -> dict[str, set[str]]:
    """Keys of each fixed study table, from the study file's schema."""
    import typing

    out = {}
    for name, f in StudyFile.model_fields.items():
        for t in (f.annotation, *typing.get_args(f.annotation)):
            if isinstance(t, type) and hasattr(t, "model_fields"):
                out[name] = set(t.model_fields)
    return out


def _known_paths(full: dict) -> list[str]:
    paths = [f"{t}.{k}" for t, keys in _tables().items() if t != "patches" for k in keys]
    paths += ["patches"] + [f"patches[{i}]{s}" for i in range(len(full["patches"]))
                            for s in ("", ".start", ".end", ".width", ".thickness", ".d31")]
    paths += [f"loads.{n}.{k}" for n, t in full["loads"].items() for k in LOAD_FIELDS[t["kind"]]]
    return sorted(paths)


def _check_path(path, full: dict, where: str):
    known = _known_paths(full)
    if not isinstance(path, str) or _split(path) is None or path not in known:
        close = difflib.get_close_matches(str(path), known, n=3, cutoff=0.8)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise ConfigError(where, path, "is not a field of the study file; give a dotted path "
                          f"in the TOML layout, e.g. uncertainty.stiffness{hint}")


def set_path(data: dict, path: str, value, full: dict) -> dict:
    """A copy of the TOML tables ``data`` with ``path`` set to ``value``.

    ``full`` is the complete layout (``study_to_dict`` of the base study): a ``patches`` or
    ``loads`` entry that ``data`` leaves out is copied from it first.
    """
    out = copy.deepcopy(data)
    parts = _split(path)
    head = parts[0][0]
    if head in ("patches", "loads") and head not in out:
        out[head] = copy.deepcopy(full[head])
    node = out
    for i, (key, index) in enumerate(parts):
        last = i == len(parts) - 1
        if index is None:
            if last:
                node[key] = copy.deepcopy(value)
            else:
                node = node.setdefault(key, {})
        elif last:
            node[key][index] = copy.deepcopy(value)
        else:
            node = node[key][index]
    return out


def _canonical(x) -> str:
    return json.dumps(x, sort_keys=True, separators=(",", ":"), default=str)


@dataclass(frozen=True, eq=False)
class SweepSpec:
    """A validated sweep: the base study's TOML tables plus the axes.

    Build it with :func:`load_sweep` (a file) or :func:`sweep_from_dict` (parsed tables).
    Coordinates are named by the dotted path; the placement axis is named ``placement`` and
    its value is the tuple of segment indices.
    """

    base: dict                  # the file's study tables (without [sweep])
    full: dict                  # study_to_dict of the base study (complete layout)
    axes: tuple                 # ((path, (value, ...)), ...)
    mode: str                   # "product" | "zip" | "points"
    placement: Placement | None
    points: tuple = ()          # explicit points: ({path: value}, ...)
    source: str | None = None

    @cached_property
    def _combos(self):
        return self.placement.combinations() if self.placement else ()

    @property
    def names(self) -> tuple[str, ...]:
        """Coordinate names, in file order (``placement`` last)."""
        if self.mode == "points":
            return tuple(self.points[0])
        return tuple(p for p, _ in self.axes) + (("placement",) if self.placement else ())

    @property
    def lengths(self) -> tuple[int, ...]:
        """Length of each axis (``(n_points,)`` for explicit points)."""
        if self.mode == "points":
            return (len(self.points),)
        return tuple(len(v) for _, v in self.axes) + ((len(self._combos),)
                                                      if self.placement else ())

    @property
    def n_points(self) -> int:
        if self.mode == "product":
            return math.prod(self.lengths)
        return self.lengths[0]

    def coords(self, i: int) -> dict:
        """``{name: value}`` of point ``i`` (0-based, C order over the axes in product mode)."""
        if not 0 <= i < self.n_points:
            raise IndexError(i)
        if self.mode == "points":
            return dict(self.points[i])
        if self.mode == "zip":
            idx = [i] * len(self.lengths)
        else:
            idx, rest = [], i
            for n in reversed(self.lengths):
                idx.append(rest % n)
                rest //= n
            idx.reverse()
        values = [v[j] for (_, v), j in zip(self.axes, idx, strict=False)]
        if self.placement:
            values.append(self._combos[idx[-1]])
        return dict(zip(self.names, values, strict=True))

    def study_dict(self, i: int) -> dict:
        """The TOML tables of point ``i``'s study (input of ``study_from_dict``)."""
        data = self.base
        for name, value in self.coords(i).items():
            if name == "placement":
                p = self.full["patches"][0]
                patches = self.placement.patches(value, self.full["beam"]["length"],
                                                 p["width"], p["thickness"])
                data = set_path(data, "patches", patches, self.full)
            else:
                data = set_path(data, name, value, self.full)
        return data

    def point_key(self, i: int) -> str:
        """Hash of point ``i``'s study tables (identifies its result file)."""
        return hashlib.sha256(_canonical(self.study_dict(i)).encode()).hexdigest()[:16]

    @cached_property
    def hash(self) -> str:
        """Stable hash of the sweep definition (study tables, axes, mode, placement, points);
        comments and formatting of the file do not change it."""
        pl = None if self.placement is None else [self.placement.candidates,
                                                  self.placement.choose, self.placement.sample,
                                                  self.placement.seed]
        text = _canonical({"study": self.base, "axes": [[p, list(v)] for p, v in self.axes],
                           "mode": self.mode, "placement": pl, "points": list(self.points)})
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def definition(self) -> dict:
        """JSON-ready description (written next to the results)."""
        return {"hash": self.hash, "source": self.source, "mode": self.mode,
                "names": list(self.names), "lengths": list(self.lengths),
                "n_points": self.n_points, "study": self.base,
                "axes": {p: list(v) for p, v in self.axes}, "points": list(self.points),
                "placement": None if self.placement is None else vars(self.placement)}


def _axes(sweep: dict, full: dict):
    axes = sweep.get("axes", {})
    if not isinstance(axes, dict):
        raise ConfigError("sweep.axes", axes, 'must be a table { "dotted.path" = [values] }')
    out = []
    for path, values in axes.items():
        _check_path(path, full, "sweep.axes")
        if not isinstance(values, list):
            raise ConfigError(f"sweep.axes.{path}", values, "must be a list of values")
        if not values:
            raise ConfigError(f"sweep.axes.{path}", values, "is empty: give at least one value")
        seen = []
        for v in values:
            if v in seen:
                raise ConfigError(f"sweep.axes.{path}", values, f"repeats the value {v!r} "
                                  "(each point would run twice under one coordinate)")
            seen.append(v)
        out.append((path, tuple(values)))
    for (a, _), (b, _) in itertools.permutations(out, 2):
        if b.startswith(a + ".") or b.startswith(a + "["):
            raise ConfigError(f"sweep.axes.{b}", None, f"overlaps the axis {a}")
    return tuple(out)


def _points(sweep: dict, full: dict):
    pts = sweep["points"]
    if not isinstance(pts, list) or not pts:
        raise ConfigError("sweep.points", pts, "must be a non-empty list of tables")
    for j, p in enumerate(pts):
        if not isinstance(p, dict) or not p:
            raise ConfigError(f"sweep.points[{j}]", p, 'must be a table { "dotted.path" = value }')
        if set(p) != set(pts[0]):
            raise ConfigError(f"sweep.points[{j}]", sorted(p), "sets different fields than "
                              f"sweep.points[0] ({sorted(pts[0])}): every explicit point must "
                              "set the same fields")
        for path in p:
            _check_path(path, full, f"sweep.points[{j}]")
    return tuple(dict(p) for p in pts)


def _placement(sweep: dict, spec_full: dict, base_study):
    table = sweep["placement"]
    if not isinstance(table, dict):
        raise ConfigError("sweep.placement", table, "must be a table { candidates = 8, "
                          "choose = 4, sample = 0, seed = 1 }")
    for k in table:
        if k not in ("candidates", "choose", "sample", "seed"):
            raise ConfigError(f"sweep.placement.{k}", table[k], "unknown key (allowed: "
                              "candidates, choose, sample, seed)")
    for k in ("candidates", "choose"):
        if k not in table:
            raise ConfigError(f"sweep.placement.{k}", None, "is required")
    sizes = {(p.width, p.thickness) for p in base_study.beam.patches}
    if len(sizes) > 1:
        raise ConfigError("sweep.placement", table, "the study's patches differ in width or "
                          "thickness; placement needs one patch size")
    return Placement(**table)


def _check_point(spec: SweepSpec, i: int, where: str, path: str | None = None):
    try:
        study_from_dict(spec.study_dict(i))
    except ConfigError as e:
        reason = e.reason if e.field == path else str(e)
        raise ConfigError(where, e.value, f"gives an invalid study: {reason}") from None


def _validate(spec: SweepSpec):
    """Each axis value (others at their first value), each explicit point, first placement."""
    if spec.mode == "points":
        for j in range(spec.n_points):
            _check_point(spec, j, f"sweep.points[{j}]")
        return
    for path, values in spec.axes:
        for j, v in enumerate(values):
            one = SweepSpec(spec.base, spec.full, ((path, (v,)),), "product", None)
            _check_point(one, 0, f"sweep.axes.{path}[{j}]", path)
    if spec.placement is not None:
        _check_point(spec, 0, "sweep.placement")


def sweep_from_dict(data: dict, source: str | None = None) -> SweepSpec:
    """A validated :class:`SweepSpec` from parsed TOML tables (a study plus ``[sweep]``).

    Examples
    --------
    >>> s = sweep_from_dict({"sweep": {"axes": {"uncertainty.stiffness": [0.1, 0.2],
    ...                                         "beam.n_elements": [4, 8]}}})
    >>> s.n_points, s.coords(1)
    (4, {'uncertainty.stiffness': 0.1, 'beam.n_elements': 8})
    >>> s.study_dict(1)["uncertainty"], s.study_dict(1)["beam"]
    ({'stiffness': 0.1}, {'n_elements': 8})
    """
    if not isinstance(data, dict) or "sweep" not in data:
        raise ConfigError("sweep", None, "a sweep file needs a [sweep] table with axes")
    sweep, base = data["sweep"], {k: v for k, v in data.items() if k != "sweep"}
    if not isinstance(sweep, dict):
        raise ConfigError("sweep", sweep, "must be a table")
    for k in sweep:
        if k not in _SWEEP_KEYS:
            raise ConfigError(f"sweep.{k}", sweep[k], f"unknown key (allowed: "
                              f"{', '.join(_SWEEP_KEYS)})")
    base_study = study_from_dict(base)
    full = study_to_dict(base_study)
    mode = sweep.get("mode", "product")
    if mode not in ("product", "zip"):
        raise ConfigError("sweep.mode", mode, 'must be "product" or "zip"')
    axes = _axes(sweep, full)
    placement = _placement(sweep, full, base_study) if "placement" in sweep else None
    if placement is not None and any(p.startswith("patches") for p, _ in axes):
        raise ConfigError("sweep.placement", None, "sets the patches; remove the patches axes")
    points = ()
    if "points" in sweep:
        if axes or placement is not None or "mode" in sweep:
            raise ConfigError("sweep.points", None, "give either explicit points or axes "
                              "(with mode and placement), not both")
        points, mode = _points(sweep, full), "points"
    elif not axes and placement is None:
        raise ConfigError("sweep.axes", sweep.get("axes"), "the sweep has no axes: give "
                          'axes = { "dotted.path" = [values] }, a placement or points')
    spec = SweepSpec(base, full, axes, mode, placement, points, source)
    if mode == "zip" and len(set(spec.lengths)) > 1:
        raise ConfigError("sweep.axes", dict(zip(spec.names, spec.lengths, strict=True)),
                          'mode = "zip" needs axes of equal length')
    if spec.n_points == 0:
        raise ConfigError("sweep", None, "the sweep has no points")
    if spec.n_points > MAX_POINTS:
        raise ConfigError("sweep", spec.n_points, f"has more than {MAX_POINTS} points")
    _validate(spec)
    return spec


def load_sweep(path) -> SweepSpec:
    """Read and validate a sweep file (see the module docstring for the layout)."""
    return sweep_from_dict(read_toml(path), source=str(path))
