"""The study report: one self-contained ``report.html`` (figures embedded as base64 PNG).

Order: the summary table first, then the paper's order: model and frequencies (with mesh
convergence), H2 design, H-infinity design, the Ks mixed-sensitivity design, robustness
(Figure 18), performance (Figures 19-20), time responses (Figures 6-17 and the voltages),
spillover, "Paper versus this run", the claims, the assumptions, and a closing note. No
scripts, no external resources.
"""

from __future__ import annotations

import base64
import datetime as _dt
import io

from ..study.result import error_texts
from ._html_base import esc, table, yes
from .comparison import fmt, get, paper_comparison
from .figures import DPI
from .html_performance import ks_body, mu_body, performance_body
from .parameters import parameter_html, physical_intro

__all__ = ["render_html", "figure_png", "CSS"]

CSS = """
body{font:15px/1.5 -apple-system,"Segoe UI",Helvetica,Arial,sans-serif;color:#1d1d1f;
max-width:1040px;margin:0 auto;padding:24px 28px 64px;background:#fff}
h1{font-size:26px;margin:0 0 4px}h2{font-size:20px;margin:36px 0 8px;padding-top:8px;
border-top:1px solid #ddd}h3{font-size:16px;margin:20px 0 6px}
.sub{color:#555;margin:0 0 14px}.status{padding:10px 14px;border-radius:6px;margin:12px 0}
.ok{background:#e8f5e9;border:1px solid #a5d6a7}.warn{background:#fff8e1;border:1px solid
#ffe082}.bad{background:#fdecea;border:1px solid #f5a9a3}
table{border-collapse:collapse;margin:8px 0 14px;font-size:14px;width:100%}
th,td{border-bottom:1px solid #e3e3e3;padding:4px 8px;text-align:left;vertical-align:top}
th{background:#f6f6f6;font-weight:600}td.n{font-variant-numeric:tabular-nums;
white-space:nowrap}figure{margin:14px 0 22px}figure img{display:block;max-width:100%;
height:auto;border:1px solid #eee;box-sizing:border-box}
figcaption{font-size:13px;color:#444;margin-top:4px}
.yes{color:#1b7f3b;font-weight:600}.no{color:#b3261e;font-weight:600}.na{color:#777}
nav{font-size:13px;margin:10px 0 0}nav a{margin-right:12px;color:#1f5fa8}
code{font-size:13px;background:#f4f4f4;padding:0 3px}small{color:#666}
"""

_SECTIONS = (("summary", "Summary"), ("model", "Model and natural frequencies"),
             ("h2", "H\u2082 design"), ("hinf", "H\u221e design"),
             ("ks", "Ks: mixed-sensitivity design"), ("mu", "\u03bc-synthesis"),
             ("robustness", "Robust stability"), ("performance", "Performance"),
             ("time", "Time responses"), ("spillover", "Spillover"),
             ("paper", "Paper versus this run"), ("claims", "Claims"),
             ("assumptions", "Assumptions"), ("closing", "Closing note"))


def figure_png(fig, dpi=None) -> bytes:
    """PNG bytes of a matplotlib Figure (Agg, no pyplot)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi or DPI)
    return buf.getvalue()


_e, _yes, _table = esc, yes, table


def _figure(entry, png: bytes, number: int) -> str:
    """One numbered figure; the paper's figure number, when it has one, follows the caption."""
    data = base64.b64encode(png).decode("ascii")
    paper = f" The paper's {_e(entry.paper)}." if getattr(entry, "paper", "") else ""
    return (f'<figure id="fig-{_e(entry.name)}"><img alt="{_e(entry.caption)}" '
            f'src="data:image/png;base64,{data}"><figcaption><b>Figure {number}.</b> '
            f"{_e(entry.caption)}{paper} <small>(figures/{_e(entry.name)}.png)</small>"
            "</figcaption></figure>")


