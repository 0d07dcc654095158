"""Controller input: validation, signal-name matching and reordering (internal).

A controller is used in positive feedback, u = K y (python-control's ``lft`` convention). A
``control.StateSpace`` (or TransferFunction) must name its inputs after the plant's
measurements (``y[i]``) and its outputs after the plant's controls (``u[i]``), in any order; it
is reordered to the plant's order. A tuple ``(A, B, C, D)`` or a static gain matrix (nu x ny)
carries no names and is taken in the plant's order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..systems._ss import held_system, system_of

__all__ = ["ControllerArrays", "controller_arrays"]


@dataclass(frozen=True, eq=False)
class ControllerArrays:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float          # 0 for continuous time


def _float(name, M, shape):
    try:
        M = np.atleast_2d(np.asarray(M, dtype=float))
    except (TypeError, ValueError):
        raise ConfigError(name, type(M).__name__, "must be a real matrix") from None
    if shape is not None and M.shape != shape:
        raise ConfigError(name, M.shape, f"must have shape {shape}")
    if not np.all(np.isfinite(M)):
        raise ConfigError(name, "NaN/inf", "has NaN or infinite entries")
    return M


def _order(have: list[str], want: list[str], what: str, hint: str) -> np.ndarray:
    if sorted(have) != sorted(want):
        raise ConfigError(f"controller.{what}", have,
                          f"must be the plant's signals {want} (any order). {hint}")
    return np.array([have.index(s) for s in want])


def _named(K, ny, nu, y_names, u_names, name):
    if hasattr(K, "num") and hasattr(K, "den"):     # control.TransferFunction
        import control

        K = control.ss(K)
    inputs, outputs = list(K.input_labels), list(K.output_labels)
    hint = ("A controller from sb.h2syn/sb.hinfsyn has them; for your own give "
            "control.ss(A, B, C, D, inputs=[...y names], outputs=[...u names]) or pass "
            "the tuple (A, B, C, D) in the plant's signal order.")
    ii = _order(inputs, y_names, "inputs", hint)
    oo = _order(outputs, u_names, "outputs", hint)
    dt = getattr(K, "dt", 0)
    if dt is True:
        raise ConfigError(f"{name}.dt", dt, "a discrete controller needs a numeric sample time")
    dt = float(dt or 0.0)
    A = _float(f"{name}.A", K.A, None) if np.size(K.A) else np.zeros((0, 0))
    n = A.shape[0]
    B = _float(f"{name}.B", K.B, None).reshape(n, ny)[:, ii]
    C = _float(f"{name}.C", K.C, None).reshape(nu, n)[oo]
    D = _float(f"{name}.D", K.D, (nu, ny))[oo][:, ii]
    return ControllerArrays(A, B, C, D, dt)


def controller_arrays(K, plant, name: str = "controller") -> ControllerArrays | None:
    """Plain arrays of ``K`` in the plant's signal order, or None for no controller."""
    if K is None:
        return None
    K = system_of(K)           # an H2Result / HinfResult: its controller, not built
    ny, nu = plant.ny, plant.nu
    psys = held_system(plant, "sys")
    y_names = list(psys.output_labels[-ny:])
    u_names = list(psys.input_labels[-nu:])
    if hasattr(K, "input_labels") and hasattr(K, "output_labels"):
        return _named(K, ny, nu, y_names, u_names, name)
    if isinstance(K, tuple | list) and len(K) == 4:
        A = _float(f"{name}.A", K[0], None) if np.size(K[0]) else np.zeros((0, 0))
        n = A.shape[0]
        if A.shape != (n, n):
            raise ConfigError(f"{name}.A", A.shape, "must be square")
        B = _float(f"{name}.B", K[1], None).reshape(n, -1) if n else np.zeros((0, ny))
        C = _float(f"{name}.C", K[2], None).reshape(-1, n) if n else np.zeros((nu, 0))
        if B.shape != (n, ny) or C.shape != (nu, n):
            raise ConfigError(name, (B.shape, C.shape),
                              f"B must be {n} x {ny} (measurements) and C {nu} x {n} (controls)")
        D = _float(f"{name}.D", K[3], (nu, ny))
        return ControllerArrays(A, B, C, D, 0.0)
    if isinstance(K, np.ndarray) or isinstance(K, list | tuple):
        D = _float(name, K, (nu, ny))
        return ControllerArrays(np.zeros((0, 0)), np.zeros((0, ny)), np.zeros((nu, 0)), D, 0.0)
    raise ConfigError(name, type(K).__name__,
                      "must be a control.StateSpace, (A, B, C, D), a gain matrix or None")
