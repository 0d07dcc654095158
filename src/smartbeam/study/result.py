"""Results of a study (numbers only): what :func:`~smartbeam.run_study` returns.

Every number here comes from a function that verified it (certified norms, mu bounds with
certificates, margins rebuilt on the physical model); :meth:`StudyResult.summary` turns the
headline numbers into the nested dict written as ``summary.json``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .._frozen import Frozen
from .._summary_repr import Summary, SummaryRepr, first_line, num
from ..errors import Failure
from ..systems._ss import lazy_statespace
from .error_texts import error_texts
from .jsonable import jsonable
from .summary import summarize

if TYPE_CHECKING:
    from control import StateSpace, TransferFunction

    from ..beam.model import StructuralModel
    from ..robust.margins import StabilityMargin
    from ..robust.performance import RobustPerformance
    from ..robust.sampling import SampledRobustness
    from ..simulation.result import SimResult
    from ..synthesis.h2 import H2Result
    from ..synthesis.hinf import HinfResult
    from ..systems.plant import GeneralizedPlant
    from ..systems.uncertain import UncertainPlant
    from .spec import Study

__all__ = ["ControllerOutcome", "SensitivityCurves", "LoadOutcome", "SpilloverVerdict",
           "Claim", "StudyResult", "CONTROLLERS", "error_texts", "jsonable"]

CONTROLLERS = ("none", "DVF", "H2", "Hinf", "Ks", "mu")


@lazy_statespace("K")
@dataclass(frozen=True, eq=False)
class ControllerOutcome(Frozen):
    """One controller on the nominal design plant (positive feedback u = K y)."""

    name: str
    K: StateSpace | None         # None for "none" (and for a failed design)
    order: int
    stable: bool
    closed_loop_poles: np.ndarray
    modes: tuple                 # ((frequency_hz, damping_ratio), ...) lowest first
    h2_norm: float               # ||Tzw||_2 of the closed loop (nominal H2 plant)
    hinf_norm: float             # ||Tzw||_inf of the closed loop (nominal H2 plant)
    error: Failure | None = None  # why the design failed, if it did


@dataclass(frozen=True, eq=False)
class SensitivityCurves(Frozen):
    """Singular values of S = (I - G K)^-1 and T = I - S at the plant output (Figs. 19-20)."""

    omega: np.ndarray            # rad/s
    S_max: np.ndarray
    S_min: np.ndarray
    T_max: np.ndarray
    T_min: np.ndarray
    inv_weight: np.ndarray       # 1/|w_p(j omega)|


@dataclass(frozen=True, eq=False)
class LoadOutcome(Frozen):
    """One load case with one controller (simulated on the design model, as the paper)."""

    result: SimResult
    tip_peak_m: float
    tip_rms_m: float
    rms_reduction: float         # tip RMS of "none" / this tip RMS (1 for "none")
    peak_reduction: float
    voltage_peak_v: float        # applied (saturated) voltage
    voltage_command_peak_v: float
    saturated_fraction: float


@dataclass(frozen=True, eq=False)
class SpilloverVerdict(Frozen):
    """The controller on the truth model (finer mesh): closed-loop stability."""

    stable: bool
    max_real_part: float         # largest real part of the truth closed-loop poles, 1/s
    truth_elements: int
    detail: str = ""


@dataclass(frozen=True)
class Claim(Frozen):
    """One of the paper's qualitative claims and whether this run reproduces it."""

    text: str
    holds: bool
    detail: str
    #: "holds", "fails" (for this controller), "achievable" (fails for this controller, but
    #: a certified controller reaches it), "impossible" (proven for every controller) or ""
    verdict: str = ""


