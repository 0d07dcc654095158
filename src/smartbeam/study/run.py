"""Run a study: model -> plants -> controllers -> mu-analysis -> simulations -> verdicts.

Numbers only; progress goes through a callback, nothing is printed. A controller design that
fails is recorded in ``StudyResult.errors`` and the rest of the study still runs.
"""

from __future__ import annotations

import hashlib
import platform
import time
from dataclasses import replace

import numpy as np

from .._numerics import numerics_fingerprint
from .._threads import with_blas_threads
from .._version import __version__
from ..beam.assembly import assemble
from ..errors import Failure
from ..simulation._structure import resolve_nodes
from ..simulation.simulate import simulate_many
from ..systems._ss import held_system
from ..systems.lft import lft_arrays
from ..systems.plant import plant as make_plant
from ..systems.uncertain import uncertain_plant
from .controllers import closed_loop_outcome, design_controllers
from .frequency import sensitivity_curves, weight_recipe
from .limits import performance_limits
from .mu_phase import MuPhase, default_workers
from .result import Claim, LoadOutcome, SpilloverVerdict, StudyResult
from .spec import Study, paper_study

__all__ = ["run_study"]

_PHASES = ("model", "design", "simulation", "spillover", "robustness", "performance")


class _Clock:
    def __init__(self, progress):
        self.progress = progress
        self.timings: dict[str, float] = {}
        self._t = None
        self._name = None

    def start(self, name: str):
        self.stop()
        self._name, self._t = name, time.perf_counter()
        if self.progress is not None:
            self.progress(name, _PHASES.index(name) / len(_PHASES))

    def stop(self):
        if self._name is not None:
            self.timings[self._name] = time.perf_counter() - self._t
            self._name = None


def _provenance(study: Study) -> dict:
    import scipy

    return {"smartbeam": __version__, "study_hash": hashlib.sha256(repr(study).encode())
            .hexdigest()[:16], "seeds": {"analysis": study.analysis.seed,
                                         **{c.name: dict(c.params).get("seed") for c in
                                            study.loads if dict(c.params).get("seed")
                                            is not None}},
            "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "platform": platform.platform(),
            "numerics": numerics_fingerprint()}


def _check_loads(study, model) -> None:
    """Every load's nodes exist (with a free transverse DOF) on the design mesh: a
    ConfigError naming ``loads.<name>.node(s)`` now, not when the simulations start."""
    for case in study.loads:
        load = case.build()
        field = "node" if case.kind == "impulse" else "nodes"
        resolve_nodes(model, load.nodes, f"loads.{case.name}.{field}")


def _model_phase(study):
    model = assemble(study.beam)
    _check_loads(study, model)
    truth = assemble(replace(study.beam, n_elements=study.analysis.truth_elements))
    conv = {n: assemble(replace(study.beam, n_elements=n)).natural_frequencies(4)
            for n in study.analysis.convergence_elements}
    return model, truth, conv


def _ratio(reference: float, value: float) -> float:
    """reference / value; nan when either is not finite (a diverged run), inf for 0."""
    if not (np.isfinite(reference) and np.isfinite(value)):
        return float("nan")
    return reference / value if value > 0 else float("inf")


def _held_K(outcome):
    """The controller of ``outcome`` as arrays (a recipe), without building the lazy
    ``control.StateSpace`` (only a user who reads ``.K`` imports python-control)."""
    return held_system(outcome, "K")


