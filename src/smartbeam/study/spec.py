"""The specification of a study: the beam plus every design and analysis choice.

The paper (Stavroulakis et al. 2004) fixes the beam (Table 1), the mesh (4 elements), the
uncertainty structure, the performance weight (Eq. 3.26) and the voltage limit (+-500 V); it
gives no damping, sensor gain, weights, noise levels, uncertainty percentages, load amplitudes,
pulse lengths or frequencies. Every such value here is an explicit default; a study lists its
own values in :meth:`Study.assumptions` (the paper study's are in
``docs/paper-reproduction.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from ..beam.assembly import assemble
from ..beam.paper import PAPER_TABLE_1, paper_beam
from ..beam.spec import ModalDamping, SmartBeam, check_number
from ..errors import ConfigError
from ..simulation.loads import Impulse, PeriodicImpulse, Sinusoid, WhiteNoise

__all__ = ["Study", "Weights", "H2Design", "HinfDesign", "KsDesign", "MusynDesign", "DVFDesign",
           "LoadCase",
           "Analysis", "Uncertainty", "paper_study", "ASSUMPTIONS", "LOAD_KINDS"]

LOAD_KINDS = ("impulse", "sinusoid", "periodic-impulse", "white-noise")


@dataclass(frozen=True)
class Uncertainty:
    """Relative uncertainty of mass, damping and stiffness (paper Eq. 3.12): fractions.

    Default (assumption; the paper gives none): +-10 % mass, +-30 % damping (damping is the
    least known), +-10 % stiffness.
    """

    mass: float = 0.10
    damping: float = 0.30
    stiffness: float = 0.10
    #: physical parameters (``[uncertainty.physical]``): ``((path, range), ...)`` with a range
    #: a fraction or ``(("half_width", h), ("nominal", v))`` (see sb.PhysicalUncertainty)
    physical: tuple = ()
    #: take the paper's fractions and the physical parameters together (they overlap)
    combine: bool = False

    def __post_init__(self):
        for k in ("mass", "damping", "stiffness"):
            v = check_number(f"uncertainty.{k}", getattr(self, k), allow_zero=True)
            if v >= 1.0:
                raise ConfigError(f"uncertainty.{k}", v, "must be a fraction in [0, 1) "
                                  "(0.1 means +-10 %)")
        if isinstance(self.physical, dict):
            object.__setattr__(self, "physical", tuple(self.physical.items()))
        phys = tuple((str(k), tuple(sorted(dict(v).items())) if isinstance(v, dict | tuple)
                      else v) for k, v in self.physical)
        object.__setattr__(self, "physical", phys)
        if not isinstance(self.combine, bool):
            raise ConfigError("uncertainty.combine", self.combine, "must be true or false")
        if phys:
            self.physical_uncertainty()          # validates paths and ranges
            if not self.combine:
                for k in ("mass", "damping", "stiffness"):
                    if getattr(self, k) > 0:
                        raise ConfigError(
                            f"uncertainty.{k}", getattr(self, k),
                            "the paper's mass/damping/stiffness fractions and "
                            "[uncertainty.physical] overlap (the moduli and the stiffness "
                            "perturb the same matrix): leave the fractions out (they default "
                            "to 0 with physical parameters) or set uncertainty.combine = true")
        elif self.combine:
            raise ConfigError("uncertainty.combine", True, "needs [uncertainty.physical]")

    def physical_uncertainty(self):
        """The :class:`~smartbeam.PhysicalUncertainty` of ``physical`` (None without)."""
        if not self.physical:
            return None
        from ..systems.physical import PhysicalUncertainty

        return PhysicalUncertainty({k: dict(v) if isinstance(v, tuple) else v
                                    for k, v in self.physical})

    def for_plant(self):
        """What :func:`~smartbeam.uncertain_plant` takes for this study."""
        from ..systems.uncertain import ParametricUncertainty

        paper = ParametricUncertainty(mass=self.mass, damping=self.damping,
                                      stiffness=self.stiffness)
        phys = self.physical_uncertainty()
        if phys is None:
            return paper
        return (phys, paper) if self.combine else phys


@dataclass(frozen=True)
class Weights:
    """Weights of the design problems.

    ``performance = "vibration"`` (default): w_p(s) = k 2 zeta w1 s / (s^2 + 2 zeta w1 s + w1^2)
    with w1 the first natural frequency of the design model, k = ``performance_gain``,
    zeta = ``performance_damping``: |w_p| = k at w1, below 1 at DC and at high frequency, so
    |w_p S| < 1 asks for the sensitivity to be below 1/k around the first mode.
    ``performance = "paper"``: Eq. 3.26, (s^2 + 2 s + 10)/(s^2 + 70 s + 0.01), which no
    stabilizing controller can meet with the paper's rate sensor (errata in
    ``docs/paper-reproduction.md``).
    """

    performance: Literal["vibration", "paper"] = "vibration"
    performance_gain: float = 2.0
    performance_damping: float = 0.5
    voltage_weight: float = 1e-5
    sensor_noise: float = 1.0

    def __post_init__(self):
        if self.performance not in ("vibration", "paper"):
            raise ConfigError("weights.performance", self.performance,
                              'must be "vibration" or "paper"')
        check_number("weights.performance_gain", self.performance_gain)
        check_number("weights.performance_damping", self.performance_damping)
        check_number("weights.voltage_weight", self.voltage_weight, unit="m/V")
        check_number("weights.sensor_noise", self.sensor_noise, unit="V")


@dataclass(frozen=True)
class H2Design:
    """H2 (LQG) design on the nominal plant of Figure 3."""

    enabled: bool = True


@dataclass(frozen=True)
class HinfDesign:
    """Suboptimal H-infinity design at ``backoff`` times the optimal gamma.

    ``setup = "nominal"`` (default): the H2 problem's channels (forces -> displacements and
    weighted voltages). ``setup = "robust"``: the paper's Figure 5, with the perturbation
    channels u_Delta -> y_Delta inside the H-infinity objective. That treats the real
    parametric Delta as an unstructured complex block (small gain); for the default
    uncertainty the open-loop Delta channel alone has an H-infinity norm of about 8e2, and the
    resulting design (gamma_opt ~ 5.6e2) sacrifices nominal performance for a conservative
    guarantee, so robustness is certified by mu instead.
    """

    enabled: bool = True
    backoff: float = 1.05
    rtol: float = 1e-4
    setup: Literal["nominal", "robust"] = "nominal"

    def __post_init__(self):
        if self.setup not in ("nominal", "robust"):
            raise ConfigError("hinf.setup", self.setup, 'must be "nominal" or "robust"')
        b = check_number("hinf.backoff", self.backoff)
        if b < 1.0:
            raise ConfigError("hinf.backoff", self.backoff, "must be >= 1 (1 = optimal)")
        r = check_number("hinf.rtol", self.rtol)
        if not 1e-10 <= r <= 0.1:
            raise ConfigError("hinf.rtol", self.rtol, "must be in [1e-10, 0.1]")


@dataclass(frozen=True)
class KsDesign:
    """The paper's Section 3.5 H-infinity design against the sensitivity weight ("Ks").

    Mixed sensitivity (:func:`~smartbeam.mixsyn`): minimize ||[w_p S; w_u K S]||_inf with the
    study's performance weight w_p on S = (I - G K)^-1 and the effort weight w_u = 1 / effort
    on K S, at ``backoff`` times the optimal gamma. ``effort`` in V/V states w_u physically: a
    1 V disturbance on a sensor signal may command at most ``effort`` V on an actuator
    (default 500 V/V, the actuator limit per volt of sensor signal).
    """

    enabled: bool = True
    effort: float = 500.0
    backoff: float = 1.05
    rtol: float = 1e-4

    def __post_init__(self):
        check_number("ks.effort", self.effort, unit="V/V")
        b = check_number("ks.backoff", self.backoff)
        if b < 1.0:
            raise ConfigError("ks.backoff", self.backoff, "must be >= 1 (1 = optimal)")
        r = check_number("ks.rtol", self.rtol)
        if not 1e-10 <= r <= 0.1:
            raise ConfigError("ks.rtol", self.rtol, "must be in [1e-10, 0.1]")


@dataclass(frozen=True)
class MusynDesign:
    """The mu-synthesis controller ("mu", :func:`~smartbeam.musyn`; off by default: it costs
    about half a minute on the paper's beam).

    Designed on the study's design channels (forces and sensor noise to nodal displacements
    and weighted voltages) with the study's uncertainty, for robust performance at ``level``
    times the nominal H-infinity optimum gamma_opt of the same channels; ``max_iter`` K steps
    at most, the controller reduced to ``order`` states (0: not reduced) and re-certified.
    With it on, every controller's worst-case gain over the box (:func:`~smartbeam.wcgain`)
    goes into the report and ``summary.json``; the study's robust-performance specification
    is worst-case gain <= 1.1 gamma_opt (within 10 % of the best nominal performance).
    """

    enabled: bool = False
    level: float = 1.2
    max_iter: int = 4
    order: int = 40
    max_time: float = 600.0

    def __post_init__(self):
        lv = check_number("musyn.level", self.level)
        if lv < 1.0:
            raise ConfigError("musyn.level", self.level, "must be >= 1 (times gamma_opt: no "
                              "controller does better than the nominal optimum)")
        for name in ("max_iter", "order"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if name == "max_iter"
                                                                      else 0):
                raise ConfigError(f"musyn.{name}", v, "must be a non-negative integer"
                                  if name == "order" else "must be an integer >= 1")
        check_number("musyn.max_time", self.max_time, unit="s")


@dataclass(frozen=True)
class DVFDesign:
    """Direct velocity feedback u = gain * y on every collocated pair (positive feedback; with
    the rate sensor and d31 < 0 a positive gain adds damping). ``gain`` in V per sensor volt.

    Continuous DVF is stable for every gain; sampled at 5 kHz with a 1 ms-scale sensor it is
    not: at 50 V/V the sampled loop chatters at the voltage limit (99.9 % of the steps
    saturated, measured), at 20 V/V it stays linear under every default load.
    """

    enabled: bool = True
    gain: float = 20.0

    def __post_init__(self):
        check_number("dvf.gain", self.gain, allow_zero=True, unit="V/V")


@dataclass(frozen=True)
class LoadCase:
    """One load case: ``kind`` and the load's own fields (see smartbeam.simulation.loads)."""

    name: str
    kind: str
    params: tuple = ()

    def __post_init__(self):
        if self.kind not in LOAD_KINDS:
            raise ConfigError(f"loads.{self.name}.kind", self.kind, f"must be one of {LOAD_KINDS}")

    def build(self):
        """The load object of :mod:`smartbeam.simulation.loads`."""
        cls = {"impulse": Impulse, "sinusoid": Sinusoid,
               "periodic-impulse": PeriodicImpulse, "white-noise": WhiteNoise}[self.kind]
        try:
            return cls(**dict(self.params))
        except ConfigError as e:
            field_name = e.field.split(".")[-1]
            raise ConfigError(f"loads.{self.name}.{field_name}", e.value, e.reason) from None
        except TypeError as e:
            raise ConfigError(f"loads.{self.name}", dict(self.params), str(e)) from None


