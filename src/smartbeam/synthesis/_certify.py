"""Independent recomputation of a designed closed loop (internal).

The closed loop is formed from the plant as given and the controller by the package's own
interconnection (:func:`smartbeam.systems.lft.lft_arrays`, positive feedback u = K y), not
from the Riccati data, and judged by its own eigenvalues and by
:func:`smartbeam.systems.norms.hinfnorm` / ``h2norm``. Controller and closed loop are
:class:`~smartbeam.systems._ss.SystemRecipe` objects: the results expose them as
``control.StateSpace`` built on first access, so a design never imports python-control.
"""

from __future__ import annotations

import numpy as np

from ..systems._ss import SystemRecipe, recipe
from ..systems.lft import lft_arrays

__all__ = ["controller_ss", "closed_loop", "spectral_abscissa"]


def controller_ss(K, ny, nu) -> SystemRecipe:
    """Recipe of the controller's ``control.StateSpace`` (inputs y, outputs u)."""
    Ak, Bk, Ck, Dk = K
    nk = Ak.shape[0]
    return recipe(Ak, Bk, Ck, Dk, inputs=[f"y[{i}]" for i in range(ny)],
                  outputs=[f"u[{i}]" for i in range(nu)],
                  states=[f"xK[{i}]" for i in range(nk)], name="K")


def closed_loop(P, Kss, nmeas, ncon) -> SystemRecipe:
    """Tzw = Fl(P, K) (positive feedback u = K y), states [x_P; x_K]."""
    return lft_arrays(P, Kss, nu=ncon, ny=nmeas)


def spectral_abscissa(cl) -> float:
    """Largest real part of the closed-loop eigenvalues."""
    A = np.asarray(cl.A, float)
    return float(np.max(np.linalg.eigvals(A).real)) if A.size else -np.inf