def _simulations(model, plant, outcomes, study):
    ctrls = {name: _held_K(o) for name, o in outcomes.items() if name == "none" or o.stable}
    a = study.analysis
    loads = {}
    for case in study.loads:
        res = simulate_many(model, case.build(), ctrls, plant=plant, t_end=a.t_end, dt=a.dt,
                            voltage_limit=a.voltage_limit)
        base = res["none"]
        rms0, peak0 = base.rms("tip"), base.peak("tip")
        loads[case.name] = {
            name: LoadOutcome(result=r, tip_peak_m=r.peak("tip"), tip_rms_m=r.rms("tip"),
                              rms_reduction=_ratio(rms0, r.rms("tip")),
                              peak_reduction=_ratio(peak0, r.peak("tip")),
                              voltage_peak_v=float(np.max(np.abs(r.voltage), initial=0.0)),
                              voltage_command_peak_v=float(np.max(np.abs(r.voltage_command),
                                                                  initial=0.0)),
                              saturated_fraction=r.saturated_fraction)
            for name, r in res.items()}
    return loads


def _spillover(truth, plant, outcomes, study):
    Pt = make_plant(truth, measurement=plant.measurement, voltage_weight=plant.voltage_weight,
                    sensor_noise=plant.sensor_noise)
    out = {}
    for name, o in outcomes.items():
        if _held_K(o) is None:
            continue
        A = np.asarray(lft_arrays(Pt, _held_K(o)).A)
        re = float(np.max(np.linalg.eigvals(A).real))
        out[name] = SpilloverVerdict(stable=re < 0, max_real_part=re,
                                     truth_elements=study.analysis.truth_elements,
                                     detail=f"{held_system(Pt, 'sys').nstates}-state "
                                            "truth plant, "
                                            f"{o.order}-state controller")
    return out


_DESIGNS = ("H2", "Hinf", "Ks", "mu")
#: the study's robust-performance specification with mu-synthesis on: worst-case gain over
#: the box at most this times the nominal H-infinity optimum
RP_SPEC = 1.1


def _worst_case_claims(worst: dict, gamma_opt) -> tuple:
    """One claim per controller: worst-case gain <= 1.1 gamma_opt on the whole box."""
    out = []
    for name, w in (worst or {}).items():
        text = (f"{name}: robust performance, worst-case gain over the box <= {RP_SPEC:g} "
                "gamma_opt")
        if isinstance(w, Failure):
            out.append(Claim(text, False, str(w), "fails"))
            continue
        lo, hi = w.lower / gamma_opt, w.upper / gamma_opt
        verdict = "holds" if hi <= RP_SPEC else "fails" if lo > RP_SPEC else "undecided"
        out.append(Claim(text, verdict == "holds", f"worst-case gain in [{lo:.4g}, {hi:.4g}] "
                         f"gamma_opt (gamma_opt = {gamma_opt:.4g}); certified upper bound by "
                         "skewed mu, lower bound by a rebuilt perturbation", verdict))
    return tuple(out)


def _nominal_verdict(lim, effort: float) -> tuple[str, str]:
    """(verdict, why) of ||w_p S||_inf < 1 for a controller whose peak is not below 1."""
    if lim is None or isinstance(lim, Failure):
        return "fails", "" if lim is None else f"; best possible not computed: {lim}"
    if lim.analytic >= 1:
        return "impossible", (f"; impossible for every stabilizing controller: {lim.reason} "
                              "(proof in docs/paper-reproduction.md)")
    if lim.lower >= 1:
        return "impossible", (f"; no stabilizing controller reaches ||[w_p S; w_u K S]||_inf "
                              f"below {lim.lower:.4g} (certified infeasible level) with "
                              f"w_u = 1/{effort:g}: not with at most {effort:g} V on an "
                              "actuator per volt on a sensor")
    if lim.achieved < 1:
        return "achievable", (f"; fails for this controller but is achievable: the optimal "
                              f"mixed-sensitivity design reaches {lim.achieved:.4g}")
    return "fails", (f"; best possible in [{lim.lower:.4g}, {lim.achieved:.4g}] (undecided "
                     "whether 1 is reachable)")


