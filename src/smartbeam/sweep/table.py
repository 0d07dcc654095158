"""Point records -> one table: an ``xarray.Dataset`` (axes as coordinates) and a CSV.

Layout: a ``product`` sweep whose axis values are distinct scalars gets one dimension per axis
(named by the dotted path with dots as underscores; the placement axis ``placement`` with
labels such as ``"0,2,5,7"``, segment indices from the root). Any other sweep (``zip``,
explicit points, list-valued axes) has one dimension ``point`` with the axes as coordinates
along it. Variables: ``status`` ("ok", "failed", "missing"), ``error``, ``wall_time_s``,
``point`` (index) and every headline number of ``summary.json`` with dots as underscores
(:func:`smartbeam.sweep.points.flatten_summary`); numbers missing at a point are NaN, texts "".
"""

from __future__ import annotations

import csv
import io
import json
import re

from .._version import __version__

__all__ = ["to_dataset", "to_csv", "coordinate_name"]

_NAME = re.compile(r"[^A-Za-z0-9_]")


def coordinate_name(path: str) -> str:
    """NetCDF-safe name of an axis: ``"uncertainty.stiffness"`` -> ``"uncertainty_stiffness"``.

    Examples
    --------
    >>> coordinate_name("patches[0].end")
    'patches_0_end'
    """
    return re.sub("_+", "_", _NAME.sub("_", path)).strip("_")


def _label(v):
    if isinstance(v, tuple) and all(isinstance(x, int) for x in v):
        return ",".join(str(x) for x in v)
    if isinstance(v, list | tuple | dict):
        return json.dumps(v)
    return v


def _column(values: list):
    """numpy array of one variable: bool, float (NaN where missing) or str ("" missing)."""
    import numpy as np

    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present) and len(present) == len(values):
        return np.array(values, dtype=bool)
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=np.int64)
    if present and all(isinstance(v, int | float) for v in present):
        return np.array([np.nan if v is None else float(v) for v in values], dtype=float)
    return np.array(["" if v is None else str(v) for v in values], dtype=str)


def _columns(spec, records: dict) -> dict:
    n = spec.n_points
    cols = {"point": list(range(n)),
            "status": [records[i]["status"] if i in records else "missing" for i in range(n)],
            "error": [records[i].get("error", "") if i in records else "" for i in range(n)],
            "wall_time_s": [records[i].get("wall_time_s") if i in records else None
                            for i in range(n)]}
    keys = sorted({k for r in records.values() for k in r.get("metrics", {})})
    for k in keys:
        name = k if k not in cols else f"metric_{k}"
        cols[name] = [records[i]["metrics"].get(k) if i in records else None
                      for i in range(n)]
    return cols


def _grid(spec) -> bool:
    if spec.mode != "product":
        return False
    for name, values in zip(spec.names, _axis_values(spec), strict=True):
        labels = [_label(v) for v in values]
        if name != "placement" and any(isinstance(v, list | dict) for v in values):
            return False
        if len(set(labels)) != len(labels):
            return False
    return True


def _axis_values(spec):
    out = [list(v) for _, v in spec.axes]
    if spec.placement is not None:
        out.append(list(spec.placement.combinations()))
    return out


def to_dataset(spec, records: dict):
    """The sweep's ``xarray.Dataset``; see the module docstring for its layout."""
    import numpy as np
    import xarray as xr

    cols = {k: _column(v) for k, v in _columns(spec, records).items()}
    attrs = {"sweep_hash": spec.hash, "mode": spec.mode, "n_points": spec.n_points,
             "n_ok": int(sum(r["status"] == "ok" for r in records.values())),
             "n_failed": int(sum(r["status"] != "ok" for r in records.values())),
             "n_missing": spec.n_points - len(records), "source": spec.source or "",
             "smartbeam_version": __version__,
             "definition": json.dumps(spec.definition(), default=str)}
    names = [coordinate_name(p) for p in spec.names]
    if _grid(spec):
        dims, shape = tuple(names), spec.lengths
        coords = {c: (c, [_label(v) for v in vals], {"path": p})
                  for c, p, vals in zip(names, spec.names, _axis_values(spec), strict=True)}
        data = {k: (dims, v.reshape(shape)) for k, v in cols.items()}
    else:
        per_point = [spec.coords(i) for i in range(spec.n_points)]
        coords = {c: ("point", _column([_label(pc[p]) for pc in per_point]), {"path": p})
                  for c, p in zip(names, spec.names, strict=True)}
        coords["point"] = ("point", np.arange(spec.n_points))
        data = {k: ("point", v) for k, v in cols.items() if k != "point"}
    ds = xr.Dataset(data, coords=coords, attrs=attrs)
    for c in names:
        ds[c].attrs["path"] = dict(zip(names, spec.names, strict=True))[c]
    return ds


def _cell(v) -> str:
    return "" if v is None else str(v)


def to_csv(spec, records: dict) -> str:
    """One row per point (index order): point, axes, status, error, wall_time_s, metrics."""
    cols = _columns(spec, records)
    names = [coordinate_name(p) for p in spec.names]
    per_point = [spec.coords(i) for i in range(spec.n_points)]
    header = ["point", *names, *[k for k in cols if k != "point"]]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for i in range(spec.n_points):
        row = [i, *[_label(per_point[i][p]) for p in spec.names],
               *[cols[k][i] for k in header[1 + len(names):]]]
        w.writerow([_cell(v) for v in row])
    return buf.getvalue()