def _paper_load_cases(f1: float) -> tuple[LoadCase, ...]:
    return (
        LoadCase("impulse", "impulse", (("force", 7.0), ("node", -1), ("duration", 1e-3))),
        LoadCase("sinusoid", "sinusoid", (("amplitude", 0.05), ("frequency", f1))),
        LoadCase("periodic_impulse", "periodic-impulse",
                 (("amplitude", 0.25), ("period", 0.4), ("duration", 0.05))),
        LoadCase("white_noise", "white-noise", (("intensity", 1.0), ("seed", 0))),
    )


@dataclass(frozen=True)
class Analysis:
    """Analysis settings.

    ``band_rad_s``: the band on which performance peaks are also reported ([0.01, 10] rad/s,
    the range the paper's 0.13 implies). ``truth_elements``: mesh of the truth model for the
    spillover check. ``t_end``/``dt``: simulation length and step (None: automatic).
    ``certify_axis``: follow each mu sweep by a whole-axis cover with interval certificates
    (``robstab(certify=True)``, ``robust_performance(certify=True)``); off by default, it
    costs seconds per analysis (about 0.1 s per interval).
    """

    band_rad_s: tuple[float, float] = (0.01, 10.0)
    truth_elements: int = 64
    t_end: float = 5.0
    dt: float | None = 2e-4
    voltage_limit: float = 500.0
    n_frequencies: int = 400
    samples: int = 200
    seed: int = 1
    mu_time_limit: float = 120.0
    convergence_elements: tuple[int, ...] = (4, 8, 16, 32, 64)
    certify_axis: bool = False

    def __post_init__(self):
        lo, hi = (check_number(f"analysis.band_rad_s[{i}]", v)
                  for i, v in enumerate(self.band_rad_s))
        if not lo < hi:
            raise ConfigError("analysis.band_rad_s", self.band_rad_s,
                              "must be [low, high] with low < high")
        for k in ("truth_elements", "n_frequencies", "samples", "seed"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if k == "seed" else 1):
                raise ConfigError(f"analysis.{k}", v, "must be a positive integer")
        check_number("analysis.t_end", self.t_end, unit="s")
        if self.dt is not None:
            check_number("analysis.dt", self.dt, unit="s")
            if self.dt >= self.t_end:
                raise ConfigError("analysis.dt", self.dt,
                                  f"must be < analysis.t_end = {self.t_end}")
        check_number("analysis.voltage_limit", self.voltage_limit, unit="V")
        check_number("analysis.mu_time_limit", self.mu_time_limit, unit="s")
        for i, n in enumerate(self.convergence_elements):
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise ConfigError(f"analysis.convergence_elements[{i}]", n, "must be >= 1")