def _performance_claims(perf, limits, study) -> list[Claim]:
    """The paper's nominal and robust performance claims (Section 3.5: its Ks controller;
    the H-infinity controller when Ks is disabled), each with a verdict."""
    name = "Ks" if "Ks" in perf else "Hinf"
    p = perf.get(name)
    if p is None or isinstance(p, Failure):
        return [Claim(f"{name}: nominal and robust performance (paper: 0.13 and 0.859)", False,
                      str(p) if p else "not computed", "fails")]
    lim = limits.get(study.weights.performance)
    band = p.band_peaks or {}
    holds_n = bool(p.nominal_peak < 1)
    verdict_n, why = ("holds", "") if holds_n else _nominal_verdict(lim, study.ks.effort)
    if p.peak_upper < 1:
        verdict_r, why_r = "holds", ""
    elif verdict_n == "impossible" and lim is not None and lim.analytic >= 1:
        verdict_r, why_r = "impossible", ("; impossible for every controller, since mu >= "
                                          "||w_p S||_inf (the nominal plant is in the box)")
    elif p.peak_lower >= 1:
        verdict_r, why_r = "fails", "; fails for this controller (certified lower bound >= 1)"
    else:
        verdict_r, why_r = "fails", "; undecided for this controller (1 lies in the interval)"
    return [
        Claim(f"{name}: nominal performance ||w_p S||_inf < 1 (paper: 0.13)", holds_n,
              f"peak {p.nominal_peak:.4g} at {p.nominal_peak_frequency:.4g} rad/s; on the "
              f"band {p.band}: {band.get('nominal', float('nan')):.4g}{why}", verdict_n),
        Claim(f"{name}: robust performance mu < 1 (paper: 0.859)", bool(p.peak_upper < 1),
              f"mu peak in [{p.peak_lower:.4g}, {p.peak_upper:.4g}] at "
              f"{p.peak_frequency:.4g} rad/s; on the band: upper "
              f"{band.get('mu_upper', float('nan')):.4g}{why_r}", verdict_r),
    ]


def _claims(result_parts, study) -> tuple[Claim, ...]:
    rs, loads, spill, outcomes, perf, limits = result_parts
    claims = []
    for name in ("H2", "Hinf") + tuple(n for n in ("Ks", "mu") if n in outcomes):
        m = rs.get(name)
        if m is None or isinstance(m, Failure):
            claims.append(Claim(f"{name}: robust stability for the study's uncertainty "
                                "(margin > 1)", False, str(m) if m else "not computed"))
        else:
            lo, hi = m.margin
            claims.append(Claim(f"{name}: robust stability for the study's uncertainty "
                                "(margin > 1)", lo > 1.0,
                                f"margin in [{lo:.4g}, {hi:.4g}]"))
    for lname, per in loads.items():
        for name in _DESIGNS:
            if name in per:
                o = per[name]
                red = o.rms_reduction
                detail = (f"RMS reduced {red:.3g}x" if np.isfinite(red) else
                          "the simulation diverged (non-finite response)"
                          if not np.isfinite(o.tip_rms_m) else f"RMS reduced {red:.3g}x")
                claims.append(Claim(f"{name} reduces the tip RMS under the {lname} load",
                                    bool(np.isfinite(o.tip_rms_m) and red > 1.0), detail))
    limit = study.analysis.voltage_limit
    vmax = max((o.voltage_peak_v for per in loads.values() for o in per.values()), default=0.0)
    claims.append(Claim(f"Applied voltages stay within +-{limit:g} V", vmax <= limit * (1 + 1e-12),
                        f"largest applied voltage {vmax:.4g} V"))
    for name in _DESIGNS:
        if name in spill:
            v = spill[name]
            claims.append(Claim(f"{name}: the truth-model ({v.truth_elements} elements) closed "
                                "loop is stable (no spillover instability)", v.stable,
                                f"max real part of closed-loop poles {v.max_real_part:.4g} 1/s"))
    return tuple(claims + _performance_claims(perf, limits, study))


