"""The texts of :meth:`~smartbeam.study.spec.Study.assumptions`: every value the paper does
not give, as a study sets it, one sentence each (damping, sensor gain, piezo layers,
uncertainty, weights, designs, loads, simulation and analysis settings).

Examples
--------
>>> from smartbeam.study.assumptions import assumption_texts
>>> from smartbeam.study.spec import paper_study
>>> any(t.startswith("Direct velocity feedback") for t in assumption_texts(paper_study()))
True
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..beam.assembly import assemble
from ..beam.paper import PAPER_TABLE_1
from ..beam.spec import ModalDamping
from ..errors import ConfigError

if TYPE_CHECKING:
    from .spec import LoadCase, Study, Uncertainty

__all__ = ["assumption_texts", "piezo_texts"]



def _g(x: float) -> str:
    """Short number: 0.05, 3.311, 2712.6, 1e4, 1e-5."""
    x = float(x)
    if x != 0 and (abs(x) >= 1e4 or abs(x) < 1e-3):
        m, e = f"{x:.5e}".split("e")
        return f"{m.rstrip('0').rstrip('.')}e{int(e)}"
    return f"{x:.6g}"


def _seconds(t: float) -> str:
    """0.001 -> "1 ms", 0.4 -> "0.4 s"."""
    return f"{_g(1e3 * t)} ms" if t < 0.1 else f"{_g(t)} s"


def _pct(x: float) -> str:
    return f"{100 * x:.4g} %"


def _damping_text(d) -> str:
    if isinstance(d, ModalDamping):
        r = d.ratios
        if len(r) == 1:
            return f"Damping: modal, {_pct(r[0])} on every mode (the paper gives no damping)."
        each = ", ".join(f"{_pct(z)} on mode {i + 1}" for i, z in enumerate(r))
        return (f"Damping: modal, {each} and {_pct(r[-1])} on the higher modes (the paper "
                "gives no damping).")
    if d.direct:
        return (f"Damping: Rayleigh, alpha = {d.alpha:.4g} 1/s, beta = {d.beta:.4g} s (the "
                "paper gives no damping).")
    (z1, z2), (m1, m2) = d.ratios, d.modes
    on = (f"{_pct(z1)} on modes {m1} and {m2}" if z1 == z2 else
          f"{_pct(z1)} on mode {m1} and {_pct(z2)} on mode {m2}")
    return f"Damping: Rayleigh, {on} (the paper gives no damping)."


def piezo_texts(beam) -> list[str]:
    out = []
    if beam.piezo is not None and beam.patches:
        widths = sorted({p.width for p in beam.patches})
        w = (f"width {_g(widths[0])} m" if len(widths) == 1 else
             "widths " + ", ".join(f"{_g(x)}" for x in widths) + " m")
        w += (" from Table 1" if widths == [PAPER_TABLE_1["piezo_width"]] else
              f" (Table 1: {_g(PAPER_TABLE_1['piezo_width'])} m)")
        dens = ("the host's density, as the paper states" if beam.piezo.density ==
                beam.material.density else f"density {_g(beam.piezo.density)} kg/m^3 (the "
                "paper assumes the host's)")
        out.append(f"Piezo layers: {w} and {dens}.")
    if beam.material.density == PAPER_TABLE_1["density"]:
        out.append(f"Table 1's density {_g(PAPER_TABLE_1['density'])} 'kg/m' is read as kg/m^3 "
                   "(aluminium).")
    else:
        out.append(f"Host density {_g(beam.material.density)} kg/m^3 (Table 1: "
                   f"{_g(PAPER_TABLE_1['density'])}, read as kg/m^3).")
    return out


def _nodes_text(nodes, boundary: str) -> str:
    if nodes == "all":
        return "every node"
    nodes = (nodes,) if isinstance(nodes, int) else tuple(nodes)
    if nodes == (-1,):
        return "the free end" if boundary == "clamped-free" else "the last node"
    return ("node " if len(nodes) == 1 else "nodes ") + ", ".join(str(n) for n in nodes)


def _first_frequency(beam) -> float | None:
    try:
        return float(assemble(beam).natural_frequencies(1)[0])
    except Exception:  # noqa: BLE001 - only loses a note in a text
        return None


def _load_text(case: LoadCase, beam, f1) -> str:
    label = case.name.replace("_", " ").capitalize()
    if case.name.replace("_", "-") != case.kind:
        label += f" ({case.kind})"
    try:
        load = case.build()
    except ConfigError:
        return f"{label}: {dict(case.params)} (not in the paper)."
    where = _nodes_text(getattr(load, "node", getattr(load, "nodes", "all")), beam.boundary)
    if case.kind == "impulse":
        return (f"{label}: {_g(load.force)} N at {where} for {_seconds(load.duration)} (pulse "
                "length not in the paper).")
    if case.kind == "sinusoid":
        f = float(load.frequency)
        first = (", the first natural frequency" if f1 is not None and
                 abs(f - f1) <= 1e-6 * f1 else "")
        return (f"{label}: {_g(load.amplitude)} N on {where} at {_g(f)} Hz{first} (amplitude "
                "and frequency not in the paper).")
    if case.kind == "periodic-impulse":
        return (f"{label}: {_g(load.amplitude)} N half-sine pulses of "
                f"{_seconds(load.duration)} on {where} every {_seconds(load.period)} (shape "
                "not defined in the paper).")
    var = ("unit variance" if load.intensity == 1 else
           f"variance {_g(load.intensity)} N^2")
    return f"{label}: {var} per step on {where}, held over the step, seed {load.seed}."


def _design_texts(study: Study) -> list[str]:
    w, h, a = study.weights, study.hinf, study.analysis
    cost = w.voltage_weight * a.voltage_limit
    out = [f"H2 plant (Figure 3): forces at every free node, unit-intensity sensor noise scaled "
           f"to {_g(w.sensor_noise)} V per patch, z = nodal displacements and "
           f"{_g(w.voltage_weight)} m/V times the voltages ({_g(a.voltage_limit)} V costs as "
           f"much as {_g(1e3 * cost)} mm)"
           + ("." if study.h2.enabled else "; the H2 design is disabled.")]
    if not h.enabled:
        out.append("H-infinity design: disabled.")
    elif h.setup == "nominal":
        out.append(f"H-infinity plant: the H2 plant's channels, designed at {_g(h.backoff)} "
                   "times the optimal gamma; Figure 5's set-up (perturbation channels inside "
                   "the objective, hinf.setup = 'robust') treats the real parameters as a "
                   "complex block and is far too conservative for the paper's study "
                   "(gamma_opt ~ 5.6e2); robustness is certified by mu instead.")
    else:
        out.append(f"H-infinity plant: Figure 5's set-up (perturbation channels inside the "
                   f"objective, hinf.setup = 'robust'), designed at {_g(h.backoff)} times the "
                   "optimal gamma; it treats the real parameters as an unstructured complex "
                   "block (small gain), which is conservative; robustness is also certified "
                   "by mu.")
    if w.performance == "paper":
        out.append("Performance weight: the paper's Eq. 3.26, (s^2 + 2 s + 10)/(s^2 + 70 s + "
                   "0.01), which no stabilizing controller can meet with a rate sensor "
                   "(errata in docs/paper-reproduction.md).")
    else:
        k, z = w.performance_gain, w.performance_damping
        out.append(f"Performance weight: vibration-suppression band-pass {_g(k)}*(2*{_g(z)}*s*w1)"
                   f"/(s^2 + 2*{_g(z)}*s*w1 + w1^2) at the first mode (gain {_g(k)} at w1), "
                   "not Eq. 3.26, which no stabilizing controller can meet with a rate sensor.")
    ks = study.ks
    out.append(f"Ks (the paper's Section 3.5 design): mixed sensitivity min ||[w_p S; w_u K S]||"
               f"_inf on the sensor-to-actuator plant, w_u = 1/{_g(ks.effort)} (a 1 V "
               f"disturbance on a sensor may command at most {_g(ks.effort)} V on an "
               f"actuator), designed at {_g(ks.backoff)} times the optimal gamma."
               if ks.enabled else "Ks (mixed-sensitivity) design: disabled.")
    if study.musyn.enabled:
        m = study.musyn
        out.append(f"mu-synthesis ('mu'): D-K iteration on the design channels with the "
                   f"study's uncertainty (real parameters treated as complex in the D step), "
                   f"robust performance at {_g(m.level)} gamma_opt, at most {m.max_iter} K "
                   f"steps, reduced to {m.order} states; robust-performance specification: "
                   "worst-case gain <= 1.1 gamma_opt.")
    out.append(f"Direct velocity feedback baseline: u = {_g(study.dvf.gain)} y on every patch "
               "(V per sensor volt; on the paper's beam 50 makes the sampled loop chatter at "
               "the limit)." if study.dvf.enabled else
               "Direct velocity feedback baseline: disabled.")
    return out


def _uncertainty_texts(u: Uncertainty, beam) -> list[str]:
    paper = (f"Uncertainty: +-{_pct(u.mass)} mass, +-{_pct(u.damping)} damping, "
             f"+-{_pct(u.stiffness)} stiffness (the paper gives no values).")
    phys = u.physical_uncertainty()
    if phys is None:
        return [paper]
    ranges = ", ".join(f"{p.path} {_g(p.nominal)} +- {_g(p.half_width)} {p.unit}"
                       for p in phys.resolve(beam))
    out = [f"Physical uncertainty (exact LFT by re-assembly; Rayleigh alpha, beta or the modal "
           f"damping matrix kept at the nominal): {ranges}."]
    return out + [paper] if u.combine else out


def assumption_texts(study: Study) -> tuple[str, ...]:
    """The assumption texts of ``study`` (what :meth:`Study.assumptions` returns)."""
    b, u, a = study.beam, study.uncertainty, study.analysis
    out = [_damping_text(b.damping),
           f"Sensor: current amplifier gain G_S = {_g(b.sensor_gain)} V/A (not in the paper).",
           *piezo_texts(b),
           *_uncertainty_texts(u, b),
           *_design_texts(study)]
    f1 = _first_frequency(b) if any(c.kind == "sinusoid" for c in study.loads) else None
    out += [_load_text(c, b, f1) for c in study.loads]
    if a.dt is None:
        out.append(f"Simulation: {_g(a.t_end)} s with an automatic step, controller "
                   "ZOH-discretized.")
    else:
        out.append(f"Simulation: {_g(a.t_end)} s at dt = {_g(1e3 * a.dt)} ms (a "
                   f"{_g(1e-3 / a.dt)} kHz controller sampling rate), controller "
                   "ZOH-discretized.")
    if a.voltage_limit != 500.0:
        out.append(f"Actuator voltage limit +-{_g(a.voltage_limit)} V (the paper: +-500 V).")
    out += [f"Truth model for spillover: {a.truth_elements} elements, same damping model.",
            f"mu-analysis runs on the design model ({b.n_elements} elements), as in the paper."
            if b.n_elements == 4 else f"mu-analysis runs on the design model ({b.n_elements} "
            "elements; the paper's has 4)."]
    return tuple(out)
