"""Frequency-domain quantities of a study: the performance weight, S and T."""

from __future__ import annotations

import numpy as np

from ..systems._ss import transfer_recipe
from ..systems.closed_loop import controller_arrays
from ..systems.freqresp import freqresp
from ..systems.lft import output_sensitivity_arrays
from ..systems.weight import weight_magnitude
from .result import SensitivityCurves

__all__ = ["performance_weight", "weight_recipe", "sensitivity_curves", "study_omega"]


def weight_recipe(study, model):
    """w_p(s) as a :class:`~smartbeam.systems._ss.TransferRecipe`: its coefficients and a
    state-space realization, without importing python-control (see
    :class:`~smartbeam.study.spec.Weights`)."""
    w = study.weights
    if w.performance == "paper":
        return transfer_recipe([1.0, 2.0, 10.0], [1.0, 70.0, 0.01])  # Eq. 3.26
    w1 = 2 * np.pi * float(model.natural_frequencies(1)[0])
    z, k = w.performance_damping, w.performance_gain
    return transfer_recipe([k * 2 * z * w1, 0.0], [1.0, 2 * z * w1, w1**2])


def performance_weight(study, model):
    """w_p(s) as a control.TransferFunction (see :class:`~smartbeam.study.spec.Weights`)."""
    return weight_recipe(study, model).build()


def study_omega(study, model) -> np.ndarray:
    """Log grid over [1e-2, 10 x highest design mode] rad/s plus points at every mode."""
    a = study.analysis
    wmax = 10 * 2 * np.pi * float(model.natural_frequencies(model.n_coords)[-1])
    base = np.logspace(-2, np.log10(wmax), a.n_frequencies)
    modes = 2 * np.pi * model.natural_frequencies(model.n_coords)
    extra = np.concatenate([modes * f for f in (0.98, 0.995, 1.0, 1.005, 1.02)])
    return np.unique(np.concatenate([base, extra, list(a.band_rad_s)]))


def sensitivity_curves(P, K, weight, study) -> SensitivityCurves:
    """sigma(S) and sigma(T) at the plant output, S = (I - G K)^-1 (positive feedback).

    S is evaluated as the closed loop from an output disturbance to y (finite wherever the
    loop is stable, also at an undamped plant's poles, where G itself is infinite), and
    T = I - S."""
    omega = study_omega(study, P.model)
    n = P.ny
    k = controller_arrays(K, n, P.nu)
    cl = output_sensitivity_arrays(P, (k.A, k.B, k.C, k.D))
    S = np.moveaxis(freqresp((cl.A, cl.B, cl.C, cl.D), omega), -1, 0)
    T = np.eye(n)[None] - S
    sS = np.linalg.svd(S, compute_uv=False)
    sT = np.linalg.svd(T, compute_uv=False)
    wp = weight_magnitude(weight)(omega)
    return SensitivityCurves(omega=omega, S_max=sS[:, 0], S_min=sS[:, -1], T_max=sT[:, 0],
                             T_min=sT[:, -1], inv_weight=1.0 / wp)
