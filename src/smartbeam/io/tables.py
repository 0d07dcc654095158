"""The TOML tables of a beam or a study (the inverse of the validating readers in
:mod:`smartbeam.io.config` and :mod:`smartbeam.io.study_config`), without their validation
library: writing a run's ``study.toml`` imports no pydantic."""

from __future__ import annotations

import dataclasses

from ..beam.spec import RayleighDamping, SmartBeam
from ..study.spec import Study

__all__ = ["beam_to_dict", "study_to_dict"]


def beam_to_dict(spec: SmartBeam) -> dict:
    """The TOML tables of ``spec`` (inverse of :func:`smartbeam.io.config.beam_from_dict`)."""
    beam = {k: getattr(spec, k) for k in ("length", "width", "thickness", "n_elements",
                                          "theory", "boundary", "rotary_inertia",
                                          "sensor_gain", "tip_mass", "tip_inertia")}
    d = spec.damping
    damping = ({"kind": "rayleigh", "ratios": list(d.ratios), "modes": list(d.modes)}
               if isinstance(d, RayleighDamping) else {"kind": "modal",
                                                       "ratios": list(d.ratios)})
    if isinstance(d, RayleighDamping) and d.direct:
        damping = {"kind": "rayleigh", "alpha": d.alpha, "beta": d.beta}
    out = {"beam": beam, "material": dataclasses.asdict(spec.material)}
    if spec.piezo is not None:
        out["piezo"] = dataclasses.asdict(spec.piezo)
    out["damping"] = damping
    out["patches"] = [{k: v for k, v in dataclasses.asdict(p).items()
                       if not (k == "d31" and v is None)} for p in spec.patches]
    return out


def study_to_dict(study: Study) -> dict:
    """The TOML tables of ``study`` (inverse of
    :func:`smartbeam.io.study_config.study_from_dict`)."""
    out = beam_to_dict(study.beam)
    patches = out.pop("patches")
    for name in ("uncertainty", "weights", "h2", "hinf", "ks", "musyn", "dvf", "analysis"):
        d = dataclasses.asdict(getattr(study, name))
        if name == "uncertainty":
            phys = d.pop("physical")
            if not d["combine"]:
                d.pop("combine")
            if phys:
                d["physical"] = {k: dict(v) if isinstance(v, tuple) else v for k, v in phys}
        out[name] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()
                     if v is not None}
    out["loads"] = {c.name: {"kind": c.kind, **{k: (list(v) if isinstance(v, tuple) else v)
                                              for k, v in c.params}} for c in study.loads}
    out["patches"] = patches
    return out
