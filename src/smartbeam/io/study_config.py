"""TOML study files: the beam file's tables plus ``[uncertainty]``, ``[weights]``, ``[h2]``,
``[hinf]``, ``[ks]``, ``[musyn]``, ``[dvf]``, ``[loads.<name>]`` and ``[analysis]``.

Every table or key left out takes the paper study's value; ``[loads]`` given in the file
replace the default four load cases (a load table needs ``kind`` plus that load's fields).
"""

from __future__ import annotations

import dataclasses

from pydantic import ConfigDict, ValidationError

from ..errors import ConfigError
from ..study.spec import (
    Analysis,
    DVFDesign,
    H2Design,
    HinfDesign,
    KsDesign,
    LoadCase,
    MusynDesign,
    Study,
    Uncertainty,
    Weights,
    paper_study,
)
from .config import (
    COMMENTS,
    BeamFile,
    beam_from_dict,
    read_toml,
    validation_error,
)
from .tables import study_to_dict
from .toml import dumps

__all__ = ["study_from_dict", "load_study", "study_to_dict", "example_study_toml"]

_STRICT = ConfigDict(extra="forbid", strict=True)
LOAD_FIELDS = {
    "impulse": {"force", "node", "duration"},
    "sinusoid": {"amplitude", "frequency", "nodes"},
    "periodic-impulse": {"amplitude", "period", "duration", "nodes"},
    "white-noise": {"intensity", "nodes", "seed"},
}


def _table(cls, **types):
    fields = {f.name: (types.get(f.name, f.type), None) for f in dataclasses.fields(cls)}
    from pydantic import create_model

    return create_model(f"{cls.__name__}Table", __config__=_STRICT, **fields)


class StudyFile(BeamFile):
    uncertainty: _table(Uncertainty, mass=float | None, damping=float | None,
                        stiffness=float | None,
                        physical=dict[str, float | dict[str, float]] | None,
                        combine=bool | None) = None
    weights: _table(Weights, performance=str | None, performance_gain=float | None,
                    performance_damping=float | None, voltage_weight=float | None,
                    sensor_noise=float | None) = None
    h2: _table(H2Design, enabled=bool | None) = None
    hinf: _table(HinfDesign, enabled=bool | None, backoff=float | None,
                 rtol=float | None, setup=str | None) = None
    ks: _table(KsDesign, enabled=bool | None, effort=float | None, backoff=float | None,
               rtol=float | None) = None
    musyn: _table(MusynDesign, enabled=bool | None, level=float | None, max_iter=int | None,
                  order=int | None, max_time=float | None) = None
    dvf: _table(DVFDesign, enabled=bool | None, gain=float | None) = None
    analysis: _table(Analysis, band_rad_s=list[float] | None, truth_elements=int | None,
                     t_end=float | None, dt=float | None, voltage_limit=float | None,
                     n_frequencies=int | None, samples=int | None, seed=int | None,
                     mu_time_limit=float | None,
                     convergence_elements=list[int] | None,
                     certify_axis=bool | None) = None
    loads: dict[str, dict] | None = None


def _set(model) -> dict:
    if model is None:
        return {}
    return {k: (tuple(v) if isinstance(v, list) else v)
            for k, v in model.model_dump().items() if v is not None}


def _load_case(name: str, table: dict) -> LoadCase:
    table = dict(table)
    kind = table.pop("kind", None)
    if kind not in LOAD_FIELDS:
        raise ConfigError(f"loads.{name}.kind", kind,
                          f"must be one of {tuple(LOAD_FIELDS)}")
    for key in table:
        if key not in LOAD_FIELDS[kind]:
            raise ConfigError(f"loads.{name}.{key}", table[key],
                              f"unknown key for a {kind} load (allowed: "
                              f"{', '.join(sorted(LOAD_FIELDS[kind]))})")
    case = LoadCase(name, kind, tuple((k, tuple(v) if isinstance(v, list) else v)
                                      for k, v in table.items()))
    case.build()  # validates the load's own fields, naming them
    return case


def _uncertainty(table) -> Uncertainty:
    """``[uncertainty]``: with ``[uncertainty.physical]`` the paper's fractions left out are 0
    (the two kinds overlap; ``combine = true`` keeps their defaults)."""
    kw = _set(table)
    if kw.get("physical"):
        kw["physical"] = tuple(kw["physical"].items())
        if not kw.get("combine"):
            for k in ("mass", "damping", "stiffness"):
                kw.setdefault(k, 0.0)
    elif "physical" in kw:
        raise ConfigError("uncertainty.physical", {}, "give at least one parameter or leave "
                          "the table out")
    return Uncertainty(**kw)