@dataclass(frozen=True)
class Study:
    """Everything one study needs; ``paper_study()`` is the paper's example."""

    beam: SmartBeam = field(default_factory=paper_beam)
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    weights: Weights = field(default_factory=Weights)
    h2: H2Design = field(default_factory=H2Design)
    hinf: HinfDesign = field(default_factory=HinfDesign)
    ks: KsDesign = field(default_factory=KsDesign)
    musyn: MusynDesign = field(default_factory=MusynDesign)
    dvf: DVFDesign = field(default_factory=DVFDesign)
    loads: tuple[LoadCase, ...] = ()
    analysis: Analysis = field(default_factory=Analysis)

    def __post_init__(self):
        if not self.beam.patches:
            raise ConfigError("patches", (), "a study needs at least one patch pair")
        if self.analysis.truth_elements < self.beam.n_elements:
            raise ConfigError("analysis.truth_elements", self.analysis.truth_elements,
                              f"must be >= beam.n_elements = {self.beam.n_elements}")
        names = [c.name for c in self.loads]
        if len(set(names)) != len(names):
            raise ConfigError("loads", names, "load names must be unique")
        phys = self.uncertainty.physical_uncertainty()
        if phys is not None:
            phys.resolve(self.beam)      # a range that leaves physical values names its path

    def assumptions(self) -> tuple[str, ...]:
        """The values the paper does not give, as this study sets them: one text each.

        Generated from the study's fields (damping, sensor gain, piezo layers, uncertainty,
        weights, designs, loads, simulation and analysis settings), so a changed study reports
        its own values. Listed in every report and in ``summary.json`` (``assumptions``).

        Examples
        --------
        >>> from dataclasses import replace
        >>> s = paper_study()
        >>> [a for a in s.assumptions() if a.startswith("Direct")][0][:47]
        'Direct velocity feedback baseline: u = 20 y on '
        >>> s5 = replace(s, dvf=DVFDesign(gain=5.0))
        >>> [a for a in s5.assumptions() if a.startswith("Direct")][0][:46]
        'Direct velocity feedback baseline: u = 5 y on '
        """
        return _assumption_texts(self)


def paper_study(**changes) -> Study:
    """The paper's study with the documented defaults (the loads follow the beam's f1)."""
    from dataclasses import replace

    s = replace(Study(), **changes) if changes else Study()
    if not s.loads:
        f1 = float(assemble(s.beam).natural_frequencies(1)[0])
        s = replace(s, loads=_paper_load_cases(round(f1, 6)))
    return s


def __getattr__(name):
    # ASSUMPTIONS (the paper study's assumption texts) is kept for backward compatibility; it
    # is computed on first use because it needs the beam's first natural frequency
    if name == "ASSUMPTIONS":
        global ASSUMPTIONS
        ASSUMPTIONS = paper_study().assumptions()
        return ASSUMPTIONS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# -- assumption texts (Study.assumptions) -------------------------------------------------------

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


def _assumption_texts(study: Study) -> tuple[str, ...]:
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