def _sampling_row(s: dict, head: str) -> tuple:
    """The Monte Carlo cross-check of the certified margin, as one summary row."""
    m = get(s, f"robust_stability.sampling.{head}") or {}
    if not m.get("samples"):
        return ("Monte Carlo cross-check of the margin", _e(m.get("error", "not computed")),
                "—")
    ok = {True: "none unstable inside the certified margin",
          False: f"{m.get('inside_certified_margin_unstable')} unstable INSIDE the certified "
                 "margin (a defect)", None: "no certified margin to check"}[m.get("consistent")]
    return (f"Monte Carlo cross-check ({head}): samples of the box, vertices included",
            f"{m['samples']} samples, {m['unstable']} unstable; {ok}", "—")


def _summary_rows(s: dict, result) -> list:
    f = s.get("natural_frequencies_hz") or []
    head = get(s, "robust_stability.controller", "Hinf")
    pct = get(s, "robust_stability.destabilizing", {}) or {}
    rows = [
        ("Natural frequencies, modes 1\u20134 (design model)", fmt(f[:4]), "Hz"),
        ("H\u2082: closed-loop \u2016T_zw\u2016\u2082", fmt(get(s, "h2.norm")), "m"),
        ("H\u221e: design \u03b3 (optimal \u03b3)", f"{fmt(get(s, 'hinf.gamma'))} "
         f"({fmt(get(s, 'hinf.gamma_opt'))})", "\u2014"),
        ("H\u221e: achieved \u2016T_zw\u2016\u221e", fmt(get(s, "hinf.achieved")), "\u2014"),
        (f"Robust stability margin [lower, upper] ({head})",
         fmt(get(s, "robust_stability.margin")), "\u00d7 uncertainty box"),
        ("Critical frequency", fmt(get(s, "robust_stability.critical_frequency_rad_s")),
         "rad/s"),
        _sampling_row(s, head),
        ("Destabilizing change: mass, damping, stiffness",
         ", ".join(fmt(pct.get(k), 3) for k in ("mass", "damping", "stiffness")), "%")
        if "units" not in (get(s, "robust_stability") or {}) else
        ("Destabilizing change", ", ".join(f"{k} {fmt(v, 3)}" for k, v in pct.items()), "%"),
        ("Nominal performance peak: whole axis, band",
         f"{fmt(get(s, 'nominal_performance.peak'))}, "
         f"{fmt(get(s, 'nominal_performance.peak_band'))}", "\u2014 (paper 0.13)"),
        ("Robust performance peak \u03bc [lower, upper]: whole axis; band",
         f"{fmt(get(s, 'robust_performance.peak'))}; "
         f"{fmt(get(s, 'robust_performance.peak_band'))}", "\u2014 (paper 0.859)"),
    ]
    for lname, per in (s.get("loads") or {}).items():
        parts = [f"{c} {fmt(get(per, f'{c}.rms_reduction'), 3)}\u00d7" for c in
                 ("DVF", "H2", "Hinf", "Ks", "mu") if c in per]
        v = max((get(per, f"{c}.voltage_peak_v") for c in per if c != "none"),
                key=lambda x: x if isinstance(x, int | float) else -1, default=None)
        rows.append((f"Tip RMS reduction, {lname.replace('_', ' ')} load (peak voltage)",
                     f"{', '.join(parts)} ({fmt(v, 4)} V)", "\u00d7 (V)"))
    rows.append((f"Spillover: truth model ({result.study.analysis.truth_elements} elements) "
                 "closed loop stable", fmt(get(s, "spillover.stable")), "\u2014"))
    claims = s.get("claims") or []
    rows.append(("Claims of the paper reproduced",
                 f"{sum(bool(c.get('holds')) for c in claims)} of {len(claims)}", "\u2014"))
    return [(_e(a), _e(b), _e(c)) for a, b, c in rows]