@lazy_statespace("hinf_plant", "weight")
@dataclass(frozen=True, eq=False, repr=False)
class StudyResult(SummaryRepr, Frozen):
    """Everything :func:`~smartbeam.run_study` computed."""

    study: Study
    model: StructuralModel       # design model
    truth_model: StructuralModel
    frequencies_hz: np.ndarray   # design model, all modes
    truth_frequencies_hz: np.ndarray
    mesh_convergence: Mapping[int, np.ndarray]   # n_elements -> first 4 frequencies (Hz)
    plant: GeneralizedPlant      # H2 problem, Figure 3
    uncertain: UncertainPlant    # Figure 4
    # the H-infinity problem of Figure 5: the nominal plant's or the uncertain plant's system
    hinf_plant: StateSpace
    # w_p (Eq. 3.26 or the study's mode-tuned weight)
    weight: TransferFunction
    h2: H2Result | None
    hinf: HinfResult | None
    controllers: Mapping[str, ControllerOutcome]
    robust_stability: Mapping[str, StabilityMargin | Failure]
    performance: Mapping[str, RobustPerformance | Failure]
    sensitivity: Mapping[str, SensitivityCurves]
    sampling: Mapping[str, SampledRobustness | Failure]
    loads: Mapping[str, Mapping[str, LoadOutcome]]  # load name -> controller name -> outcome
    spillover: Mapping[str, SpilloverVerdict]
    claims: tuple[Claim, ...]
    assumptions: tuple[str, ...]
    timings_s: Mapping[str, float]
    provenance: Mapping[str, object]
    ks: HinfResult | None = None  # the mixed-sensitivity design (paper Section 3.5)
    musyn: object | None = None   # MusynResult of the "mu" controller (musyn.enabled)
    gamma_opt: float | None = None  # nominal H-infinity optimum of the design channels
    # controller -> WorstCaseGain or Failure (musyn.enabled)
    worst_case: Mapping[str, object] = field(default_factory=dict)
    # spec ("vibration", "paper") -> SensitivityLimit or Failure: what no controller can do
    limits: Mapping[str, object] = field(default_factory=dict)
    errors: Mapping[str, Failure] = field(default_factory=dict)  # phase/controller -> failure
    # physical uncertainty only: controller -> path -> StabilityMargin (or Failure) of that
    # parameter alone (``robust_stability`` has them all together)
    parameter_margins: Mapping[str, Mapping] = field(default_factory=dict)

    @property
    def failed(self) -> bool:
        """True when a controller design (or another phase) failed."""
        return bool(self.errors)

    def summary(self) -> dict:
        """Headline numbers as a JSON-ready nested dict (non-finite -> "inf"/"nan")."""
        return summarize(self)

    def _summary(self) -> Summary:
        claims = tuple(self.claims)
        held = sum(bool(c.holds) for c in claims)
        t = self.timings_s or {}
        total = float(t["total"]) if "total" in t else (
            sum(float(v) for v in t.values() if isinstance(v, int | float)) if t
            else float("nan"))
        s = Summary(f"StudyResult: controllers {', '.join(self.controllers) or 'none'}; "
                    f"{held} of {len(claims)} claims hold; {len(self.errors)} errors; "
                    f"{num(total, 3)} s")
        f = np.asarray(self.frequencies_hz).ravel()
        s.row("design model", f"{getattr(self.model, 'n_coords', '?')} coordinates, first "
                              f"modes {', '.join(num(x) for x in f[:3])} Hz (truth model "
                              f"{getattr(self.truth_model, 'n_coords', '?')} coordinates)")
        h2, hi = self.h2, self.hinf
        s.row("designs", f"H2 norm {num(h2.norm) if h2 else 'n/a'}; Hinf gamma "
                         f"{num(hi.gamma) if hi else 'n/a'} (gamma_opt "
                         f"{num(hi.gamma_opt) if hi else 'n/a'}, achieved "
                         f"{num(hi.achieved) if hi else 'n/a'})")
        s.row("closed loops", ", ".join(
            f"{k} {'stable' if o.stable else 'UNSTABLE'} (order {o.order})"
            for k, o in self.controllers.items()))
        for k, m in self.robust_stability.items():
            s.row(f"margin {k}", first_line(m, 60) if isinstance(m, Failure) else
                  f"margin [{num(m.margin[0])}, {num(m.margin[1])}], critical "
                  f"{num(m.critical_frequency)} rad/s")
        for k, p in self.performance.items():
            s.row(f"perf. {k}", first_line(p, 60) if isinstance(p, Failure) else
                  f"robust mu [{num(p.peak_lower)}, {num(p.peak_upper)}], nominal peak "
                  f"{num(p.nominal_peak)}")
        for name, per in list(self.loads.items())[:3]:
            s.row(f"load {name}", "tip RMS reduction " + ", ".join(
                f"{c} {num(o.rms_reduction, 3)}x" for c, o in per.items() if c != "none"))
        s.row("spillover", ", ".join(f"{k} {'stable' if v.stable else 'UNSTABLE'}"
                                     for k, v in self.spillover.items()) or "none")
        for c in [c for c in claims if not c.holds][:2]:
            s.row("claim fails", first_line(c.text, 80))
        for k, v in list(error_texts(self.errors).items())[:2]:
            s.row(f"error {k}", first_line(v, 70))
        return s
