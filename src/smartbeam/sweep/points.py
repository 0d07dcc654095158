"""The task a worker runs for one sweep point: build the study, run it, return the numbers.

Workers import this module by name (``smartbeam.sweep.points.execute_point``); it imports the
study machinery, but neither dask, xarray nor a plotting library. A task never
raises: an exception becomes ``status = "failed"`` with its message, so one bad point cannot
stop a sweep.
"""

from __future__ import annotations

import math
import os
import re
import socket
import time
import traceback

from ..io.study_config import study_from_dict
from ..study.run import run_study

__all__ = ["execute_point", "study_summary", "flatten_summary"]

# summary.json entries that are not per-point numbers (text, provenance, nested curves)
_SKIP = ("claims", "assumptions", "provenance", "mesh_convergence_hz",
         "truth_natural_frequencies_hz")
_NAME = re.compile(r"[^A-Za-z0-9_]")


def study_summary(study_tables: dict) -> dict:
    """Build a study from its TOML tables, run it (numbers only) and return its summary.

    Parameters
    ----------
    study_tables : dict
        Input of :func:`smartbeam.io.study_config.study_from_dict`.

    Returns
    -------
    dict
        :meth:`smartbeam.study.result.StudyResult.summary` (the ``summary.json`` content).
    """
    return run_study(study_from_dict(study_tables)).summary()


def _scalar(v):
    if isinstance(v, str) and v in ("inf", "-inf", "nan"):
        return float(v)
    return v


def _is_number(v) -> bool:
    v = _scalar(v)
    return isinstance(v, int | float) and not isinstance(v, bool)


def flatten_summary(summary: dict, prefix: str = "") -> dict:
    """Flat ``{name: scalar}`` of a nested summary; nested keys (and dots) become underscores.

    A pair of numbers (a bracket or bounds, e.g. ``robust_stability.margin``) becomes
    ``<name>_lower`` / ``<name>_upper``; a longer list of numbers ``<name>_1 .. <name>_n``;
    lists of anything else, ``None`` and the text entries (claims, assumptions, provenance)
    are left out. ``"inf"``/``"nan"`` strings become floats.

    Examples
    --------
    >>> flatten_summary({"hinf": {"gamma": 1.5}, "robust_stability": {"margin": [2, "inf"]},
    ...                  "errors": {"robust_stability.H2": "failed"}})
    {'hinf_gamma': 1.5, 'robust_stability_margin_lower': 2, 'robust_stability_margin_upper': inf, \
'errors_robust_stability_H2': 'failed'}
    """
    out = {}
    for key, v in summary.items():
        if not prefix and key in _SKIP:
            continue
        name = _NAME.sub("_", f"{prefix}_{key}" if prefix else str(key))
        if isinstance(v, dict):
            out.update(flatten_summary(v, name))
        elif isinstance(v, list | tuple):
            if v and all(_is_number(x) for x in v):
                labels = ("lower", "upper") if len(v) == 2 else range(1, len(v) + 1)
                out.update({f"{name}_{lab}": _scalar(x) for lab, x in zip(labels, v,
                                                                          strict=False)})
        elif v is not None:
            out[name] = _scalar(v)
    return out


def _headline(flat: dict) -> dict:
    """Add the mu peak of robust stability, 1/margin, as bounds."""
    lo, hi = (flat.get(f"robust_stability_margin_{b}") for b in ("lower", "upper"))
    if _is_number(lo) and _is_number(hi):
        flat["robust_stability_mu_peak_lower"] = 1.0 / hi if hi > 0 else math.inf
        flat["robust_stability_mu_peak_upper"] = 1.0 / lo if lo > 0 else math.inf
    return flat


def execute_point(payload: dict, function=None) -> dict:
    """Run one point; never raises.

    Parameters
    ----------
    payload : dict
        ``{"index": int, "key": str, "study": dict}`` from the sweep.
    function : callable, optional
        ``function(study_tables) -> nested summary dict``; default :func:`study_summary`.

    Returns
    -------
    dict
        ``index``, ``key``, ``status`` ("ok" or "failed"), ``error`` (message or ""),
        ``metrics`` (flat headline numbers), ``summary`` (nested, or None), ``wall_time_s``,
        ``host``, ``pid``.

    Examples
    --------
    >>> r = execute_point({"index": 3, "key": "k", "study": {}}, lambda s: {"h2": {"norm": 2}})
    >>> r["status"], r["metrics"]
    ('ok', {'h2_norm': 2})
    >>> execute_point({"index": 3, "key": "k", "study": {}}, lambda s: 1 / 0)["error"]
    'ZeroDivisionError: division by zero'
    """
    fn = study_summary if function is None else function
    t0 = time.perf_counter()
    out = {"index": payload["index"], "key": payload["key"], "host": socket.gethostname(),
           "pid": os.getpid()}
    try:
        summary = fn(payload["study"])
        out.update(status="ok", error="", metrics=_headline(flatten_summary(summary)),
                   summary=summary)
    except Exception as e:  # a point's failure is data, not a crash
        tb = traceback.format_exception(type(e), e, e.__traceback__)
        out.update(status="failed", error=f"{type(e).__name__}: {e}", metrics={},
                   summary=None, traceback="".join(tb[-6:]))
    out["wall_time_s"] = time.perf_counter() - t0
    return out
