"""The figures of one study: which curves of a StudyResult go into which paper figure.

:func:`study_figures` returns :class:`FigureEntry` objects (a matplotlib Figure, built on
first access, plus the section and caption it belongs to; building is most of a figure's
cost after rendering, so ``smartbeam run`` builds and renders each in a forked worker);
:mod:`smartbeam.report.html` embeds them, and
``smartbeam run`` also writes each as ``figures/<name>.png`` (and ``.svg`` with
``write_outputs(..., svg=True)``). The report numbers the figures in order; ``paper`` names
the paper's figure(s) an entry corresponds to.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property, partial
from typing import Any

import numpy as np

from ..errors import Failure
from . import figures as F

__all__ = ["FigureEntry", "study_figures", "TIME_CONTROLLERS", "PAPER_FIGURES"]

#: controllers shown against the free beam in the time-response figures (the paper's two)
TIME_CONTROLLERS = ("H2", "Hinf")
#: paper figure numbers of (load, kind): nodes with H2, tip with H2, tip with H-infinity
PAPER_FIGURES = {"white_noise": (6, 7, 14), "sinusoid": (8, 9, 15),
                 "periodic_impulse": (10, 11, 16), "impulse": (12, 13, 17)}
_NAMES = {"H2": "H\u2082", "Hinf": "H\u221e", "Ks": "Ks", "DVF": "DVF", "none": "free"}


@dataclass(frozen=True, eq=False)
class FigureEntry:
    """One figure of the report; ``figure`` (a matplotlib Figure) is made by ``build`` on
    first access."""

    name: str            # file stem, e.g. "mu"
    section: str         # "model", "design", "robustness", "performance", "time", ...
    caption: str
    build: Callable[[], Any]   # makes the matplotlib.figure.Figure
    load: str | None = None
    paper: str = ""      # the paper's figure(s), e.g. "Figure 18"; "" when the paper has none

    @cached_property
    def figure(self):
        """The matplotlib Figure (built once)."""
        return self.build()


def _ok(x) -> bool:
    return x is not None and not isinstance(x, Failure)


def _panels(items: dict, height=3.0):
    """One panel per item side by side, the row as wide as the report's text."""
    n = max(len(items), 1)
    width = F.TEXT_WIDTH if n > 1 else F.TEXT_WIDTH * 0.6
    fig, axes = F.new_figure(1, n, (width, height), sharex=False)
    return fig, axes[0]


def _model_figures(result):
    conv = result.mesh_convergence or {}
    if len(conv) < 2:
        return []
    ns = sorted(conv)
    fig = partial(F.plot_mesh_convergence, conv)
    return [FigureEntry("mesh_convergence", "model", "Mesh convergence: relative change of the "
                        f"first natural frequencies against {ns[-1]} elements.", fig)]


def _design_figures(result):
    modes = {n: o.modes for n, o in result.controllers.items() if o.modes}
    if not modes:
        return []
    fig = partial(F.plot_closed_loop_damping, modes)
    return [FigureEntry("closed_loop_damping", "design", "Damping ratio of the closed-loop "
                        "modes on the nominal design model, per controller (free = open loop).",
                        fig)]


def _robustness_figures(result):
    rs = {k: v for k, v in result.robust_stability.items() if _ok(v)}
    if not rs:
        return []
    def fig():
        f, axes = _panels(rs)
        for ax, (name, m) in zip(axes, rs.items(), strict=True):
            F.plot_mu(m.omega, m.upper, m.lower, m.sigma_max, ax=ax,
                      title=f"{_NAMES.get(name, name)}: robust stability")
        return f

    return [FigureEntry("mu", "robustness", "\u03bc\u0394 upper bound (dashed), lower "
                        "bound (dotted) and the unstructured bound \u03c3\u0304 (solid) of the "
                        "closed loop's \u0394 channels; below 1 means robustly stable.", fig,
                        paper="Figure 18"), *_parameter_figures(result)]


def _parameter_figures(result):
    """Bars of the certified margin of each physical parameter alone, then all together."""
    per = getattr(result, "parameter_margins", None) or {}
    values = {}
    for ctrl, params in per.items():
        both = {**params, "all together": result.robust_stability.get(ctrl)}
        for path, m in both.items():
            lo = float(m.margin[0]) if _ok(m) else np.nan
            label = path.replace(".", "\n").replace("all together", "all\ntogether")
            values.setdefault(label, {})[ctrl] = lo if np.isfinite(lo) else np.nan
    if not values:
        return []
    fig = partial(F.plot_load_summary, values, ylabel="stability margin (x range)", scale=1.0)
    return [FigureEntry("parameter_margins", "robustness", "Certified robust-stability margin "
                        "(lower bound, in units of each range) of each uncertain physical "
                        "parameter alone and of all together, per controller; above 1: "
                        "robustly stable for that range.", fig)]


