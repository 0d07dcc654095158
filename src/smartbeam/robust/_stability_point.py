"""A destabilizing perturbation of the uncertainty channels alone as a lower bound on the
robust-performance mu.

With the performance block at zero, :math:`\\hat\\Delta = \\mathrm{diag}(\\Delta, 0)`, the
robust-performance matrix gives :math:`\\det(I - N\\hat\\Delta) = \\det(I - N_{11}\\Delta)`, so a
:math:`\\Delta` that destabilizes the loop (a closed-loop pole at :math:`\\pm j\\omega_c`) makes
:math:`I - N(j\\omega_c)\\hat\\Delta` singular: :math:`\\mu_{\\hat\\Delta}(N(j\\omega_c)) \\ge
1/\\max_i|\\delta_i|`. Robust performance implies robust stability, and this is that
implication as a number. It matters where the real-parameter mu of the stability channels has
a kink between grid points that a frequency sweep misses (a weak performance weight); the
parameter-space search of :func:`~smartbeam.robust._ray.ray_search` finds it in parameter
space instead.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..systems.blocks import RealRepeated, as_structure
from ._mu_power import verify_perturbation
from ._ray import perturbation_bounds, ray_search, unit_eigenvalue
from .mu import MuBounds

__all__ = ["stability_point"]


def _from_margin(margin, channels, sizes) -> tuple[float, np.ndarray] | None:
    """(omega_c, Delta of the uncertainty channels) of a StabilityMargin, or None."""
    if isinstance(margin, bool) or not hasattr(margin, "destabilizing_delta"):
        raise ConfigError("stability", margin, "must be robstab's result for this loop, None "
                          "(search the parameter box) or False (skip)")
    delta = margin.destabilizing_delta
    if delta is None:
        return None
    missing = [c for c in channels if c not in delta]
    if missing:
        raise ConfigError("stability", sorted(delta), "must be robstab's result for this "
                          f"uncertain plant (its channels: {', '.join(channels)})")
    values = np.array([delta[c] for c in channels], dtype=float)
    return float(margin.critical_frequency), np.diag(np.repeat(values, sizes)).astype(complex)


def stability_point(Md, M_at, channels, blocks_rs, blocks_rp, stability, rtol: float,
                    max_time: float) -> tuple[float, MuBounds] | None:
    """``(omega_c, bounds)``: robust-performance bounds at the frequency of a verified
    destabilizing perturbation of the uncertainty channels (lower bound and perturbation
    from it, upper bound certified there), or None when there is none to use.

    ``Md``: the loop seen by the uncertainty (arrays); ``M_at(omega)``: the
    robust-performance matrix at ``omega`` (``inf``: its feedthrough; None if it has none);
    ``channels``: the uncertain parameters' names, one per block of ``blocks_rs``.
    ``stability``: None
    (search the parameter box's directions when every block is real repeated), a
    :class:`~smartbeam.robust.margins.StabilityMargin` of the same loop (its destabilizing
    values; ConfigError if they do not destabilize this loop), or False (none).
    """
    if stability is False:
        return None
    st = as_structure(blocks_rs)
    sizes = [b.n for b in st.blocks]
    if stability is None:
        if not all(isinstance(b, RealRepeated) for b in st.blocks):
            return None
        rr = ray_search(Md, sizes, max_time=max_time)
        if rr is None:
            return None
        found = (float(rr.omega), rr.perturbation)
    else:
        found = _from_margin(stability, channels, sizes)
        if found is None:
            return None
    omega, Drs = found
    M = M_at(omega)
    if M is None:                           # no matrix there (a callable weight at infinity)
        return None
    nd, n = Drs.shape[0], M.shape[0]
    D = np.zeros((n, n), dtype=complex)
    D[:nd, :nd] = Drs
    D = D / unit_eigenvalue(M, D)
    if not verify_perturbation(M, D):
        if stability is None:
            return None
        raise ConfigError("stability", f"destabilizing values at {omega:.6g} rad/s",
                          "do not make this loop singular: pass robstab's result for the "
                          "same uncertain plant and controller")
    lo = 1.0 / float(np.abs(np.diag(D)).max())     # D is diagonal (real repeated blocks)
    return omega, perturbation_bounds(M, blocks_rp, D, lo, rtol, "a destabilizing "
                                      "perturbation of the uncertainty channels")
