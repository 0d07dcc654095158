"""Exports of a study: ``summary.json``, ``results.mat`` (MATLAB) and ``results.nc`` (NetCDF).

Every writer writes to a temporary file in the target folder and renames it into place, so a
reader never sees a half-written file.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from ..errors import ConfigError, Failure
from ..io.atomic import atomic_path, atomic_write
from ..study.jsonable import jsonable
from ..systems._ss import held_system

__all__ = ["write_json", "write_summary", "write_mat", "write_netcdf", "mat_data"]


def write_json(path, data: dict) -> Path:
    """Strict JSON (no NaN/Infinity tokens: non-finite numbers become "nan"/"inf")."""
    text = json.dumps(jsonable(data), indent=2, allow_nan=False, ensure_ascii=False)
    return atomic_write(path, text + "\n")


def write_summary(path, result) -> Path:
    """``summary.json`` of a StudyResult (``result.summary()``), written atomically.

    Examples
    --------
    >>> import json, tempfile, pathlib
    >>> class R:  # anything with a summary() works
    ...     def summary(self):
    ...         return {"h2": {"norm": 0.5}, "hinf": {"gamma": float("inf")}}
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> json.loads(write_summary(d / "summary.json", R()).read_text())["hinf"]
    {'gamma': 'inf'}
    """
    return write_json(path, result.summary())


def _key(name: str) -> str:
    """A valid MATLAB struct field name (letters, digits, underscores; starts with a letter)."""
    k = re.sub(r"\W", "_", str(name))
    if not k or not k[0].isalpha():
        k = "x" + k
    return k[:63]


def _dense(X):
    if X is None:
        return np.zeros((0, 0))
    return X.toarray() if hasattr(X, "toarray") else np.asarray(X, dtype=float)


def _ss(sys) -> dict:
    if sys is None:
        return {}
    return {k: np.atleast_2d(np.asarray(getattr(sys, k), dtype=float)) for k in "ABCD"}


def _sim(r) -> dict:
    return {"t": r.time, "displacement": r.displacement, "rotation": r.rotation, "tip": r.tip,
            "sensor": r.sensor, "voltage": r.voltage, "voltage_command": r.voltage_command,
            "nodes_x": r.nodes, "tip_node": r.tip_node, "dt": r.dt,
            "saturated_fraction": r.saturated_fraction,
            "voltage_limit": r.voltage_limit if math.isfinite(r.voltage_limit) else np.inf}


#: names in the exported files of the attributes named differently (the mu bounds' curves)
_FILE_NAMES = {"upper": "mu_upper", "lower": "mu_lower"}


def _curves(obj, names) -> dict:
    return {_FILE_NAMES.get(n, n): np.asarray(getattr(obj, n)) for n in names
            if getattr(obj, n, None) is not None}


def mat_data(result) -> dict:
    """The nested dict that :func:`write_mat` saves (MATLAB structs)."""
    m = result.model
    model = {"M": _dense(m.M), "K": _dense(m.K), "D": _dense(m.D),
             "actuator_matrix": np.asarray(m.actuator_matrix, float),
             "sensor_charge_matrix": np.asarray(m.sensor_charge_matrix, float),
             "nodes_x": np.asarray(m.nodes, float),
             "frequencies_hz": np.asarray(result.frequencies_hz, float),
             "truth_frequencies_hz": np.asarray(result.truth_frequencies_hz, float),
             "dof_labels": np.array([f"{n}:{k}" for n, k in m.dof_labels], dtype=object)}
    P = result.plant
    plant = {**_ss(held_system(P, "sys")), "nw": P.nw, "nu": P.nu, "nz": P.nz, "ny": P.ny,
             "displacement_map": np.asarray(P.displacement_map, float),
             "velocity_map": np.asarray(P.velocity_map, float)}
    ctrls = {}
    for name, o in result.controllers.items():
        K = held_system(o, "K")    # the arrays, without building (and importing) control
        if K is not None:
            ctrls[_key(name)] = {**_ss(K), "order": o.order, "stable": o.stable,
                                 "h2_norm": o.h2_norm, "hinf_norm": o.hinf_norm}
        elif o.error:
            ctrls[_key(name)] = {"error": str(o.error)}
    freq = {}
    for name, s in result.sensitivity.items():
        if not isinstance(s, Failure):
            freq.setdefault(_key(name), {})["sensitivity"] = _curves(
                s, ("omega", "S_max", "S_min", "T_max", "T_min", "inv_weight"))
    for name, r in result.robust_stability.items():
        if not isinstance(r, Failure):
            freq.setdefault(_key(name), {})["robust_stability"] = _curves(
                r, ("omega", "upper", "lower", "sigma_max"))
    for name, r in result.performance.items():
        if not isinstance(r, Failure):
            freq.setdefault(_key(name), {})["performance"] = _curves(
                r, ("omega", "nominal", "upper", "lower", "sigma_max"))
    time = {_key(ld): {_key(c): _sim(o.result) for c, o in per.items()}
            for ld, per in result.loads.items()}
    return {"model": model, "plant": plant, "controllers": ctrls, "frequency": freq,
            "time": time}


def write_mat(path, result) -> Path:
    """``results.mat``: structs ``model``, ``plant``, ``controllers``, ``frequency``, ``time``.

    ``model``: M, K, D (free DOFs), actuator_matrix, sensor_charge_matrix, nodes_x,
    frequencies_hz; ``plant``: A, B, C, D and the partition sizes; ``controllers.<name>``: A, B,
    C, D (positive feedback u = K y); ``frequency.<controller>``: sensitivity, robust_stability
    and performance curves on their omega (rad/s); ``time.<load>.<controller>``: t,
    displacement, rotation (n_t x n_nodes), tip, voltage, voltage_command (n_t x n_patches).
    Load it in MATLAB with ``r = load('results.mat')``.
    """
    import scipy.io

    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        scipy.io.savemat(tmp, mat_data(result), do_compression=False, oned_as="column",
                         long_field_names=True)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _xarray():
    try:
        import xarray
    except ImportError:
        raise ConfigError("formats", "nc", "NetCDF output needs xarray (and netCDF4 or "
                          "scipy); install it with `pip install xarray netCDF4`, or leave "
                          "nc out of the formats (--format of `smartbeam run`)") from None
    return xarray


def write_netcdf(path, result) -> Path:
    """``results.nc`` (xarray/NetCDF): time histories and frequency curves with named dims.

    Dimensions: ``controller``, ``node``, ``patch``, ``time_<load>`` per load (each load has
    its own samples) and ``omega_<kind>_<controller>`` per frequency curve set.
    """
    xr = _xarray()
    data, coords = {}, {}
    for ld, per in result.loads.items():
        names = list(per)
        r0 = per[names[0]].result
        tdim = f"time_{_key(ld)}"
        coords[tdim] = (tdim, np.asarray(r0.time), {"units": "s"})
        for q, unit in (("displacement", "m"), ("rotation", "rad")):
            data[f"{_key(ld)}_{q}"] = (("controller", tdim, "node"),
                                       np.stack([getattr(per[c].result, q) for c in names]),
                                       {"units": unit})
        data[f"{_key(ld)}_voltage"] = (("controller", tdim, "patch"),
                                       np.stack([per[c].result.voltage for c in names]),
                                       {"units": "V"})
        data[f"{_key(ld)}_tip"] = (("controller", tdim),
                                   np.stack([per[c].result.tip for c in names]), {"units": "m"})
        coords.setdefault("controller", ("controller", names))
        coords.setdefault("node_x", ("node", np.asarray(r0.nodes), {"units": "m"}))
    for kind, table, names in (("rs", result.robust_stability, ("upper", "lower", "sigma_max")),
                               ("sens", result.sensitivity, ("S_max", "S_min", "T_max",
                                                             "T_min", "inv_weight"))):
        for c, obj in table.items():
            if isinstance(obj, Failure):
                continue
            dim = f"omega_{kind}_{_key(c)}"
            coords[dim] = (dim, np.asarray(obj.omega), {"units": "rad/s"})
            for n in names:
                data[f"{kind}_{_key(c)}_{_FILE_NAMES.get(n, n)}"] = ((dim,),
                                                               np.asarray(getattr(obj, n)))
    ds = xr.Dataset(data, coords=coords,
                    attrs={"title": "smartbeam study results",
                           "study_hash": str(result.provenance.get("study_hash", ""))})
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp)
    return Path(path)
