"""One analysis of the study's mu phase, as a worker process runs it: robust stability with
its Monte Carlo cross-check, robust performance, the worst-case gain, or robust stability
against one physical parameter alone. Each returns its result, or a
:class:`~smartbeam.errors.Failure` value naming why it failed; the pipeline that hands them
out is :class:`smartbeam.study.mu_phase.MuPhase`.

The inputs are picklable parts (the uncertain plant's recipe, the controller's arrays, the
weight's arrays): a worker imports neither python-control nor a plotting library.
"""

from __future__ import annotations

from .._pool import ANALYSIS_MODULES
from ..errors import Failure, SmartBeamError
from ..systems._ss import as_arrays
from ..systems.uncertain import uncertain_plant

__all__ = ["task", "controller_parts", "shippable_weight", "warm_up"]


def _robust_stability(up, K, analysis):
    """(margin or Failure, samples or Failure, Failure or None)."""
    from ..robust import margins, sampling

    err = None
    try:
        m = margins.robstab(up, K, max_time=analysis.mu_time_limit,
                            certify=analysis.certify_axis)
    except SmartBeamError as e:
        m = err = Failure.from_exception(e)
    try:
        # at least the 2^k vertices (many physical parameters)
        n = max(analysis.samples, 2 ** len(up.channels))
        s = sampling.sample_robustness(up, K, n=n, seed=analysis.seed,
                                       margin=None if isinstance(m, Failure) else m,
                                       performance=False, max_time=analysis.mu_time_limit)
    except SmartBeamError as e:
        s = Failure.from_exception(e)
    return m, s, err


def _robust_performance(up, K, weight, analysis, stability=False):
    """(result or Failure, Failure or None). ``stability``: as for ``robust_performance``;
    the study passes False (no parameter-space search: the robust-stability task of the same
    controller makes one) and re-runs with that task's margin in the rare case that it
    contradicts the result (:func:`contradicts`)."""
    from ..robust import performance

    try:
        return performance.robust_performance(up, K, weight,
                                              band_rad_s=tuple(analysis.band_rad_s),
                                              max_time=analysis.mu_time_limit,
                                              certify=analysis.certify_axis,
                                              stability=stability), None
    except SmartBeamError as e:
        failure = Failure.from_exception(e)
        return failure, failure


def _one_parameter(up, path, K, analysis):
    """Robust stability against the physical parameter ``path`` alone (or Failure)."""
    from ..robust import margins
    from ..systems.physical import PhysicalUncertainty

    model, unc, kw = up.recipe_parts() if not isinstance(up, tuple) else up
    phys = unc[0] if isinstance(unc, tuple) else unc
    kw = {k: v for k, v in kw.items() if k != "combine"}
    try:
        one = uncertain_plant(model, PhysicalUncertainty({path: phys.ranges[path]}), **kw)
        return margins.robstab(one, K, max_time=analysis.mu_time_limit,
                               certify=analysis.certify_axis)
    except SmartBeamError as e:
        return Failure.from_exception(e)


def _worst_case(up, K, analysis):
    """Worst-case H-infinity gain of the design channels over the box (or Failure)."""
    from ..design.wcgain import wcgain

    try:
        return wcgain(up, K, max_time=analysis.mu_time_limit)
    except SmartBeamError as e:
        return Failure.from_exception(e)


def contradicts(margin, performance) -> bool:
    """Whether a robust-stability margin's verified lower bound on mu exceeds a
    robust-performance upper peak (robust performance implies robust stability, so the
    robust-performance mu is at least the stability one at every frequency): the
    performance sweep then missed the destabilizing set between its grid points."""
    lo, up = getattr(margin, "peak_lower", None), getattr(performance, "peak_upper", None)
    return lo is not None and up is not None and lo > up * (1 + 1e-9)


def task(kind, up, K, weight, analysis):
    """The analysis ``kind`` of controller ``K``: "rs", "rp", "wc", ("rs1", path) (one
    physical parameter alone) or ("rp", margin) (robust performance with the destabilizing
    values of a robust-stability margin)."""
    if isinstance(kind, tuple) and kind[0] == "rs1":
        return _one_parameter(up, kind[1], K, analysis)
    if isinstance(up, tuple):        # in a worker process: rebuild from picklable parts

        model, unc, kw = up
        up = uncertain_plant(model, unc, **kw)   # kw may hold combine=True
    if kind == "rs":
        return _robust_stability(up, K, analysis)
    if kind == "wc":
        return _worst_case(up, K, analysis)
    if isinstance(kind, tuple):      # ("rp", margin)
        return _robust_performance(up, K, weight, analysis, stability=kind[1])
    return _robust_performance(up, K, weight, analysis)


def controller_parts(K):
    """(A, B, C, D) of a controller: what a worker process is sent."""
    k = as_arrays(K, "controller")
    return (k.A, k.B, k.C, k.D)


def warm_up() -> None:
    """Import the analysis modules (:data:`smartbeam._pool.ANALYSIS_MODULES`) in a fresh
    worker, where no forkserver preloaded them (overlaps the model and design phases)."""
    import importlib

    for name in ANALYSIS_MODULES:
        importlib.import_module(name)


def shippable_weight(weight):
    """The weight as picklable arrays (a python-control weight would make every worker import
    python-control, and with it matplotlib); a callable as it is."""
    from ..systems.weight import weight_parts

    try:
        kind, W = weight_parts(weight)
    except SmartBeamError:          # reported by each robust-performance task, as before
        return weight
    return W if kind == "ss" else weight
