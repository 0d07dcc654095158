"""Textbook mu-synthesis problems (for the benchmark, the tests and the docs)."""

from __future__ import annotations

import numpy as np

__all__ = ["distillation"]


def distillation():
    r"""Skogestad & Postlethwaite (2005), Table 8.1: the distillation column's D-K problem.

    :math:`G = \frac{1}{75s+1}\begin{bmatrix}87.8 & -86.4\\108.2 & -109.6\end{bmatrix}`,
    diagonal input uncertainty :math:`w_I = (s + 0.2)/(0.5s + 1)` (two complex scalars),
    performance :math:`w_P = 0.5(10s + 1)/(10s + 10^{-5})` on the output sensitivity
    (the integrator of S&P's :math:`w_P` moved to :math:`-10^{-6}` rad/s, as dkpy does).

    Returns
    -------
    (A, B, C, D), blocks, nmeas, ncon
        Inputs [w_Delta (2); w (2); u (2)], outputs [z_Delta (2); z (2); y (2)], with
        ``y = -(G (u + w_Delta) + w)`` and positive feedback ``u = K y``; ``blocks`` is
        ``[[1, 1], [1, 1], [2, 2]]`` (MATLAB form).

    Examples
    --------
    >>> from smartbeam.design.examples import distillation
    >>> (A, B, C, D), blocks, nmeas, ncon = distillation()
    >>> A.shape, B.shape, C.shape, blocks
    ((6, 6), (6, 6), (6, 6), [[1, 1], [1, 1], [2, 2]])
    """
    G0 = np.array([[87.8, -86.4], [108.2, -109.6]])
    I2, Z2 = np.eye(2), np.zeros((2, 2))
    eps = 1e-6
    A = np.block([[-I2 / 75, Z2, Z2], [Z2, -2 * I2, Z2], [I2, Z2, -eps * I2]])
    B = np.block([[G0 / 75, Z2, G0 / 75], [Z2, Z2, I2], [Z2, I2, Z2]])
    C = np.block([[Z2, -3.6 * I2, Z2], [0.5 * I2, Z2, 0.5 * (0.1 - eps) * I2],
                  [-I2, Z2, Z2]])
    D = np.block([[Z2, Z2, 2 * I2], [Z2, 0.5 * I2, Z2], [Z2, -I2, Z2]])
    return (A, B, C, D), [[1, 1], [1, 1], [2, 2]], 2, 2