def _performance_figures(result):
    out = []
    band = tuple(result.study.analysis.band_rad_s)
    sens = {k: v for k, v in result.sensitivity.items() if k != "none" and _ok(v)}
    if sens:
        def weighted():
            f, axes = _panels(sens)
            for ax, (name, s) in zip(axes, sens.items(), strict=True):
                F.plot_weighted_sensitivity(s.omega, s.S_max, s.inv_weight, ax=ax, label=name,
                                            band=band)
            return f

        out.append(FigureEntry("weighted_sensitivity", "performance", "Largest "
                               "singular value of the sensitivity S (solid) and the inverse "
                               "performance weight 1/|w\u209a| (dashed); shaded: the band "
                               f"{band[0]:g}\u2013{band[1]:g} rad/s.", weighted,
                               paper="Figure 19"))

        def fig():
            f, axes = _panels(sens)
            for ax, (name, s) in zip(axes, sens.items(), strict=True):
                F.plot_sensitivity(s.omega, s.S_max, s.T_max, S_min=s.S_min, T_min=s.T_min,
                                   ax=ax, label=name)
            return f

        out.append(FigureEntry("sensitivity", "performance", "Singular values of "
                               "the sensitivity S (solid) and the complementary sensitivity "
                               "T = I \u2212 S (dashed) at the plant output; thin: smallest.",
                               fig, paper="Figure 20"))
    perf = {k: v for k, v in result.performance.items() if _ok(v)}
    if perf:
        def fig():
            f, axes = _panels(perf)
            for ax, (name, p) in zip(axes, perf.items(), strict=True):
                F.plot_performance(p.omega, p.nominal, p.upper, p.lower, ax=ax, band=band,
                                   label=name)
            return f

        out.append(FigureEntry("robust_performance", "performance", "Nominal performance "
                               "\u03c3\u0304(w\u209a S) (solid) and the robust-performance "
                               "\u03bc bounds (dashed upper, dotted lower); the paper reports "
                               "their maxima as 0.13 and 0.859.", fig))
    return out


def _time_figures(result):
    out = []
    rms = {}
    for lname, per in result.loads.items():
        rms[lname] = {c: o.tip_rms_m for c, o in per.items()}
        free = per.get("none")
        if free is None:
            continue
        nums = PAPER_FIGURES.get(lname)
        ctrls = [c for c in TIME_CONTROLLERS if c in per]
        for c in ctrls:
            fig = partial(F.plot_node_responses, free.result, per[c].result, label=c)
            paper = f"Figure {nums[0]}" if nums and c == "H2" else ""
            out.append(FigureEntry(f"nodes_{lname}_{c}", "time", "Displacement and "
                                   f"rotation of every node under the {_load(lname)} load, free "
                                   f"beam (dotted) and {_NAMES.get(c, c)} (solid).", fig, lname,
                                   paper))
        if ctrls:
            fig = partial(_tip_figure, free.result, {c: per[c].result for c in ctrls})
            refs = []
            if nums:
                refs = [str(n) for n, c in ((nums[1], "H2"), (nums[2], "Hinf")) if c in ctrls]
            paper = ("Figures " + " and ".join(refs) if len(refs) > 1 else
                     f"Figure {refs[0]}" if refs else "")
            out.append(FigureEntry(f"tip_{lname}", "time", "The free end under the "
                                   f"{_load(lname)} load, free (dotted) and controlled (solid).",
                                   fig, lname, paper))
        vctrls = {c: per[c].result for c in ("H2", "Hinf", "DVF") if c in per}
        if vctrls:
            fig = partial(F.plot_voltages, vctrls, limit=result.study.analysis.voltage_limit)
            out.append(FigureEntry(f"voltage_{lname}", "time", "Applied actuator voltages "
                                   f"under the {_load(lname)} load against the "
                                   f"\u00b1{result.study.analysis.voltage_limit:g} V limit "
                                   "(red dashed).", fig, lname))
    if rms:
        fig = partial(F.plot_load_summary, rms)
        out.insert(0, FigureEntry("tip_rms", "time", "Tip displacement RMS per load and "
                                  "controller.", fig))
    return out


def _tip_figure(free, results: dict):
    """The free end under one load: a row per controller (against the free beam)."""
    fig, axes = F.new_figure(len(results), 2, (F.TEXT_WIDTH, 1.9 * len(results) + 0.5))
    for row, (c, r) in enumerate(results.items()):
        F.plot_tip_response(free, r, label=c, axes=axes[row])
        F._title(axes[row, 0], _NAMES.get(c, c))
    return fig


def _load(name: str) -> str:
    return name.replace("_", " ")


def study_figures(result) -> list[FigureEntry]:
    """Every figure of the report of ``result`` (a StudyResult), in report order."""
    out = []
    for part in (_model_figures, _design_figures, _robustness_figures, _performance_figures,
                 _time_figures):
        out.extend(part(result))
    return out


def finite(x) -> np.ndarray:
    """Array with non-finite values replaced by NaN (for plotting)."""
    a = np.asarray(x, float)
    return np.where(np.isfinite(a), a, np.nan)
