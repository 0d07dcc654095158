"""A reference LQG (= H2 for the smart-beam plant) controller for tests and benchmarks.

For the plant of :func:`~smartbeam.plant` (C1' D12 = 0, B1 D21' = 0) the H2-optimal
controller is the LQG controller with state weight C1'C1, control weight D12'D12, process
noise B1 B1' and measurement noise D21 D21' (Doyle, Glover, Khargonekar & Francis, IEEE TAC 34
(1989), Sec. III). Built with python-control's ``lqr``/``lqe``; returned in positive feedback
u = K y with the plant's signal names. Internal: the library's synthesis is ``sb.h2syn``.
"""

from __future__ import annotations

import numpy as np

from ..systems._ss import held_system, partition, to_statespace

__all__ = ["lqg"]


def lqg(P, state_scale: float = 1.0, noise_scale: float = 1.0):
    """LQG controller for the GeneralizedPlant ``P`` (``state_scale`` multiplies C1'C1,
    ``noise_scale`` the measurement-noise covariance)."""
    import control

    _, (A, B1, B2, C1, C2, D11, D12, D21, D22) = partition(P, P.ny, P.nu)
    Q = state_scale * C1.T @ C1
    R = D12.T @ D12
    Fc, _, _ = control.lqr(A, B2, 0.5 * (Q + Q.T), 0.5 * (R + R.T))
    G = B1 @ B1.T
    V = noise_scale * D21 @ D21.T
    G, V = 0.5 * (G + G.T), 0.5 * (V + V.T)
    L, _, _ = control.lqe(A, np.eye(A.shape[0]), C2, G, V)
    AK = A - B2 @ Fc - L @ C2
    ny, nu = P.ny, P.nu
    s = held_system(P, "sys")
    return to_statespace(AK, L, -Fc, np.zeros((nu, ny)),
                         inputs=s.output_labels[-ny:], outputs=s.input_labels[-nu:],
                         name="lqg")