def _status(s: dict, result) -> str:
    errors = s.get("errors") or {}
    claims = s.get("claims") or []
    failed = [c for c in claims if not c.get("holds")]
    parts = []
    if errors:
        items = "".join(f"<li><b>{_e(k)}</b>: {_e(v)}</li>" for k, v in errors.items())
        parts.append(f'<div class="status bad"><b>Part of the study failed</b> (the rest was '
                     f"computed and is shown below):<ul>{items}</ul></div>")
    if failed:
        items = "".join(f"<li>{_e(c['claim'])}: {_e(c.get('detail', ''))}</li>" for c in failed)
        parts.append(f'<div class="status warn"><b>{len(failed)} of {len(claims)} claims do '
                     f"not hold in this run</b><ul>{items}</ul></div>")
    if not parts:
        parts.append(f'<div class="status ok"><b>All {len(claims)} claims of the paper hold '
                     "in this run.</b></div>")
    return "".join(parts)


def _section(key: str, body: str) -> str:
    title = dict(_SECTIONS)[key]
    return f'<section id="{key}"><h2>{_e(title)}</h2>{body}</section>'


def _model_inputs(spec) -> str:
    """The optional model inputs that are set (tip mass, per-patch d31), as a clause."""
    out = []
    if spec.tip_mass:
        out.append(f"a tip mass of {spec.tip_mass:g} kg")
    if spec.tip_inertia:
        out.append(f"a tip rotary inertia of {spec.tip_inertia:g} kg m\u00b2")
    out += [f"d31 = {p.d31:g} m/V on patch pair {i + 1}" for i, p in enumerate(spec.patches)
            if p.d31 is not None]
    return "".join(", " + _e(t) for t in out)


def _model_body(s, result, figs) -> str:
    f = list(s.get("natural_frequencies_hz") or [])
    ft = list(s.get("truth_natural_frequencies_hz") or [])
    n = max(len(f), min(len(ft), 8))
    rows = [(str(i + 1), fmt(f[i]) if i < len(f) else "\u2014",
             fmt(ft[i]) if i < len(ft) else "\u2014",
             fmt(100 * (f[i] / ft[i] - 1), 3) if i < len(f) and i < len(ft)
             and isinstance(f[i], float) and isinstance(ft[i], float) else "\u2014")
            for i in range(n)]
    spec = result.study.beam
    intro = (f"<p>The Table 1 beam, {spec.length:g} m long, {spec.n_elements} {spec.theory} "
             f"elements, {spec.boundary}, {len(spec.patches)} collocated sensor/actuator patch "
             f"pairs{_model_inputs(spec)}; the truth model has "
             f"{result.study.analysis.truth_elements} elements.</p>")
    conv = s.get("mesh_convergence_hz") or {}
    ctab = _table(["elements", "f1", "f2", "f3", "f4 (Hz)"],
                  [(_e(k), *(fmt(x, 6) for x in v[:4])) for k, v in conv.items()],
                  numeric=(1, 2, 3, 4)) if conv else ""
    return (intro + _table(["mode", "design model (Hz)", "truth model (Hz)", "difference (%)"],
                           rows, numeric=(1, 2, 3)) + "<h3>Mesh convergence</h3>" + ctab
            + figs("model"))


