"""The report's "which parameter matters" table (physical uncertainty only, issue #17).

For each model-based controller: the robust-stability margin and critical frequency of each
uncertain physical parameter alone (``summary.json`` ``parameter_margins``), then of all of
them together (``robust_stability``). A margin is in units of that parameter's range: 2 means
the loop stays stable for twice the stated range.
"""

from __future__ import annotations

from .comparison import fmt, get

__all__ = ["parameter_rows", "parameter_html", "physical_intro"]


def _pct_text(m: dict) -> str:
    vals, units, pct = (m.get(k) or {} for k in ("destabilizing_value", "units",
                                                   "destabilizing"))
    parts = []
    for k, v in vals.items():
        p = pct.get(k)
        tail = f" ({fmt(p, 3)} %)" if isinstance(p, float) and p == p else ""
        parts.append(f"{k} = {fmt(v, 4)} {units.get(k, '')}{tail}")
    return "; ".join(parts)


def parameter_rows(s: dict) -> list[tuple]:
    """(controller, parameter, margin, critical frequency, destabilizing value, physical)."""
    rows = []
    per = s.get("parameter_margins") or {}
    for ctrl, params in per.items():
        for path, m in params.items():
            if "error" in m:
                rows.append((ctrl, path, m["error"], "", "", ""))
                continue
            rows.append((ctrl, path, fmt(m.get("margin")),
                         fmt(m.get("critical_frequency_rad_s")), _pct_text(m),
                         fmt(m.get("physical"))))
        m = get(s, f"robust_stability.per_controller.{ctrl}") or {}
        if m and "error" not in m:
            rows.append((ctrl, "all together", fmt(m.get("margin")),
                         fmt(m.get("critical_frequency_rad_s")), _pct_text(m),
                         fmt(m.get("physical"))))
    return rows


def parameter_html(s: dict, table, escape) -> str:
    """The table and its explanation; "" without physical uncertainty."""
    rows = parameter_rows(s)
    if not rows:
        return ""
    text = ("<p><b>Which parameter matters.</b> Robust stability against each uncertain "
            "physical parameter alone, then all together. A margin is in units of the "
            "parameter's range (margin 2: stable for twice the stated range); the "
            "destabilizing value is re-assembled from the FE model and its closed-loop pole "
            "checked on the imaginary axis; <i>physical</i> = every value stays physical "
            "(moduli, densities and gain &gt; 0, d31 keeps its sign, mass &ge; 0).</p>")
    return text + table(["controller", "parameter", "margin [lower, upper]",
                         "critical \u03c9 (rad/s)", "destabilizing value", "physical"],
                        [tuple(escape(str(c)) for c in r) for r in rows], numeric=(2, 3))


def physical_intro(result, escape, axis_text: str = "") -> str:
    """The robustness section's first paragraph for a study with physical uncertainty."""
    return ("<p>Physical parameters as real repeated scalars of the LFT (exact, by re-assembly "
            "of the FE model): " + escape("; ".join(a for a in result.assumptions
                                                    if a.startswith("Physical")))
            + " " + axis_text + "</p>")
