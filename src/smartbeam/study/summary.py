"""The headline numbers of a study as a JSON-ready nested dict (``summary.json``)."""

from __future__ import annotations

import numpy as np

from ..errors import Failure
from ..systems._ss import held_system
from .error_texts import error_texts
from .jsonable import jsonable

__all__ = ["summarize"]


_NAN3 = {"mass": np.nan, "damping": np.nan, "stiffness": np.nan}


def _margin(m):
    if m is None or isinstance(m, Failure):
        return {"margin": [np.nan, np.nan], "critical_frequency_rad_s": np.nan,
                "destabilizing": dict(_NAN3), "destabilizing_delta": dict(_NAN3),
                "physical": None, "error": str(m) if m else "not computed"}
    d = m.destabilizing or {}
    pct = getattr(m, "destabilizing_percent", None) or {}
    units = getattr(m, "units", None)
    if units:       # physical parameters: keyed by path, with SI values and units
        dd = m.destabilizing_delta or {}
        return {"margin": list(m.margin), "critical_frequency_rad_s": m.critical_frequency,
                "destabilizing": {k: pct.get(k, np.nan) for k in units},
                "destabilizing_delta": {k: dd.get(k, np.nan) for k in units},
                "destabilizing_value": {k: d.get(k, np.nan) for k in units},
                "units": dict(units), "physical": getattr(m, "physical", None),
                "guaranteed": bool(getattr(m, "guaranteed", False)),
                "certified_level": getattr(m, "certified_level", np.nan)}
    return {"margin": list(m.margin), "critical_frequency_rad_s": m.critical_frequency,
            "destabilizing": {k: pct.get(k, np.nan) for k in ("mass", "damping", "stiffness")},
            "destabilizing_delta": {k: d.get(k, np.nan) for k in ("mass", "damping",
                                                                  "stiffness")},
            "physical": getattr(m, "physical", None),
            "guaranteed": bool(getattr(m, "guaranteed", False)),
            "certified_level": getattr(m, "certified_level", np.nan)}


def _sampling(s):
    """The Monte Carlo cross-check of a robust-stability margin (``sample_robustness``)."""
    if s is None or isinstance(s, Failure):
        return {"samples": 0, "error": str(s) if s else "not computed"}
    return {"samples": int(len(s.deltas)), "unstable": int(s.n_unstable),
            "smallest_unstable_box": s.unstable_size,
            "inside_certified_margin_unstable": s.margin_violations,
            "consistent": s.consistent,
            "largest_real_part": float(s.worst_stability["max_real"])}


def _performance(p, key):
    if p is None or isinstance(p, Failure):
        peak = np.nan if key == "nominal" else [np.nan, np.nan]
        return {"peak": peak, "peak_band": peak, "error": str(p) if p else "not computed"}
    band = p.band_peaks or {}
    if key == "nominal":
        return {"peak": p.nominal_peak, "peak_frequency_rad_s": p.nominal_peak_frequency,
                "peak_band": band.get("nominal", np.nan), "band_rad_s": p.band,
                "holds": p.nominal_performance}
    return {"peak": [p.peak_lower, p.peak_upper], "peak_frequency_rad_s": p.peak_frequency,
            "peak_band": [band.get("mu_lower", np.nan), band.get("mu_upper", np.nan)],
            "unstructured_peak": p.sigma_peak, "band_rad_s": p.band,
            "holds": p.robust_performance,
            "guaranteed": bool(getattr(p, "guaranteed", False)),
            "certified_level": getattr(p, "certified_level", np.nan)}


def _best_possible(result) -> dict:
    """spec -> [certified lower bound, achieved] of inf_K ||[w_p S; w_u K S]||_inf, with the
    plant-forced bound and its reason; "achieved" is the optimal mixed-sensitivity design's
    norm (the study's Ks, designed at a back-off, reaches ``ks.achieved``)."""
    out = {}
    for spec, lim in (getattr(result, "limits", None) or {}).items():
        if isinstance(lim, Failure):
            out[spec] = {"bounds": [np.nan, np.nan], "error": str(lim)}
            continue
        out[spec] = {"bounds": [lim.lower, lim.achieved], "analytic": lim.analytic,
                     "analytic_frequency_rad_s": lim.analytic_frequency,
                     "reason": lim.reason if lim.analytic > 1e-9 else None,
                     "impossible": bool(lim.lower >= 1 or lim.analytic >= 1),
                     "plant_forced": bool(lim.analytic >= 1),
                     "achievable": bool(lim.achieved < 1)}
    return out


def _musyn(result) -> dict | None:
    r = getattr(result, "musyn", None)
    if r is None:
        return None
    red = r.reduced
    return {"level": r.level, "mu": [r.mu_lower, r.mu_upper],
            "peak_frequency_rad_s": r.peak_frequency,
            "complex_mu_upper": r.complex_mu_upper, "stop_reason": r.stop_reason,
            "order": _held_order(r), "reduced": None if red is None else {
                "order": red.order, "stable": red.stable, "mu": [red.mu_lower, red.mu_upper],
                "error_bound": red.error_bound},
            "iterations": [{"mu": [it.mu_lower, it.mu_upper], "gamma": it.gamma,
                            "controller_order": it.controller_order,
                            "fit_orders": list(it.fit_orders), "elapsed_s": it.elapsed}
                           for it in r.iterations]}