def study_from_dict(data: dict) -> Study:
    """A validated :class:`~smartbeam.study.spec.Study` from parsed TOML tables.

    Examples
    --------
    >>> s = study_from_dict({"uncertainty": {"stiffness": 0.2}})
    >>> s.uncertainty.stiffness, len(s.loads)
    (0.2, 4)
    """
    try:
        f = StudyFile.model_validate(data)
    except ValidationError as e:
        raise validation_error(e) from None
    beam_keys = {"beam", "material", "piezo", "patches", "damping"}
    beam = beam_from_dict({k: v for k, v in data.items() if k in beam_keys})
    parts = {
        "uncertainty": _uncertainty(f.uncertainty),
        "weights": Weights(**_set(f.weights)),
        "h2": H2Design(**_set(f.h2)),
        "hinf": HinfDesign(**_set(f.hinf)),
        "ks": KsDesign(**_set(f.ks)),
        "musyn": MusynDesign(**_set(f.musyn)),
        "dvf": DVFDesign(**_set(f.dvf)),
        "analysis": Analysis(**_set(f.analysis)),
    }
    loads = ()
    if f.loads is not None:
        if not f.loads:
            raise ConfigError("loads", {}, "give at least one [loads.<name>] table or leave "
                              "[loads] out for the paper's four cases")
        loads = tuple(_load_case(name, t) for name, t in f.loads.items())
    return paper_study(beam=beam, loads=loads, **parts)


def load_study(path) -> Study:
    """Read and validate a study file."""
    return study_from_dict(read_toml(path))


_STUDY_COMMENTS = {
    **COMMENTS,
    "uncertainty.mass": "fraction: M(1 + 0.1 d), |d| <= 1 (assumption)",
    "uncertainty.damping": "fraction (assumption)",
    "uncertainty.stiffness": "fraction (assumption)",
    "weights.performance": '"vibration" (default band-pass at mode 1) or "paper" (Eq. 3.26)',
    "weights.performance_gain": "peak of w_p at the first mode",
    "weights.performance_damping": "zeta of the band-pass weight",
    "weights.voltage_weight": "m/V: 500 V costs as much as 5 mm (assumption)",
    "weights.sensor_noise": "V of noise per unit noise input (assumption)",
    "hinf.backoff": "design at backoff * optimal gamma",
    "hinf.rtol": "relative accuracy of the gamma iteration",
    "hinf.setup": '"nominal" (H2 channels) or "robust" (Figure 5, Delta channels inside)',
    "ks.effort": "V/V: w_u = 1/effort on K S (1 V on a sensor -> at most this on an actuator)",
    "ks.backoff": "Ks (mixed sensitivity, paper Section 3.5) at backoff * optimal gamma",
    "ks.rtol": "relative accuracy of the gamma iteration",
    "musyn.enabled": "mu-synthesis controller 'mu' and every controller's worst-case gain",
    "musyn.level": "robust performance at level * gamma_opt (nominal Hinf optimum)",
    "musyn.order": "states of the reduced mu controller (0: not reduced)",
    "dvf.gain": "direct velocity feedback, V per sensor volt",
    "analysis.band_rad_s": "band for the performance peaks (the paper's 0.13 implies 10)",
    "analysis.truth_elements": "mesh of the truth model (spillover check)",
    "analysis.t_end": "s, length of each simulation",
    "analysis.dt": "s, simulation step = controller sampling period (assumption)",
    "analysis.voltage_limit": "V, actuator saturation (paper: +-500 V)",
    "analysis.n_frequencies": "frequency points of the curves",
    "analysis.samples": "Monte Carlo samples of the uncertainty box",
    "analysis.mu_time_limit": "s, wall-time bound of each mu analysis",
    "analysis.certify_axis": "certify mu on the whole frequency axis (interval certificates; "
                             "slower)",
}


def example_study_toml() -> str:
    """The paper's study as TOML (``smartbeam config --example``)."""
    header = ("smartbeam study: the paper's example (Stavroulakis et al., ECCOMAS 2004).\n"
              "Every table or key may be left out; it then takes this value. SI units.\n"
              "Values marked 'assumption' are not given in the paper "
              "(docs/paper-reproduction.md).\n"
              "[[patches]]: a patch may set d31 = -2.0e-10 (m/V) to override piezo.d31 for that\n"
              "pair only (default: piezo.d31).")
    return dumps(study_to_dict(paper_study()), _STUDY_COMMENTS, header)
