"""The report's Ks design section and its performance section: nominal and robust performance
of every controller, and what no controller can do (best possible level per specification)."""

from __future__ import annotations

from ._html_base import esc, table
from .comparison import fmt, get

__all__ = ["ks_body", "mu_body", "performance_body"]

_SPEC_TEXT = {"vibration": "vibration band-pass at mode 1 (the study's default)",
              "paper": "the paper's Eq. 3.26"}


def ks_body(s: dict, result) -> str:
    """Section "Ks": the mixed-sensitivity design (paper Section 3.5)."""
    study = result.study
    c = get(s, "controllers.Ks") or {}
    if not study.ks.enabled:
        return "<p>Not designed in this study (disabled: <code>ks.enabled = false</code>).</p>"
    err = (s.get("errors") or {}).get("Ks") or c.get("error")
    if err:
        return (f'<div class="status bad"><b>The Ks design failed</b>: {esc(err)}. Every '
                "result that needs this controller is left out.</div>")
    ks = s.get("ks") or {}
    lines = [("\u03b3 optimal", fmt(ks.get("gamma_opt"))),
             ("\u03b3 bracket (lower end proven infeasible)", fmt(ks.get("gamma_bracket"))),
             ("\u03b3 design", fmt(ks.get("gamma"))),
             ("\u2016[w\u209a S; w\u1d64 K S]\u2016\u221e achieved", fmt(ks.get("achieved"))),
             ("order", fmt(c.get("order"))),
             ("nominal closed loop stable", fmt(c.get("stable")))]
    text = ("<p>The paper's own H\u221e design (Section 3.5): mixed sensitivity, minimizing "
            "\u2016[w\u209a S; w\u1d64 K S]\u2016\u221e on the actuator-to-sensor plant G, "
            "S = (I \u2212 G K)<sup>\u22121</sup> (positive feedback u = K y), with the study's "
            f"performance weight w\u209a and w\u1d64 = 1/{study.ks.effort:g}: a 1 V disturbance "
            f"on a sensor may command at most {study.ks.effort:g} V on an actuator. Designed "
            f"at {study.ks.backoff:g} times the optimal \u03b3.</p>")
    return text + table(["quantity", "value"], [(esc(a), esc(b)) for a, b in lines],
                        numeric=(1,))


def _per_controller_rows(s: dict) -> list:
    nom = get(s, "nominal_performance.per_controller") or {}
    rob = get(s, "robust_performance.per_controller") or {}
    rows = []
    for name in rob:
        n, r = nom.get(name) or {}, rob.get(name) or {}
        if "error" in r:
            rows.append((esc(name), esc(r["error"]), "", "", ""))
            continue
        rows.append((esc(name), esc(fmt(n.get("peak"))), esc(fmt(n.get("peak_band"))),
                     esc(fmt(r.get("peak"))), esc(fmt(r.get("peak_band")))))
    return rows


def _limit_rows(s: dict) -> list:
    rows = []
    for spec, b in (get(s, "nominal_performance.best_possible") or {}).items():
        if "error" in b:
            rows.append((esc(_SPEC_TEXT.get(spec, spec)), esc(b["error"]), "", ""))
            continue
        verdict = ("impossible for every controller, whatever its effort"
                   if b.get("plant_forced") else
                   "impossible for every controller within the effort weight"
                   if b.get("impossible") else
                   "achievable" if b.get("achievable") else "undecided")
        rows.append((esc(_SPEC_TEXT.get(spec, spec)), esc(fmt(b.get("bounds"))),
                     esc(fmt(b.get("analytic"))), esc(verdict)
                     + (f"<br><small>{esc(b['reason'])}</small>" if b.get("reason") else "")))
    return rows


