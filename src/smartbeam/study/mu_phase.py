"""The study's mu-analysis phase: robust stability (with its Monte Carlo cross-check) and robust
performance of every model-based controller, in worker processes when the machine has cores
to spare.

The four analyses of the paper study (robust stability and performance of H2 and H-infinity)
are independent and each runs single-threaded numerics, so they run in a process pool
(``spawn``: safe next to threads). Results do not depend on the number of workers: every
iteration in :mod:`smartbeam.robust` is bounded by counts, not clocks. Inside a daemonic
process (e.g. a Dask worker running a sweep point) the pool is not available and the tasks run
in order in the calling process.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
from concurrent.futures import ProcessPoolExecutor

from .._cores import one_blas_thread, usable_cores
from ..errors import SmartBeamError
from ..robust.performance import _weight as _weight_parts

__all__ = ["mu_analyses", "default_workers"]


def default_workers(n_tasks: int) -> int:
    """Worker processes for ``n_tasks`` analyses: 1 in a daemonic process or a Dask worker
    (a sweep already uses the cores: one point per worker thread), else up to the usable
    cores."""
    if n_tasks <= 1 or mp.current_process().daemon or _in_dask_worker():
        return 1
    return max(1, min(n_tasks, usable_cores()))


def _in_dask_worker() -> bool:
    """Whether this runs in a Dask worker (also one without a nanny, which is not daemonic)."""
    if "distributed" not in sys.modules:
        return False
    try:
        sys.modules["distributed"].get_worker()
    except (ValueError, AttributeError):
        return False
    return True


def _robust_stability(up, K, analysis):
    """(margin or error text, samples or error text, error text or None)."""
    from ..robust.margins import robstab
    from ..robust.sampling import sample_robustness

    err = None
    try:
        m = robstab(up, K, max_time=analysis.mu_time_limit)
    except SmartBeamError as e:
        m = err = f"{type(e).__name__}: {e}"
    try:
        s = sample_robustness(up, K, n=analysis.samples, seed=analysis.seed,
                              margin=None if isinstance(m, str) else m,
                              max_time=analysis.mu_time_limit)
    except SmartBeamError as e:
        s = f"{type(e).__name__}: {e}"
    return m, s, err


def _robust_performance(up, K, weight, analysis):
    """(result or error text, error text or None)."""
    from ..robust.performance import robust_performance

    try:
        return robust_performance(up, K, weight, band_rad_s=tuple(analysis.band_rad_s),
                                  max_time=analysis.mu_time_limit), None
    except SmartBeamError as e:
        msg = f"{type(e).__name__}: {e}"
        return msg, msg


def _task(kind, up, K, weight, analysis):
    if isinstance(up, tuple):        # in a worker process: rebuild from picklable parts
        from ..robust.uncertainty import uncertain_plant

        model, unc, kw = up
        up = uncertain_plant(model, unc, **kw)
    if kind == "rs":
        return _robust_stability(up, K, analysis)
    return _robust_performance(up, K, weight, analysis)


def _arrays(K):
    from ..systems._ss import as_arrays

    k = as_arrays(K, "controller")
    return (k.A, k.B, k.C, k.D)


def _shippable_weight(weight):
    """The weight as picklable arrays (a python-control weight would make every worker import
    python-control, and with it matplotlib); a callable as it is."""
    try:
        kind, W = _weight_parts(weight)
    except SmartBeamError:          # reported by each robust-performance task, as before
        return weight
    return W if kind == "ss" else weight


def mu_analyses(up, controllers: dict, weight, analysis, errors: dict, *, workers=None,
                clock=None):
    """Robust stability, sampling and robust performance of each controller.

    ``controllers`` maps names to controllers; returns ``(stability, samples, performance)``
    dicts keyed by name (values are results or error strings; errors are also recorded in
    ``errors``). ``clock`` (optional) gets ``start("performance")`` once every robust
    stability analysis is done.
    """
    tasks = [("rs", n) for n in controllers] + [("rp", n) for n in controllers]
    n_workers = default_workers(len(tasks)) if workers is None else max(1, int(workers))

    def collect(get):
        out = {t: get(t) for t in tasks if t[0] == "rs"}
        if clock is not None:
            clock.start("performance")
        out.update({t: get(t) for t in tasks if t[0] == "rp"})
        return out

    if n_workers == 1:
        out = collect(lambda t: _task(t[0], up, controllers[t[1]], weight, analysis))
    else:
        # control.StateSpace does not pickle, and a worker must not import python-control
        # (nor matplotlib with it): ship arrays and the uncertain plant's recipe
        parts = (up.model, up.uncertainty, dict(up.plant_kwargs))
        arrays = {n: _arrays(K) for n, K in controllers.items()}
        weight = _shippable_weight(weight)
        with one_blas_thread(), ProcessPoolExecutor(
                n_workers, mp_context=mp.get_context("spawn")) as ex:
            futs = {t: ex.submit(_task, t[0], parts, arrays[t[1]], weight, analysis)
                    for t in tasks}
            out = collect(lambda t: futs[t].result())
    rs, samples, perf = {}, {}, {}
    for name in controllers:
        rs[name], samples[name], err = out["rs", name]
        if err is not None:
            errors[f"robust_stability.{name}"] = err.split(": ", 1)[-1]
        perf[name], err = out["rp", name]
        if err is not None:
            errors[f"robust_performance.{name}"] = err.split(": ", 1)[-1]
    return rs, samples, perf
