"""The D step of D-K iteration: pointwise D scalings on a grid, fitted by rational D(s)."""

from __future__ import annotations

import numpy as np

from ..robust._mu_ellipsoid import barrier_tol, d_scaling_bounds, eligible
from ..robust.mu import solve
from ..systems.blocks import Structure
from ..systems.freqresp import freqresp
from ._dfit import ScalingFit, fit_magnitude
from ._scaled import complexified, scalar_map

__all__ = ["pointwise_bounds", "pointwise_scalings", "fit_scalings"]

_CLIP = 1e4     # pointwise scalings are clipped to [median / _CLIP, median * _CLIP]


def pointwise_bounds(N, st: Structure, omega: np.ndarray, rtol: float) -> list:
    """Converged diagonal-scaling mu bounds (upper only, certified) of ``N(j omega)`` on
    ``omega`` for the complexified structure: all frequencies at once by the ellipsoid
    method when the structure has at most five scaling groups
    (:func:`~smartbeam.robust._mu_ellipsoid.d_scaling_bounds`, to the accuracy of the
    barrier method's), else, and where that did not converge, one by one by the barrier
    method, each frequency warm-started from the last."""
    sc = complexified(st)
    G = freqresp((N.A, N.B, N.C, N.D), omega)
    out = d_scaling_bounds(G, sc, tol=barrier_tol(rtol), lower=False) if eligible(sc) \
        else [None] * omega.size
    prev = None
    for k in range(omega.size):
        if out[k] is None:
            out[k] = solve(G[:, :, k], sc, lower=False, warm_start=prev, rtol=rtol,
                           full=False, max_newton=300, max_time=5.0)
        prev = out[k]
    return out


def pointwise_scalings(N, st: Structure, omega: np.ndarray, rtol: float, bounds=None):
    r"""(complex mu upper bounds, per-scalar D magnitudes (k x n_scalars)) on ``omega``.

    Real blocks are treated as complex; the diagonal D scalings of each frequency's
    (certified) complex-mu upper bound are read per scalar and normalized by the
    performance block's, and the square root taken (the sigma_max form
    :math:`\bar\sigma(D^{1/2} M D^{-1/2})`). ``bounds``: the
    :func:`pointwise_bounds` of the same ``N`` and ``omega``, if already computed.
    """
    bounds = pointwise_bounds(N, st, omega, rtol) if bounds is None else bounds
    smap = scalar_map(st)
    perf = st.row_slices[-1]
    up = np.array([b.upper for b in bounds])
    d = np.ones((omega.size, len(smap)))
    for k, b in enumerate(bounds):
        Dr = np.real(np.diag(b.scalings.D_right))
        dp = float(np.mean(Dr[perf]))
        for j, (ii, _) in enumerate(smap):
            d[k, j] = np.sqrt(max(float(np.mean(Dr[ii])), 1e-300) / max(dp, 1e-300))
    return up, d


def fit_scalings(omega, mu_up, d, *, max_order: int, tol: float) -> list[ScalingFit]:
    """One :func:`fit_magnitude` per scalar, weighted by (mu / max mu)^2."""
    wt = (mu_up / max(float(mu_up.max()), 1e-300)) ** 2
    fits = []
    for j in range(d.shape[1]):
        col = d[:, j]
        med = float(np.median(col))
        col = np.clip(col, med / _CLIP, med * _CLIP)
        fits.append(fit_magnitude(omega, col, wt, max_order=max_order, tol=tol))
    return fits


def end_bounds(N, st: Structure, rtol: float):
    """Certified bounds at 0 and at infinity: [(0.0, MuBounds), (inf, MuBounds)] (a grid of
    positive frequencies misses both; mu often peaks at DC)."""
    ends = [(0.0, freqresp((N.A, N.B, N.C, N.D), [0.0])[:, :, 0]), (np.inf, np.asarray(N.D))]
    return [(w, solve(g, st, rtol=rtol, lower_budget=4, max_time=10.0)) for w, g in ends]


def response_error(N, omega) -> float:
    r"""Largest relative error of :func:`~smartbeam.freqresp` against a dense LU solve of
    :math:`(j\omega I - A) X = B` at ``omega`` (the mu bounds are only as good as the
    response they are computed from; a badly conditioned state matrix can spoil it)."""
    w = np.asarray(omega, float)
    w = w[np.isfinite(w)]
    G = freqresp((N.A, N.B, N.C, N.D), w)
    n = N.A.shape[0]
    err = 0.0
    for k, x in enumerate(w):
        ref = N.C @ np.linalg.solve(1j * x * np.eye(n) - N.A, N.B) + N.D
        scale = max(float(np.abs(ref).max()), 1e-300)
        err = max(err, float(np.abs(G[:, :, k] - ref).max()) / scale)
    return err
