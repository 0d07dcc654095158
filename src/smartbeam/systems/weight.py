"""The performance weight w_p(s) of robust performance (paper Eqs. 3.24-3.26) in the forms
the analyses use: state-space arrays (or a callable) and a magnitude function.

Kept apart from :mod:`smartbeam.robust.performance` so that shipping a weight to the mu
worker processes (or plotting it) does not import the mu machinery.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ._ss import as_arrays
from .freqresp import freqresp

__all__ = ["weight_parts", "weight_magnitude"]


def weight_parts(weight):
    """('ss', arrays) for a SISO LTI weight or a number, ('fun', callable) for a callable."""
    if isinstance(weight, int | float | np.floating) and not isinstance(weight, bool):
        w = float(weight)
        return "ss", as_arrays((np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)),
                                np.array([[w]])))
    if hasattr(weight, "num") and hasattr(weight, "den"):
        import control

        weight = control.ss(weight)
    if all(hasattr(weight, k) for k in "ABCD") or isinstance(weight, tuple):
        s = as_arrays(weight, "weight")
        if (s.noutputs, s.ninputs) != (1, 1):
            raise ConfigError("weight", (s.noutputs, s.ninputs), "must be scalar (SISO); "
                              "the weight is w_p(s) times the identity (Eq. 3.24)")
        if s.nstates and np.linalg.eigvals(s.A).real.max() >= 0:
            raise ConfigError("weight", "unstable", "the weight must be stable")
        return "ss", s
    if callable(weight):
        return "fun", weight
    raise ConfigError("weight", type(weight).__name__, "expected a SISO control "
                      "TransferFunction/StateSpace, a number, or a callable w_p(s)")


def weight_magnitude(weight):
    """|w_p(j omega)| as a function of omega (array in, array out), for any weight
    :func:`weight_parts` takes."""
    kind, W = weight_parts(weight)
    if kind == "ss":
        return lambda w: np.abs(freqresp(W, w)[0, 0])
    return lambda w: np.abs(np.asarray(W(1j * np.asarray(w)), dtype=complex).reshape(-1))