def _design_body(s, result, name, figs) -> str:
    c = get(s, f"controllers.{name}") or {}
    err = error_texts(result.errors or {}).get(name) or c.get("error")
    if err:
        return (f'<div class="status bad"><b>The {_e(name)} design failed</b>: {_e(err)}. '
                "Every result that needs this controller is left out; the rest of the study "
                "is shown.</div>")
    if not c:
        return "<p>Not designed in this study (disabled).</p>"
    if name == "H2":
        lines = [("\u2016T_zw\u2016\u2082 (optimal)", fmt(get(s, "h2.norm"))),
                 ("\u2016T_zw\u2016\u2082 (recomputed)", fmt(get(s, "h2.achieved")))]
        text = ("<p>H\u2082 (LQG) controller on the generalized plant of the paper's Figure 3: "
                "forces at "
                "every free node and sensor noise in, nodal displacements and weighted "
                "voltages out. Positive feedback u = K y.</p>")
    else:
        lines = [("\u03b3 optimal", fmt(get(s, "hinf.gamma_opt"))),
                 ("\u03b3 bracket", fmt(get(s, "hinf.gamma_bracket"))),
                 ("\u03b3 design", fmt(get(s, "hinf.gamma"))),
                 ("\u2016T_zw\u2016\u221e achieved", fmt(get(s, "hinf.achieved")))]
        text = (f"<p>Suboptimal H\u221e controller (Eq. 3.30) at {result.study.hinf.backoff:g} "
                f"times the optimal \u03b3, {_hinf_plant_text(result.study.hinf.setup)} "
                "Positive feedback u = K y.</p>")
    lines += [("order", fmt(c.get("order"))), ("nominal closed loop stable",
                                              fmt(c.get("stable"))),
              ("closed-loop \u2016T_zw\u2016\u2082, \u2016T_zw\u2016\u221e",
               f"{fmt(c.get('h2_norm'))}, {fmt(c.get('hinf_norm'))}")]
    modes = c.get("modes_hz_zeta") or []
    mt = _table(["mode", "frequency (Hz)", "damping ratio"],
                [(str(i + 1), fmt(m[0]), fmt(m[1], 3)) for i, m in enumerate(modes)],
                numeric=(1, 2))
    return (text + _table(["quantity", "value"], [(_e(a), _e(b)) for a, b in lines],
                          numeric=(1,)) + "<h3>Closed-loop modes</h3>" + mt
            + (figs("design") if name == "Hinf" else ""))


def _hinf_plant_text(setup: str) -> str:
    """Which plant the H-infinity design used (``hinf.setup``)."""
    if setup == "robust":
        return ("on the plant of the paper's Figure 5: the perturbation channels "
                "u<sub>\u0394</sub> \u2192 y<sub>\u0394</sub> are inside the objective "
                '(<code>hinf.setup = "robust"</code>), which treats the real parameters as an '
                "unstructured complex block.")
    return ("on the H\u2082 problem's channels (forces at every free node and sensor noise in, "
            "nodal displacements and weighted voltages out; "
            '<code>hinf.setup = "nominal"</code>), not on the paper\'s Figure 5; robustness is '
            "certified by \u03bc below.")


def _robust_body(s, result, figs) -> str:
    rows = []
    phys = bool(result.study.uncertainty.physical)
    for name, m in (get(s, "robust_stability.per_controller") or {}).items():
        if "error" in m:
            rows.append((_e(name), _e(m["error"]), "", "", ""))
            continue
        pct = m.get("destabilizing") or {}
        keys = list(pct) if "units" in m else ["mass", "damping", "stiffness"]
        rows.append((_e(name), _e(fmt(m.get("margin"))),
                     _e(fmt(m.get("critical_frequency_rad_s"))),
                     _e(", ".join((f"{k} " if "units" in m else "") + fmt(pct.get(k), 3)
                                  for k in keys)),
                     _e(fmt(m.get("physical")))))
    u = result.study.uncertainty
    text = (f"<p>Parametric uncertainty \u00b1{100 * u.mass:g} % mass, \u00b1{100 * u.damping:g} "
            f"% damping, \u00b1{100 * u.stiffness:g} % stiffness (real repeated scalars "
            "\u03b4\u2098, \u03b4\u039b, \u03b4\u2096, Eq. 3.16). Margin = 1/peak \u03bc: a "
            "margin above 1 means stable for the whole box; the upper end is attained by the "
            "destabilizing change shown (as percent of each matrix). \u03bc-analysis runs on "
            "the design model, as in the paper. " + _axis_text(s) + "</p>")
    text = physical_intro(result, _e, _axis_text(s)) if phys else text
    return text + _table(["controller", "margin [lower, upper]", "critical \u03c9 (rad/s)",
                          "destabilizing change (%)" if phys else
                          "destabilizing mass, damping, stiffness (%)", "physical"], rows,
                         numeric=(1, 2, 3)) + parameter_html(s, _table, _e) + figs("robustness")


