"""The study's controllers: none, direct velocity feedback, H2, H-infinity and Ks."""

from __future__ import annotations

import numpy as np

from ..errors import Failure, SmartBeamError
from ..synthesis import h2 as h2_module
from ..synthesis import hinf as hinf_module
from ..synthesis.mixsyn import mixsyn
from ..systems._ss import as_arrays, held_system, recipe
from ..systems.lft import lft_arrays
from ..systems.norms import h2norm, hinfnorm
from .result import ControllerOutcome

__all__ = ["design_controllers", "closed_loop_outcome", "dvf_controller", "sensor_plant"]


def dvf_controller(gain: float, n: int):
    """Direct velocity feedback u = gain * y (static, positive feedback convention).

    With the rate (current) sensor, the collocated sensor map is -1 times the transposed
    actuator map (docs/model.md), so u = g y with g > 0 applies the force
    -g G_S B_a B_a^T q': pure damping, stable for every g > 0.
    """
    return recipe(np.zeros((0, 0)), np.zeros((0, n)), np.zeros((n, 0)), gain * np.eye(n),
                  inputs=[f"y[{i}]" for i in range(n)], outputs=[f"u[{i}]" for i in range(n)],
                  name="DVF")


def sensor_plant(P) -> tuple:
    """(A, B, C, D) of the plant G: actuator voltages u -> measured sensor signals y."""
    s = as_arrays(P)
    return s.A, s.B[:, P.nw:], s.C[P.nz:], s.D[P.nz:, P.nw:]


def _ks(study, P, weight, ctrls: dict, errors: dict):
    """The paper's Section 3.5 design: mixsyn on G with w_p on S and 1/effort on K S."""
    ks = study.ks
    try:
        r = mixsyn(sensor_plant(P), weight, 1.0 / ks.effort, rtol=ks.rtol,
                   backoff=ks.backoff)
    except SmartBeamError as e:
        msg = Failure.from_exception(e)
        ctrls["Ks"] = (None, msg)
        errors["Ks"] = msg
        return None
    ctrls["Ks"] = (held_system(r, "K"), None)
    return r


def _gamma_opt(study, P, hinf) -> float:
    """The nominal H-infinity optimum of the design channels (the study's Hinf's, if it was
    designed on them)."""
    if hinf is not None and study.hinf.setup == "nominal":
        return float(hinf.gamma_opt)
    return float(hinf_module.hinfsyn(held_system(P, "sys"), nmeas=P.ny, ncon=P.nu,
                                     rtol=1e-4).gamma_opt)


def _mu(study, P, up, hinf, ctrls: dict, errors: dict):
    """The mu-synthesis controller at ``musyn.level`` x gamma_opt (reduced, re-certified)."""
    from ..design.musyn import musyn  # off by default: imported when enabled

    m = study.musyn
    try:
        gopt = _gamma_opt(study, P, hinf)
        r = musyn(up, level=m.level * gopt, max_iter=m.max_iter, order=m.order or None,
                  max_time=m.max_time)
    except SmartBeamError as e:
        msg = Failure.from_exception(e)
        ctrls["mu"] = (None, msg)
        errors["mu"] = msg
        return None, float("nan")
    K = (held_system(r.reduced, "K") if r.reduced is not None and r.reduced.stable
         else held_system(r, "K"))
    ctrls["mu"] = (K, None)
    return r, gopt


class _Designed(dict):
    """The designs so far, ``name -> (K, Failure or None)``; ``on_design(name, K, error)``
    is called as each one is added."""

    def __init__(self, on_design):
        super().__init__()
        self.on_design = on_design

    def __setitem__(self, name, value):
        super().__setitem__(name, value)
        if self.on_design is not None:
            self.on_design(name, *value)


def design_controllers(study, P, up, errors: dict, weight=None, on_design=None) -> dict:
    """Design every enabled controller; failures go to ``errors`` and give K = None.

    ``weight``: the study's performance weight w_p (needed by the Ks design).
    ``on_design(name, K, error)``: called as each controller is designed (the study starts
    its mu-analyses then, while the next one is designed)."""
    ctrls: dict[str, tuple] = _Designed(on_design)
    ctrls["none"] = (None, None)
    if study.dvf.enabled:
        ctrls["DVF"] = (dvf_controller(study.dvf.gain, P.nu), None)
    h2 = hinf = None
    if study.h2.enabled:
        try:
            h2 = h2_module.h2syn(P)
            ctrls["H2"] = (held_system(h2, "K"), None)
        except SmartBeamError as e:
            msg = Failure.from_exception(e)
            ctrls["H2"] = (None, msg)
            errors["H2"] = msg
    hinf_plant = held_system(P if study.hinf.setup == "nominal" else up, "sys")
    if study.hinf.enabled:
        try:
            hinf = hinf_module.hinfsyn(hinf_plant, nmeas=P.ny, ncon=P.nu,
                                       rtol=study.hinf.rtol, backoff=study.hinf.backoff)
            ctrls["Hinf"] = (held_system(hinf, "K"), None)
        except SmartBeamError as e:
            msg = Failure.from_exception(e)
            ctrls["Hinf"] = (None, msg)
            errors["Hinf"] = msg
    ks = _ks(study, P, weight, ctrls, errors) if study.ks.enabled and weight is not None \
        else None
    mu, gopt = _mu(study, P, up, hinf, ctrls, errors) if study.musyn.enabled else (None, None)
    return {"controllers": dict(ctrls), "h2": h2, "hinf": hinf, "ks": ks, "musyn": mu,
            "gamma_opt": gopt, "hinf_plant": hinf_plant}


def _modes(poles: np.ndarray, n: int = 8) -> tuple:
    pairs = sorted((p for p in poles if p.imag > 0), key=abs)
    return tuple((float(abs(p) / (2 * np.pi)), float(-p.real / abs(p))) for p in pairs[:n])


def closed_loop_outcome(name, K, P, error=None) -> ControllerOutcome:
    """Closed loop of ``K`` on the nominal plant: poles, modes, H2 and H-infinity norms."""
    if K is None:
        sys = held_system(P, "sys")
        A = np.asarray(sys.A)
        poles = np.linalg.eigvals(A)
        if error is not None:
            return ControllerOutcome(name, None, 0, False, poles, _modes(poles), np.nan,
                                     np.nan, error)
        zw = (A, np.asarray(sys.B)[:, :P.nw], np.asarray(sys.C)[:P.nz],
              np.asarray(sys.D)[:P.nz, :P.nw])
        return ControllerOutcome(name, None, 0, bool(np.all(poles.real < 0)), poles,
                                 _modes(poles), h2norm(zw), hinfnorm(zw)[0])
    cl = lft_arrays(P, K)
    poles = np.linalg.eigvals(np.asarray(cl.A))
    stable = bool(np.all(poles.real < 0))
    h2 = h2norm(cl) if stable else np.inf
    hi = hinfnorm(cl)[0] if stable else np.inf
    return ControllerOutcome(name, K, K.nstates, stable, poles, _modes(poles), h2, hi, error)