def performance_body(s: dict, result, figs) -> str:
    """Section "Performance": every controller's peaks, then the best possible levels."""
    band = result.study.analysis.band_rad_s
    w = result.study.weights
    text = ("<p>Weight: " + ("the paper's Eq. 3.26." if w.performance == "paper" else
                             f"vibration-suppression band-pass, gain {w.performance_gain:g} at "
                             "the first mode (Eq. 3.26 cannot be met with the rate sensor: see "
                             "below).") + " The paper reports 0.13 (nominal) and 0.859 (robust, "
            "\u03bc) for its Ks controller.</p>")
    per = table(["controller", "\u2016w\u209a S\u2016\u221e whole axis", f"band {fmt(list(band))}",
                 "\u03bc peak [lower, upper] whole axis", "band"],
                _per_controller_rows(s), numeric=(1, 2, 3, 4))
    effort = result.study.ks.effort
    lim = ("<h3>What no controller can do</h3><p>Certified bounds on the best achievable "
           "inf<sub>K</sub> \u2016[w\u209a S; w\u1d64 K S]\u2016\u221e over all stabilizing "
           f"controllers, w\u1d64 = 1/{effort:g}: the lower end is a level the H\u221e synthesis "
           "proves infeasible, the upper end the norm of a certified optimal design; the "
           "plant-forced bound holds for every controller whatever its effort (with the rate "
           "sensor G(0) = 0, so S(0) = I and \u2016w\u209a S\u2016\u221e \u2265 "
           "|w\u209a(0)|). A level below 1 is achievable, a lower bound \u2265 1 proves the "
           "specification impossible.</p>"
           + table(["specification", "best possible [lower, achieved]", "plant-forced bound",
                    "verdict"], _limit_rows(s), numeric=(1, 2)))
    return text + per + lim + figs("performance")


def _worst_rows(s: dict) -> list:
    wc = get(s, "robust_performance.worst_case_gain") or {}
    g = wc.get("gamma_opt")
    rows = []
    for name, (lo, hi) in (wc.get("per_controller") or {}).items():
        ok = isinstance(hi, float) and isinstance(g, float) and hi <= 1.1 * g
        rows.append((esc(name), esc(fmt([lo, hi])),
                     esc(fmt([lo / g, hi / g]) if isinstance(g, float) and isinstance(lo, float)
                         else "\u2014"), esc("holds" if ok else "fails")))
    return rows


def mu_body(s: dict, result) -> str:
    """Section "mu": the D-K iteration and every controller's worst-case gain."""
    m = s.get("musyn")
    if not result.study.musyn.enabled:
        return ("<p>Not designed in this study (<code>musyn.enabled = false</code>; "
                "<code>examples/robust-performance.toml</code> turns it on).</p>")
    err = (s.get("errors") or {}).get("mu")
    if err or m is None:
        return f'<div class="status bad"><b>The \u03bc-synthesis failed</b>: {esc(err)}.</div>'
    its = [(str(i), esc(fmt(it["mu"])), esc(fmt(it["gamma"])), esc(str(it["controller_order"])),
            esc(fmt(it["fit_orders"][:4] if it["fit_orders"] else "\u2014")),
            esc(fmt(it["elapsed_s"], 3))) for i, it in enumerate(m["iterations"])]
    red = m.get("reduced") or {}
    order = red.get("order", "\u2014")
    text = (f"<p>D\u2013K iteration (<code>sb.musyn</code>) on the design channels with the "
            f"study's uncertainty, for robust performance at level {fmt(m['level'])} "
            f"({result.study.musyn.level:g} \u03b3<sub>opt</sub>): certified real "
            f"\u03bc of the final loop {fmt(m['mu'])} at {fmt(m['peak_frequency_rad_s'])} "
            f"rad/s (real parameters treated as complex: {fmt(m['complex_mu_upper'])}); "
            f"{m['order']} states, reduced to {order} "
            f"(\u03bc {fmt(red.get('mu'))}, stable {fmt(red.get('stable'))}). "
            f"Stopped: {esc(m['stop_reason'])}.</p>")
    wc = ("<h3>Worst-case gain over the box</h3><p>The study's robust-performance "
          "specification: \u2016T<sub>zw</sub>\u2016\u221e \u2264 1.1 \u03b3<sub>opt</sub> "
          "for every plant in the box (<code>sb.wcgain</code>: certified upper bound by "
          "skewed \u03bc, lower bound by a rebuilt perturbation).</p>"
          + table(["controller", "worst-case gain [lower, upper]", "in \u03b3_opt",
                   "\u2264 1.1 \u03b3_opt"], _worst_rows(s), numeric=(1, 2)))
    return (text + table(["iteration", "\u03bc [lower, upper]", "K-step \u03b3", "K order",
                          "D fit orders", "time (s)"], its, numeric=(1, 2, 3, 5)) + wc)