def _axis_text(s) -> str:
    """Whether the margins are certified on the whole frequency axis or on the grid."""
    per = get(s, "robust_stability.per_controller") or {}
    done = {k: v for k, v in per.items() if "error" not in v}
    if done and all(v.get("guaranteed") for v in done.values()):
        return ("The margins' lower ends are certified on the whole frequency axis (interval "
                "certificates, <code>analysis.certify_axis = true</code>).")
    if any(v.get("guaranteed") for v in done.values()):
        ok = ", ".join(k for k, v in done.items() if v.get("guaranteed"))
        return (f"Certified on the whole frequency axis for {_e(ok)}; the others at the "
                "evaluated frequencies only.")
    return ("The lower ends are certified at the evaluated frequencies (the pole-aware grid, "
            "its refinements, 0 and \u221e), as MATLAB's robstab on a grid; a purely real "
            "\u03bc can peak between grid points (set <code>analysis.certify_axis = "
            "true</code> for a whole-axis certificate).")


def _time_body(s, result, figs) -> str:
    rows = []
    for lname, per in (s.get("loads") or {}).items():
        for c, o in per.items():
            rows.append((_e(lname.replace("_", " ")), _e(c), fmt(1e3 * o["tip_peak_m"])
                         if isinstance(o["tip_peak_m"], float) else _e(fmt(o["tip_peak_m"])),
                         fmt(1e3 * o["tip_rms_m"]) if isinstance(o["tip_rms_m"], float)
                         else _e(fmt(o["tip_rms_m"])), _e(fmt(o.get("rms_reduction"), 3)),
                         _e(fmt(o.get("voltage_peak_v"))),
                         _e(fmt(o.get("voltage_command_peak_v"))),
                         _e(fmt(100 * o["saturated_fraction"], 3)
                            if isinstance(o.get("saturated_fraction"), float) else "\u2014")))
    notes = {c: n for c, n in (s.get("simulation_sampling_notes") or {}).items() if n}
    caveat = "".join(f"<li><b>{_e(c)}</b>: {_e(n)}</li>" for c, n in notes.items())
    out = [f'<div class="status warn"><b>Sampling</b> (set <code>analysis.dt</code> smaller '
           f"for a faithful time response):<ul>{caveat}</ul></div>" if notes else ""]
    out += [_table(["load", "controller", "tip peak (mm)", "tip RMS (mm)", "RMS reduction",
                   "applied V peak", "commanded V peak", "saturated (%)"], rows,
                  numeric=(2, 3, 4, 5, 6, 7)), figs("time", None)]
    for lname in result.loads:
        out.append(f"<h3>{_e(lname.replace('_', ' ').capitalize())} load</h3>"
                   + figs("time", lname))
    return "".join(out)


def _spill_body(s, result) -> str:
    rows = [(_e(k), _yes(v.get("stable")), _e(fmt(v.get("max_real_part"))))
            for k, v in (get(s, "spillover.per_controller") or {}).items()]
    return (f"<p>Each controller closes the loop on the {result.study.analysis.truth_elements}"
            "-element truth model (all its modes, including those the design model does not "
            "have). A positive largest real part would mean spillover instability.</p>"
            + _table(["controller", "stable", "largest real part (1/s)"], rows, numeric=(2,)))


def _paper_body(s, result) -> str:
    rows = [(_e(r.quantity), _e(r.paper), _e(r.ours), _yes(r.agrees), _e(r.why))
            for r in paper_comparison(s, result)]
    return ("<p>Every number or claim the paper reports, beside this run's, with the assumption "
            "behind each difference (also in <code>docs/paper-reproduction.md</code>).</p>"
            + _table(["quantity", "paper", "this run", "agrees", "why it may differ"], rows))