@with_blas_threads
def run_study(study: Study | None = None, progress=None, workers: int | None = None
              ) -> StudyResult:
    """Run the whole study (the paper's by default) and return every result.

    Parameters
    ----------
    study : Study, optional
        From :func:`~smartbeam.study.spec.paper_study` or a TOML file
        (:func:`smartbeam.io.study_config.load_study`).
    progress : callable, optional
        ``progress(phase, fraction_done)`` is called at the start of each phase.
    workers : int, optional
        Processes for the mu-analyses (robust stability and performance of each
        model-based controller; :mod:`smartbeam.study.mu_phase`). Default: one per usable
        core, up to the number of analyses, and 1 inside a daemonic process (a Dask worker).
        The numbers do not depend on it.
    """
    study = paper_study() if study is None else study
    t0 = time.perf_counter()
    clock, errors = _Clock(progress), {}
    # the mu workers start now, so that their imports overlap the model and design phases
    expected = (2 + int(study.musyn.enabled)) * (int(study.h2.enabled) + int(study.hinf.enabled)
                                                  + int(study.ks.enabled)
                                                  + int(study.musyn.enabled))
    with MuPhase(default_workers(expected) if workers is None else workers) as mu:
        clock.start("model")
        model, truth, conv = _model_phase(study)
        w = study.weights
        P = make_plant(model, voltage_weight=w.voltage_weight, sensor_noise=w.sensor_noise)
        u = study.uncertainty
        up = uncertain_plant(model, u.for_plant(), combine=u.combine,
                             voltage_weight=w.voltage_weight, sensor_noise=w.sensor_noise)
        weight = weight_recipe(study, model)
        clock.start("design")
        outcomes: dict = {}

        def designed(name, K, err):
            # each controller's mu-analyses start as soon as it exists (the workers run
            # them while the next controller is designed); DVF on collocated rate sensors
            # is passive, stable for every positive M, D, K, so mu-analysis is spent on
            # the model-based designs only
            o = outcomes[name] = closed_loop_outcome(name, K, P, err)
            if _held_K(o) is not None and o.stable and name not in ("none", "DVF"):
                mu.submit(up, {name: _held_K(o)}, weight, study.analysis,
                          worst_case=study.musyn.enabled)

        designs = design_controllers(study, P, up, errors, weight, on_design=designed)
        outcomes = {name: outcomes[name] for name in designs["controllers"]}
        # while the mu-analyses run in the workers: what no controller can do, frequency
        # curves, simulations, spillover
        limits = performance_limits(study, P, model)
        clock.start("simulation")
        sens = {name: sensitivity_curves(P, _held_K(o), weight, study)
                for name, o in outcomes.items() if _held_K(o) is not None and o.stable}
        loads = _simulations(model, P, outcomes, study)
        clock.start("spillover")
        spill = _spillover(truth, P, outcomes, study)
        rs, samples, perf = mu.results(errors, clock=clock)
        per_parameter, worst = mu.per_parameter, mu.worst_case
        clock.stop()
        clock.timings.update(mu.timings)
    clock.timings["total"] = time.perf_counter() - t0
    if progress is not None:
        progress("done", 1.0)
    return StudyResult(
        study=study, model=model, truth_model=truth,
        frequencies_hz=model.natural_frequencies(model.n_coords),
        truth_frequencies_hz=truth.natural_frequencies(min(20, truth.n_coords)),
        mesh_convergence=conv, plant=P, uncertain=up, hinf_plant=designs["hinf_plant"],
        weight=weight, h2=designs["h2"], hinf=designs["hinf"], ks=designs["ks"],
        musyn=designs["musyn"], gamma_opt=designs["gamma_opt"], worst_case=worst,
        limits=limits, controllers=outcomes,
        robust_stability=rs, performance=perf, sensitivity=sens, sampling=samples,
        loads=loads, spillover=spill,
        claims=_claims((rs, loads, spill, outcomes, perf, limits), study)
        + _worst_case_claims(worst, designs["gamma_opt"]),
        assumptions=study.assumptions(), timings_s=dict(clock.timings),
        provenance=_provenance(study), errors=errors, parameter_margins=per_parameter)
