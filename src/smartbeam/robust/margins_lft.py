"""``robstab(sys, blocks)``: the robust-stability margin of any closed-loop LFT system.

The system's first inputs and outputs are the Delta channels of the block structure (as in
MATLAB's ``robstab`` on an uncertain closed loop); the margin is 1/peak mu in units of the
structure (a Delta whose every block has norm below the margin keeps the loop stable). The
destabilizing Delta of the mu lower bound is verified by closing ``u = Delta y`` around the
system and finding a pole at the critical frequency.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import ConfigError
from ..systems._ss import as_arrays
from ..systems.blocks import ComplexFull, RealRepeated, as_structure
from ..systems.closed_loop import require_stable
from ..systems.freqresp import freqresp
from ._ray import perturbation_bounds, ray_search
from .guarantee import grid_only, whole_axis
from .mu_sweep import sweep_system

__all__ = ["POLE_TOL", "lft_margin_fields", "parameter_search", "sweep_fields"]

#: closed-loop pole of the rebuilt model must lie within this (relative) distance of j omega_c
POLE_TOL = 1e-5


def parameter_search(Md, blocks, rtol: float, max_time: float):
    """(omega_c, MuBounds) of the smallest destabilizing real parameters found by
    :func:`~smartbeam.robust._ray.ray_search` (purely real repeated structures), or None."""
    st = as_structure(blocks)
    if not all(isinstance(b, RealRepeated) for b in st.blocks):
        return None
    rr = ray_search(Md, [b.n for b in st.blocks], max_time=max_time)
    if rr is None:
        return None
    G = (np.asarray(Md[3], dtype=complex) if not np.isfinite(rr.omega)
         else freqresp(Md, [rr.omega])[..., 0])
    return rr.omega, perturbation_bounds(G, st, rr.perturbation.copy(), 1.0 / rr.t, rtol,
                                         "parameter-space search")


def sweep_fields(sw, Md, blocks, *, rtol: float, certify: bool, verification: dict,
                 notes, t0: float) -> dict:
    """The :class:`~smartbeam.robust.margins.StabilityMargin` fields that follow from the
    sweep ``sw`` of ``Md`` alone: the margin (its lower end on the whole axis when
    ``certify`` succeeds), the verdict, the curves, the guarantee and the timing."""
    lo_margin = 1.0 / sw.peak_upper if sw.peak_upper > 0 else np.inf
    up_margin = 1.0 / sw.peak_lower if sw.peak_lower > 0 else np.inf
    g = whole_axis(Md, blocks, sw.peak_upper, rtol=rtol) if certify else grid_only()
    if g.guaranteed:
        lo_margin = min(lo_margin, 1.0 / g.level)
    robust = True if lo_margin > 1 else (False if up_margin <= 1 else None)
    return dict(
        margin=(float(lo_margin), float(up_margin)), critical_frequency=sw.critical_frequency,
        robustly_stable=robust, omega=sw.omega, upper=sw.upper, lower=sw.lower,
        sigma_max=sw.sigma, peak_upper=sw.peak_upper, peak_lower=sw.peak_lower,
        peak_frequency=sw.peak_frequency, sigma_peak=sw.sigma_peak, verification=verification,
        notes=tuple(notes), elapsed=time.monotonic() - t0, guaranteed=g.guaranteed,
        certified_level=g.level, guarantee=g.text)


def _lft_verify(Md, delta: np.ndarray, w_c: float) -> dict:
    """Close u = Delta y around the system and locate its poles near +-j w_c."""
    A, B, C, D = Md
    if not np.isfinite(w_c):
        return {"pole_distance": np.nan, "max_real_part": np.nan, "tolerance": POLE_TOL,
                "verified": None, "detail": "critical at infinity (I - D Delta singular)"}
    E = np.eye(delta.shape[0]) - delta @ D
    Acl = A + B @ np.linalg.solve(E, delta @ C)
    poles = np.linalg.eigvals(Acl)
    dist = np.abs(poles - 1j * w_c) / max(1.0, w_c)
    k = int(np.argmin(dist))
    return {"pole_distance": float(dist[k]), "max_real_part": float(poles.real.max()),
            "closest_pole": complex(poles[k]), "tolerance": POLE_TOL,
            "verified": bool(dist[k] <= POLE_TOL)}


def _lft_values(structure, delta: np.ndarray) -> dict:
    """Each block's value in the destabilizing Delta: the scalar of a repeated block (real
    or complex), sigma_max of a full block."""
    out = {}
    for i, (b, rs, cs) in enumerate(zip(structure.blocks, structure.row_slices,
                                        structure.col_slices, strict=True)):
        blk = delta[rs, cs]
        if isinstance(b, RealRepeated):
            out[f"block {i}"] = float(blk[0, 0].real)
        elif isinstance(b, ComplexFull):
            out[f"block {i}"] = float(np.linalg.norm(blk, 2))
        else:
            out[f"block {i}"] = complex(blk[0, 0])
    return out


def lft_margin_fields(sys, blocks, omega, *, rtol, max_time, refine, full_curves, verify,
                      certify, t0) -> dict:
    """The :class:`~smartbeam.robust.margins.StabilityMargin` fields of
    ``robstab(sys, blocks)``: a closed-loop LFT system whose first inputs and outputs are the
    Delta channels."""
    st = as_structure(blocks)
    s = as_arrays(sys, "sys")
    m, n = st.m_shape
    if s.noutputs < m or s.ninputs < n:
        raise ConfigError("blocks", st.to_matlab().tolist(),
                          f"need a system with at least {m} outputs and {n} inputs (the "
                          f"Delta channels first); it has {s.noutputs} and {s.ninputs}")
    require_stable(s.A, "system")
    Md = (s.A, s.B[:, :n], s.C[:m], s.D[:m, :n])
    critical = parameter_search(Md, st, rtol, 0.25 * max_time)
    sw = sweep_system(Md, st, omega, rtol=rtol, max_time=max_time, refine=refine,
                      full_curves=full_curves, critical=critical)
    notes = ["margin in units of the block structure: Delta with max block norm < margin "
             "keeps the loop stable"]
    dest, ver = None, {"verified": None}
    if sw.critical is not None:
        delta = np.asarray(sw.critical.perturbation)
        dest = _lft_values(st, delta)
        if verify:
            ver = _lft_verify(Md, delta, sw.critical_frequency)
    else:
        notes.append("no destabilizing perturbation was found (mu lower bound 0)")
    return dict(sweep_fields(sw, Md, st, rtol=rtol, certify=certify, verification=ver,
                             notes=notes, t0=t0),
                destabilizing=dest, destabilizing_percent=None, physical=None)