def _closing(s) -> str:
    claims = s.get("claims") or []
    bad = [c for c in claims if not c.get("holds")]
    errors = s.get("errors") or {}
    if not bad and not errors:
        return ("<p>Every qualitative claim of the paper checked here is reproduced. The "
                "paper's two performance numbers (0.13, 0.859) are not: they depend on a "
                "weight and a frequency grid that cannot be reconstructed (see Paper versus "
                "this run).</p>")
    items = "".join(f"<li>{_e(c['claim'])} \u2014 {_e(c.get('detail', ''))}</li>" for c in bad)
    errs = "".join(f"<li>{_e(k)} failed: {_e(v)}</li>" for k, v in errors.items())
    return ("<p>Not everything the paper claims is reproduced by this run:</p>"
            f"<ul>{errs}{items}</ul><p>Check the assumptions above: each is a value the paper "
            "does not give.</p>")


def render_html(result, summary: dict, figures=(), pngs=None) -> str:
    """The whole report as one HTML string.

    Parameters
    ----------
    result : StudyResult
    summary : dict
        ``result.summary()`` (the numbers written to summary.json).
    figures : sequence of FigureEntry
        From :func:`smartbeam.report.study_figures.study_figures`.
    pngs : dict of str to bytes, optional
        PNG of each figure by name (rendered here when missing).
    """
    pngs = dict(pngs or {})
    count = [0]                       # figures are numbered in the order they appear

    def figs(section, load=...):
        out = []
        for entry in figures:
            if entry.section != section or (load is not ... and entry.load != load):
                continue
            png = pngs.get(entry.name) or figure_png(entry.figure)
            count[0] += 1
            out.append(_figure(entry, png, count[0]))
        return "".join(out)

    s = summary
    prov = s.get("provenance") or {}
    nav = "".join(f'<a href="#{k}">{_e(t)}</a>' for k, t in _SECTIONS)
    when = _dt.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    claims = s.get("claims") or []
    body = [
        "<header><h1>Robust control of a smart beam</h1>",
        f'<p class="sub">Reproduction of Stavroulakis et al., "Robust control design of smart '
        f'beams" (ECCOMAS 2004) by smartbeam {_e(prov.get("smartbeam", ""))}; study '
        f'{_e(prov.get("study_hash", ""))}, run {_e(when)}.</p>',
        _status(s, result), f"<nav>{nav}</nav></header>",
        _section("summary", _table(["quantity", "this run", "unit"], _summary_rows(s, result),
                                   numeric=(1,))),
        _section("model", _model_body(s, result, figs)),
        _section("h2", _design_body(s, result, "H2", figs)),
        _section("hinf", _design_body(s, result, "Hinf", figs)),
        _section("ks", ks_body(s, result)),
        _section("mu", mu_body(s, result)),
        _section("robustness", _robust_body(s, result, figs)),
        _section("performance", performance_body(s, result, figs)),
        _section("time", _time_body(s, result, figs)),
        _section("spillover", _spill_body(s, result)),
        _section("paper", _paper_body(s, result)),
        _section("claims", _table(["claim", "holds", "verdict", "detail"],
                                  [(_e(c["claim"]), _yes(c.get("holds")),
                                    _e(c.get("verdict", "")), _e(c.get("detail", "")))
                                   for c in claims])),
        _section("assumptions", "<p>Values the paper does not give, chosen here:</p><ol>"
                 + "".join(f"<li>{_e(a)}</li>" for a in s.get("assumptions") or []) + "</ol>"),
        _section("closing", _closing(s) + _footer(s)),
    ]
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            "<title>smartbeam report</title>"
            f"<style>{CSS}</style></head><body>{''.join(body)}</body></html>\n")


def _footer(s) -> str:
    t = s.get("timings_s") or {}
    prov = s.get("provenance") or {}
    timing = ", ".join(f"{_e(k)} {fmt(v, 3)} s" for k, v in t.items())
    p = ", ".join(f"{_e(k)} {_e(v)}" for k, v in prov.items() if not isinstance(v, dict))
    return f"<h3>Timings and provenance</h3><p><small>{timing}<br>{p}</small></p>"
