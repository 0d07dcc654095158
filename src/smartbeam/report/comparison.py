"""Paper versus this run: each number or claim of Stavroulakis et al. (2004) beside ours.

Every row says what the paper reports, what this run computed, whether they agree and which
assumption (``Study.assumptions()``, ``docs/paper-reproduction.md``) explains a
difference. Works on the ``summary.json`` dict, so the report and the file never disagree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..study.assumptions import piezo_texts
from ..systems._ss import held_system

__all__ = ["Row", "paper_comparison", "fmt", "get"]


@dataclass(frozen=True)
class Row:
    """One line of the comparison table."""

    quantity: str
    paper: str
    ours: str
    agrees: bool | None      # None: the paper gives no number to compare with
    why: str


def get(d, path: str, default=None):
    """``d["a"]["b"]`` for ``path = "a.b"``; ``default`` when any key is missing."""
    for k in path.split("."):
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def _num(x) -> float:
    if isinstance(x, bool) or x is None:
        return math.nan
    if isinstance(x, str):
        return {"inf": math.inf, "-inf": -math.inf}.get(x, math.nan)
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def fmt(x, digits: int = 4, unit: str = "") -> str:
    """Human formatting of a number, a [lower, upper] pair, "inf"/"nan" or None."""
    if x is None:
        return "\u2014"
    if isinstance(x, list | tuple):
        inner = ", ".join(fmt(v, digits) for v in x)
        return f"[{inner}]" + (f" {unit}" if unit else "")
    if isinstance(x, bool):
        return "yes" if x else "no"
    v = _num(x)
    if math.isnan(v):
        return "n/a" if not isinstance(x, str) or x == "nan" else str(x)
    if math.isinf(v):
        s = "\u221e" if v > 0 else "\u2212\u221e"
    elif v != 0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
        s = f"{v:.{digits - 1}e}"
    else:
        s = f"{v:.{digits}g}"
    return s + (f" {unit}" if unit else "")


def _weight_text(result) -> tuple[str, float]:
    """Which performance weight the run used, and |w_p(j band_high)|."""
    w = result.study.weights
    hi = float(result.study.analysis.band_rad_s[1])
    try:
        from ..systems.weight import weight_magnitude

        # the held recipe, so that the report does not build (and import) python-control
        mag = float(weight_magnitude(held_system(result, "weight"))(np.array([hi]))[0])
    except Exception:  # noqa: BLE001 - a weight that cannot be evaluated only loses a note
        mag = math.nan
    if w.performance == "paper":
        return "the paper's w_p (Eq. 3.26)", mag
    return ("a vibration-suppression band-pass weight (not Eq. 3.26, which no stabilizing "
            "controller meets with a rate sensor)"), mag


def paper_comparison(summary: dict, result) -> list[Row]:
    """The rows of "Paper versus this run" (see module docstring)."""
    rows: list[Row] = []
    spec = result.study.beam
    same = spec.n_elements == 4 and len(spec.patches) == 4
    rows.append(Row("Beam model", "Table 1 beam, 4 Euler\u2013Bernoulli elements, four "
                    "patch pairs", f"{spec.n_elements} {spec.theory} elements, "
                    f"{len(spec.patches)} patch pairs", same,
                    ("Same model. " if same else "") + " ".join(piezo_texts(spec))))
    f = summary.get("natural_frequencies_hz") or []
    rows.append(Row("Natural frequencies", "not reported", fmt(f[:4], 4, "Hz"), None,
                    "Modes 5 and up of a 4-element mesh are mesh artefacts (see mesh "
                    "convergence); the truth model checks spillover."))
    rows.append(Row("H\u2082 controller", "designed (Figure 3), norm not reported",
                    f"\u2016T_zw\u2016\u2082 = {fmt(get(summary, 'h2.norm'))}", None,
                    f"Disturbances at every node, {result.study.weights.sensor_noise:g} V "
                    f"sensor noise, voltage weight {result.study.weights.voltage_weight:g} m/V "
                    "(not in the paper)."))
    rows.append(Row("H\u221e controller", "suboptimal (Eq. 3.30), \u03b3 not reported",
                    f"\u03b3 = {fmt(get(summary, 'hinf.gamma'))} "
                    f"(\u03b3_opt {fmt(get(summary, 'hinf.gamma_opt'))}, achieved "
                    f"{fmt(get(summary, 'hinf.achieved'))})", None,
                    f"Designed at {result.study.hinf.backoff:g} \u00d7 \u03b3_opt (the paper "
                    "gives no back-off)."))
    margin = get(summary, "robust_stability.margin")
    lo = _num(margin[0]) if isinstance(margin, list) else math.nan
    ctrl = get(summary, "robust_stability.controller", "Hinf")
    u = result.study.uncertainty
    rows.append(Row(f"Robust stability ({ctrl})", "\u03bc upper bound < 1 at every "
                    "frequency (Figure 18)", f"margin {fmt(margin)} (margin = 1/peak \u03bc)",
                    None if math.isnan(lo) else lo > 1, f"Uncertainty \u00b1{100 * u.mass:g} "
                    f"% mass, \u00b1{100 * u.damping:g} % damping, \u00b1{100 * u.stiffness:g} % "
                    "stiffness (the paper gives no values)."))
    unstr = get(summary, "robust_performance.unstructured_peak")
    rows.append(Row("Unstructured bound", "also below 1, but pessimistic (Figure 18)",
                    f"robust-performance \u03c3\u0304 peak {fmt(unstr)}", None,
                    "The scaling of \u03c3\u0304 depends on the factorization of the "
                    "uncertain matrices (balanced here); the paper's is not given."))
    wtext, mag = _weight_text(result)
    hi = result.study.analysis.band_rad_s[1]
    pc = "Ks" if "Ks" in (get(summary, "robust_performance.per_controller") or {}) else None
    nkey = f"nominal_performance.per_controller.{pc}" if pc else "nominal_performance"
    rkey = f"robust_performance.per_controller.{pc}" if pc else "robust_performance"
    who = pc or get(summary, "nominal_performance.controller", "Hinf")
    nom, nom_b = get(summary, f"{nkey}.peak"), get(summary, f"{nkey}.peak_band")
    best = get(summary, f"nominal_performance.best_possible.{result.study.weights.performance}"
               ) or {}
    best_text = (f"; best possible for every controller {fmt(best.get('bounds'))} "
                 f"(w\u1d64 = 1/{result.study.ks.effort:g})" if best.get("bounds") else "")
    rows.append(Row(f"Nominal performance peak ({who})", "0.13",
                    f"{fmt(nom)} (whole axis), "
                    f"{fmt(nom_b)} (band {fmt(list(result.study.analysis.band_rad_s))} rad/s)"
                    + best_text,
                    _close(nom_b, 0.13) if result.study.weights.performance == "paper" else None,
                    f"This run uses {wtext}. With Eq. 3.26, |w\u209a(0)| = 1000 and S(0) = I "
                    "for a rate sensor, so the whole-axis peak is \u2265 1000 for every "
                    "controller (proven: Performance, What no controller can do); 0.13 = "
                    f"|w\u209a(j{hi:g})| of Eq. 3.26 points to a grid ending at {hi:g} rad/s"
                    + (f" (here |w\u209a(j{hi:g})| = {fmt(mag, 3)})." if not math.isnan(mag)
                       else ".")))
    rp, rp_b = get(summary, f"{rkey}.peak"), get(summary, f"{rkey}.peak_band")
    rows.append(Row(f"Robust performance peak ({who})", "0.859",
                    f"{fmt(rp)} (whole axis), {fmt(rp_b)} "
                    "(band)", None, "Depends on the weight and the uncertainty, neither of "
                    "which the paper's number can be traced to (see above)."))
    rows.append(Row("\u03c3\u0304(S) below 1/|w\u209a|", "at all frequencies (Figure 19)",
                    fmt(get(summary, "nominal_performance.holds")), get(
                        summary, "nominal_performance.holds"), "Equivalent to nominal "
                    "performance peak < 1 with the weight used."))
    stab = {c: get(summary, f"controllers.{c}.stable") for c in ("H2", "Hinf", "Ks", "mu")
            if get(summary, f"controllers.{c}") is not None}
    rows.append(Row("Closed-loop stability", "both strategies asymptotically stable",
                    ", ".join(f"{c}: {fmt(v)}" for c, v in stab.items()),
                    all(v is True for v in stab.values()), "Nominal design model."))
    rows.extend(_load_rows(summary, result))
    spill = get(summary, "spillover.stable")
    rows.append(Row("Spillover", "avoided (higher modes not destabilized)",
                    f"truth model ({result.study.analysis.truth_elements} elements) closed "
                    f"loop stable: {fmt(spill)}", spill if isinstance(spill, bool) else None,
                    "The paper does not say how spillover was checked; here the controllers "
                    "close the loop on a finer mesh."))
    return rows


def _close(x, ref, rtol=0.05):
    v = _num(x)
    return None if math.isnan(v) else abs(v - ref) <= rtol * ref


def _load_rows(summary, result):
    loads = summary.get("loads") or {}
    red = []
    for lname, per in loads.items():
        parts = [f"{c} {fmt(get(per, f'{c}.rms_reduction'), 3)}\u00d7"
                 for c in ("H2", "Hinf", "Ks", "mu") if c in per]
        red.append(f"{lname.replace('_', ' ')}: {', '.join(parts)}")
    vmax = max((_num(get(per, f"{c}.voltage_peak_v")) for per in loads.values() for c in per
                if c != "none"), default=math.nan)
    limit = result.study.analysis.voltage_limit
    allred = all(_num(get(per, f"{c}.rms_reduction")) > 1 for per in loads.values()
                 for c in ("H2", "Hinf", "Ks", "mu") if c in per)
    return [
        Row("Vibration reduced under the four loads", "yes (Figures 6\u201317, no numbers)",
            "tip RMS reduced by " + "; ".join(red), allred if loads else None,
            "Load amplitudes, pulse lengths and frequencies are not in the paper (assumptions "
            "list)."),
        Row("Actuator voltages", "\u00b1500 V allowed", f"largest applied {fmt(vmax, 4, 'V')}",
            None if math.isnan(vmax) else vmax <= limit * (1 + 1e-12),
            "Saturation is simulated: commanded voltages above the limit are clipped."),
    ]