def _held_order(r) -> int:
    """States of the full mu controller (without building the StateSpace)."""
    return int(held_system(r, "K").nstates)


def _worst_case(result) -> dict:
    g = getattr(result, "gamma_opt", None)
    out = {}
    for name, w in (getattr(result, "worst_case", None) or {}).items():
        out[name] = ([np.nan, np.nan] if isinstance(w, Failure) else [w.lower, w.upper])
    return {"per_controller": out, "gamma_opt": g if g is not None else np.nan,
            "specification_gamma_opt": 1.1} if out else {}


def _ks(result) -> dict:
    ks = getattr(result, "ks", None)
    if ks is None:
        return {"gamma": np.nan, "gamma_opt": np.nan, "achieved": np.nan,
                "gamma_bracket": [np.nan, np.nan]}
    return {"gamma": ks.gamma, "gamma_opt": ks.gamma_opt, "achieved": ks.achieved,
            "gamma_bracket": list(ks.gamma_bracket), "effort_v_per_v": result.study.ks.effort}


def _loads(result) -> dict:
    out = {}
    for lname, per in result.loads.items():
        out[lname] = {c: {"tip_peak_m": o.tip_peak_m, "tip_rms_m": o.tip_rms_m,
                          "rms_reduction": o.rms_reduction, "peak_reduction": o.peak_reduction,
                          "voltage_peak_v": o.voltage_peak_v,
                          "voltage_command_peak_v": o.voltage_command_peak_v,
                          "saturated_fraction": o.saturated_fraction}
                      for c, o in per.items()}
    return out


def _sampling_notes(result) -> dict:
    """Per controller, the simulation's sampling caveat (a controller pole beyond the
    Nyquist frequency of the study's dt), "" when there is none."""
    notes: dict = {}
    for per in result.loads.values():
        for c, o in per.items():
            note = getattr(o.result, "sampling_note", "")
            if note or c not in notes:
                notes[c] = note or notes.get(c, "")
    return notes


def summarize(result) -> dict:
    """Nested dict of every headline number, with units in the key names."""
    head = "Hinf" if "Hinf" in result.robust_stability else "H2"
    ctrl = {name: {"stable": o.stable, "order": o.order, "h2_norm": o.h2_norm,
                   "hinf_norm": o.hinf_norm,
                   "error": None if o.error is None else str(o.error),
                   "modes_hz_zeta": [list(m) for m in o.modes]}
            for name, o in result.controllers.items()}
    h2 = result.h2
    hinf = result.hinf
    perf = result.performance.get(head)
    out = {
        "natural_frequencies_hz": result.frequencies_hz,
        "truth_natural_frequencies_hz": result.truth_frequencies_hz,
        "mesh_convergence_hz": {str(k): v for k, v in result.mesh_convergence.items()},
        "h2": {"norm": h2.norm if h2 else np.nan, "achieved": h2.achieved if h2 else np.nan},
        "ks": _ks(result),
        "musyn": _musyn(result),
        "hinf": {"gamma": hinf.gamma if hinf else np.nan,
                 "gamma_opt": hinf.gamma_opt if hinf else np.nan,
                 "achieved": hinf.achieved if hinf else np.nan,
                 "gamma_bracket": list(hinf.gamma_bracket) if hinf else [np.nan, np.nan]},
        "controllers": ctrl,
        "robust_stability": {"controller": head, **_margin(result.robust_stability.get(head)),
                             "per_controller": {k: _margin(v) for k, v in
                                                result.robust_stability.items()},
                             "sampling": {k: _sampling(v) for k, v in
                                          (getattr(result, "sampling", None) or {}).items()}},
        "nominal_performance": {"controller": head, **_performance(perf, "nominal"),
                                "per_controller": {k: _performance(v, "nominal") for k, v in
                                                   result.performance.items()},
                                "best_possible": _best_possible(result)},
        "robust_performance": {"controller": head, **_performance(perf, "robust"),
                               "per_controller": {k: _performance(v, "robust") for k, v in
                                                  result.performance.items()},
                               **({"worst_case_gain": _worst_case(result)}
                                  if getattr(result, "worst_case", None) else {})},
        "loads": _loads(result),
        "simulation_sampling_notes": _sampling_notes(result),
        "spillover": {"stable": all(v.stable for k, v in result.spillover.items()
                                    if k in ("H2", "Hinf", "Ks")),
                      "per_controller": {k: {"stable": v.stable,
                                             "max_real_part": v.max_real_part}
                                         for k, v in result.spillover.items()}},
        "claims": [{"claim": c.text, "holds": c.holds, "detail": c.detail,
                    "verdict": c.verdict or ("holds" if c.holds else "fails")}
                   for c in result.claims],
        "assumptions": list(result.assumptions),
        **({"parameter_margins": {c: {p: _margin(m) for p, m in per.items()}
                                  for c, per in result.parameter_margins.items()}}
           if getattr(result, "parameter_margins", None) else {}),
        "errors": error_texts(result.errors),
        "timings_s": dict(result.timings_s),
        "provenance": dict(result.provenance),
    }
    return jsonable(out)
