"""The specification of a study: the beam plus every design and analysis choice.

The paper (Stavroulakis et al. 2004) fixes the beam (Table 1), the mesh (4 elements), the
uncertainty structure, the performance weight (Eq. 3.26) and the voltage limit (+-500 V); it
gives no damping, sensor gain, weights, noise levels, uncertainty percentages, load amplitudes,
pulse lengths or frequencies. Every such value here is an explicit default; a study lists its
own values in :meth:`Study.assumptions` (the paper study's are in
``docs/paper-reproduction.md``).
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields
from typing import Literal

from ..beam.assembly import assemble
from ..beam.paper import paper_beam
from ..beam.spec import MAX_ELEMENTS, SmartBeam, check_number
from ..errors import NO_VALUE, ConfigError
from ..simulation.loads import Impulse, PeriodicImpulse, Sinusoid, WhiteNoise
from ..simulation.simulate import MAX_STEPS
from .assumptions import assumption_texts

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
        except TypeError:
            names = [f.name for f in fields(cls)]
            given = dict(self.params)
            for k in given:
                if k not in names:
                    raise ConfigError(f"loads.{self.name}.{k}", given[k], "is not a field of "
                                      f"a {self.kind} load ({', '.join(names)})") from None
            missing = [f.name for f in fields(cls) if f.name not in given
                       and f.default is MISSING]
            raise ConfigError(f"loads.{self.name}.{missing[0] if missing else 'params'}",
                              NO_VALUE, f"is required for a {self.kind} load") from None


def _paper_load_cases(f1: float) -> tuple[LoadCase, ...]:
    return (
        LoadCase("impulse", "impulse", (("force", 7.0), ("node", -1), ("duration", 1e-3))),
        LoadCase("sinusoid", "sinusoid", (("amplitude", 0.05), ("frequency", f1))),
        LoadCase("periodic_impulse", "periodic-impulse",
                 (("amplitude", 0.25), ("period", 0.4), ("duration", 0.05))),
        LoadCase("white_noise", "white-noise", (("intensity", 1.0), ("seed", 0))),
    )


#: largest counts of :class:`Analysis` (a mesh, a frequency grid, Monte Carlo samples)
_MAX_COUNTS = {"truth_elements": MAX_ELEMENTS, "n_frequencies": 20_000, "samples": 1_000_000}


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
        band = self.band_rad_s
        if isinstance(band, str) or not hasattr(band, "__len__") or len(band) != 2:
            raise ConfigError("analysis.band_rad_s", band, "must be [low, high] in rad/s")
        lo, hi = (check_number(f"analysis.band_rad_s[{i}]", v) for i, v in enumerate(band))
        if not lo < hi:
            raise ConfigError("analysis.band_rad_s", band, "must be [low, high] with low < high")
        for k in ("truth_elements", "n_frequencies", "samples", "seed"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if k == "seed" else 1):
                raise ConfigError(f"analysis.{k}", v, "must be a positive integer")
            if v > _MAX_COUNTS.get(k, v):
                raise ConfigError(f"analysis.{k}", v, f"is too large (at most {_MAX_COUNTS[k]})")
        check_number("analysis.t_end", self.t_end, unit="s")
        if self.dt is not None:
            check_number("analysis.dt", self.dt, unit="s")
            if self.dt >= self.t_end:
                raise ConfigError("analysis.dt", self.dt,
                                  f"must be < analysis.t_end = {self.t_end}")
            if self.t_end / self.dt > MAX_STEPS:
                raise ConfigError("analysis.dt", self.dt, f"gives t_end / dt = "
                                  f"{self.t_end / self.dt:.3g} steps, more than {MAX_STEPS}; "
                                  "use a larger dt or a shorter t_end")
        check_number("analysis.voltage_limit", self.voltage_limit, unit="V")
        check_number("analysis.mu_time_limit", self.mu_time_limit, unit="s")
        for i, n in enumerate(self.convergence_elements):
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise ConfigError(f"analysis.convergence_elements[{i}]", n, "must be >= 1")
            if n > MAX_ELEMENTS:
                raise ConfigError(f"analysis.convergence_elements[{i}]", n,
                                  f"is too large (at most {MAX_ELEMENTS})")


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
        return assumption_texts(self)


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
