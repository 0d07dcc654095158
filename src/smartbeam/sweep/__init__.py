"""smartbeam.sweep: many studies on Dask (``smartbeam sweep``), resumable, nothing lost.

A sweep file is a study file (as for ``smartbeam run``) plus a ``[sweep]`` table naming the
axes by their dotted TOML path (:mod:`smartbeam.sweep.spec`). Each point builds its study
exactly like ``smartbeam run`` would, runs it on a worker (:mod:`smartbeam.sweep.points`) and
returns the headline numbers of ``summary.json``; the client writes one file per finished point
(:mod:`smartbeam.sweep.store`) and, at the end, an ``xarray.Dataset`` (NetCDF) and a CSV
(:func:`smartbeam.sweep.run.run_sweep`). Neither dask nor xarray is imported here.
"""

from __future__ import annotations

from .run import run_sweep
from .spec import Placement, SweepSpec, load_sweep, sweep_from_dict

__all__ = ["SweepSpec", "Placement", "load_sweep", "sweep_from_dict", "run_sweep"]
