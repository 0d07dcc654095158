"""What no controller can do: the best achievable mixed-sensitivity level of each of the
study's sigma(S) specifications (paper Eq. 3.26 and the vibration weight)."""

from __future__ import annotations

from dataclasses import replace

from ..errors import Failure, SmartBeamError
from ..synthesis.sensitivity_limit import best_sensitivity
from .controllers import sensor_plant
from .frequency import weight_recipe

__all__ = ["SPECIFICATIONS", "performance_limits"]

#: The sigma(S) specifications every study reports a best possible value for.
SPECIFICATIONS = ("vibration", "paper")


def performance_limits(study, P, model) -> dict:
    """``{spec: SensitivityLimit or Failure}``: certified bounds on
    inf over stabilizing K of ||[w_p S; w_u K S]||_inf for each specification's weight w_p,
    with the study's effort weight w_u = 1 / ``ks.effort``.

    The lower end is a level the H-infinity synthesis proves infeasible (and, for a rate
    sensor, the analytic |w_p(0)| because S(0) = I); the upper end is the norm reached by a
    certified controller (the optimal mixed-sensitivity design).
    """
    G = sensor_plant(P)
    out = {}
    for kind in SPECIFICATIONS:
        s = replace(study, weights=replace(study.weights, performance=kind))
        try:
            out[kind] = best_sensitivity(G, weight_recipe(s, model),
                                         1.0 / study.ks.effort, rtol=study.ks.rtol)
        except SmartBeamError as e:
            out[kind] = Failure.from_exception(e)
    return out
