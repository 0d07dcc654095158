"""Results of a sweep on disk: one file per finished point, written atomically.

Layout of the output directory::

    sweep.json          the sweep definition and its hash (resume / restart detection)
    points/p<index>.json  one record per finished point (temp file + fsync + rename)
    log.jsonl           one line per recorded point (audit: nothing is recorded twice)
    results.nc          xarray.Dataset (NetCDF), written at the end
    results.csv         one row per point, written at the end

Only the client process writes here (workers return their numbers), so workers need no shared
file system and a crash loses at most the points that were running.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from pathlib import Path

from ..errors import ConfigError
from ..io.atomic import atomic_path, atomic_write
from .table import to_csv, to_dataset

__all__ = ["PointStore"]

_MANIFEST = "sweep.json"
_OWNED = ("results.nc", "results.csv", "log.jsonl")


class PointStore:
    """Finished points of one sweep, in memory and (with ``directory``) on disk.

    Parameters
    ----------
    spec : SweepSpec
    directory : path, optional
        Output directory; None keeps the records in memory only (no resume).
    restart : bool
        Discard the results of a different (or the same) sweep found in ``directory``.

    Examples
    --------
    >>> from smartbeam.sweep.spec import sweep_from_dict
    >>> spec = sweep_from_dict({"sweep": {"axes": {"uncertainty.mass": [0.1, 0.2]}}})
    >>> store = PointStore(spec)
    >>> store.record({"index": 1, "key": spec.point_key(1), "status": "ok", "error": "",
    ...               "metrics": {"h2_norm": 2.0}, "wall_time_s": 0.1})
    True
    >>> store.todo()
    [0]
    """

    def __init__(self, spec, directory=None, restart: bool = False):
        self.spec = spec
        self.directory = None if directory is None else Path(directory)
        self.records: dict[int, dict] = {}
        self._run_id = f"{os.getpid()}-{time.time_ns()}"
        if self.directory is not None:
            self._open(restart)

    # -- opening / resume -------------------------------------------------------------------
    def _open(self, restart: bool) -> None:
        d = self.directory
        manifest = d / _MANIFEST
        if d.exists() and not d.is_dir():
            raise ConfigError("-o", str(d), "exists and is not a directory")
        if d.is_dir() and not manifest.exists() and any(d.iterdir()):
            raise ConfigError("-o", str(d), "is a non-empty directory that holds no sweep "
                              "results; choose another output directory")
        if manifest.exists():
            old = json.loads(manifest.read_text())
            if restart:
                self._discard()
            elif old.get("hash") != self.spec.hash:
                raise ConfigError("-o", str(d), f"holds results of a different sweep (hash "
                                  f"{old.get('hash')}, this file {self.spec.hash}); use "
                                  "--restart to discard them or choose another -o")
        (d / "points").mkdir(parents=True, exist_ok=True)
        if not manifest.exists():
            atomic_write(manifest, json.dumps(self.spec.definition(), indent=1,
                                              default=str).encode())
        self._load()

    def _discard(self) -> None:
        d = self.directory
        for p in (d / "points").glob("*.json"):
            p.unlink()
        for p in (d / "points").glob(".*.tmp"):
            p.unlink()
        for name in (*_OWNED, _MANIFEST):
            (d / name).unlink(missing_ok=True)

    def _load(self) -> None:
        for tmp in (self.directory / "points").glob(".*.tmp"):
            tmp.unlink()  # a write that a crash interrupted; the point runs again
        for path in sorted((self.directory / "points").glob("p*.json")):
            try:
                rec = json.loads(path.read_text())
                i = int(rec["index"])
                if rec["key"] != self.spec.point_key(i):
                    raise ValueError("point key does not match the sweep")
            except (ValueError, KeyError, IndexError, TypeError) as e:
                warnings.warn(f"ignoring unreadable point file {path}: {e}", stacklevel=2)
                continue
            self.records[i] = rec

    # -- recording ------------------------------------------------------------------------
    def _path(self, i: int) -> Path:
        return self.directory / "points" / f"p{i:07d}.json"

    def todo(self, retry_failed: bool = False) -> list[int]:
        """Indices of the points still to run."""
        return [i for i in range(self.spec.n_points) if i not in self.records
                or (retry_failed and self.records[i]["status"] != "ok")]

    def record(self, result: dict) -> bool:
        """Keep one point's result; False (and nothing written) if it was already recorded
        in this run."""
        i = int(result["index"])
        if result["key"] != self.spec.point_key(i):
            raise ValueError(f"result of point {i} does not belong to this sweep")
        old = self.records.get(i)
        if old is not None and old.get("run") == self._run_id:
            return False
        result = {**result, "run": self._run_id, "recorded": time.time(),
                  "coords": {k: (list(v) if isinstance(v, tuple) else v)
                             for k, v in self.spec.coords(i).items()}}
        if self.directory is not None:
            text = json.dumps(result, default=str)
            atomic_write(self._path(i), text.encode())
            with open(self.directory / "log.jsonl", "a") as log:
                log.write(json.dumps({"index": i, "key": result["key"],
                                      "status": result["status"], "run": self._run_id}) + "\n")
        self.records[i] = result
        return True

    # -- outputs --------------------------------------------------------------------------
    def dataset(self):
        """The records as an ``xarray.Dataset`` (see :func:`smartbeam.sweep.table.to_dataset`)."""
        return to_dataset(self.spec, self.records)

    def write_outputs(self):
        """Write ``results.nc`` and ``results.csv`` (atomically); return the Dataset."""
        ds = self.dataset()
        if self.directory is not None:
            atomic_write(self.directory / "results.csv",
                         to_csv(self.spec, self.records).encode())
            try:
                with atomic_path(self.directory / "results.nc") as tmp:
                    ds.to_netcdf(tmp)
            except (ImportError, ValueError) as e:  # no NetCDF backend installed
                warnings.warn(f"results.nc not written ({e}); install netCDF4 "
                              "(pip install netCDF4); results.csv holds the same numbers",
                              stacklevel=2)
        return ds
