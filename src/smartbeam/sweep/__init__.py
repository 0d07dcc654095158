"""smartbeam.sweep: many studies on Dask (``smartbeam sweep``), resumable, nothing lost.

A sweep file is a study file (as for ``smartbeam run``) plus a ``[sweep]`` table naming the
axes by their dotted TOML path (:mod:`smartbeam.sweep.spec`). Each point builds its study
exactly like ``smartbeam run`` would, runs it on a worker (:mod:`smartbeam.sweep.points`) and
returns the headline numbers of ``summary.json``; the client writes one file per finished point
(:mod:`smartbeam.sweep.store`) and, at the end, an ``xarray.Dataset`` (NetCDF) and a CSV
(:func:`smartbeam.sweep.run.run_sweep`). Neither dask nor xarray is imported here, and the
names below load on first use (so that :mod:`smartbeam.sweep.cli`'s parser stays light).
"""

from __future__ import annotations

import importlib

_EXPORTS = {"SweepSpec": "spec", "Placement": "spec", "load_sweep": "spec",
            "sweep_from_dict": "spec", "run_sweep": "run"}

__all__ = ["SweepSpec", "Placement", "load_sweep", "sweep_from_dict", "run_sweep"]


def __getattr__(name: str):
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
