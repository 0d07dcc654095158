r"""Robust performance: mu with a full complex performance block (paper Figure 5, Eqs. 3.23-3.26).

Signals. An output disturbance ``d`` (one per measurement) is added to the measured outputs;
the performance output is the weighted measured signal :math:`e_p = w_p(s)\,(y + d)`. With the
controller in positive feedback on the disturbed measurement, ``u = K (y + d)``, the nominal
map is the weighted output sensitivity

.. math::  e_p = w_p(s)\, S(s)\, d, \qquad S = (I - G K)^{-1}, \quad G = G_{yu},

(the paper's :math:`W_p (I + GK)^{-1}` of Eq. 3.23 written for positive feedback, with
:math:`W_p = w_p I`, Eq. 3.24). Closing ``K`` on the uncertain plant gives
:math:`N(s)` from ``[u_Delta; d]`` to ``[y_Delta; e_p]``. Robust performance
(:math:`\|w_p S_\Delta\|_\infty < 1` for every :math:`\Delta` in the box, together with robust
stability) holds exactly when :math:`\sup_\omega \mu_{\hat\Delta}(N(j\omega)) < 1` for
:math:`\hat\Delta = \mathrm{diag}(\Delta, \Delta_p)`, :math:`\Delta_p` a full complex
``ny x ny`` block (the main loop theorem, Zhou, Doyle & Glover 1996, Thm 11.9).

Reported beside mu: the nominal performance :math:`\bar\sigma(w_p S(j\omega))` and the
unstructured bound :math:`\bar\sigma(N(j\omega))` (Figure 18 style, with the balanced
factorization of :mod:`smartbeam.systems.uncertain`). The paper's weight (Eq. 3.26) has
:math:`|w_p(0)| = 1000` while :math:`S(0) = I` for the rate (voltage) sensors, so every
controller has nominal peak >= 1000 on the whole axis (see docs/uncertainty.md).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._frozen import Frozen
from .._moved import moved, renamed
from .._summary_repr import Summary, SummaryRepr, array_text, notes_rows, num
from .._threads import with_blas_threads
from ..errors import ConfigError
from ..systems._ss import as_arrays
from ..systems.blocks import ComplexFull
from ..systems.closed_loop import DESIGN_MODEL_NOTE, controller_arrays, require_stable
from ..systems.freqresp import freqresp
from ..systems.lft import lft_arrays
from ..systems.norms import hinfnorm
from ..systems.uncertain import UncertainPlant
from ..systems.weight import weight_magnitude, weight_parts  # noqa: F401 (their old home)
from ._polish import polish
from ._stability_point import stability_point
from ._svd import svd
from .guarantee import GRID_ONLY, Guarantee, grid_only, whole_axis
from .mu import solve
from .mu_response import auto_grid, cheap_bound
from .mu_sweep import check_omega, sweep_response, sweep_system

__all__ = ["RobustPerformance", "robust_performance"]


@dataclass(frozen=True, eq=False, repr=False)
class RobustPerformance(SummaryRepr, Frozen):
    """Nominal and robust performance of a controller (every curve on ``omega``, rad/s).

    Attributes
    ----------
    omega : ndarray
    nominal : ndarray
        :math:`\\bar\\sigma(w_p S(j\\omega))`, nominal performance.
    upper, lower : ndarray
        Bounds on the robust-performance mu (tight near the peak; with a state-space weight
        and without ``full_curves``, elsewhere a cheaper certified upper bound and
        lower = 0, not computed). ``mu_upper`` and ``mu_lower`` are deprecated aliases.
    sigma_max : ndarray
        :math:`\\bar\\sigma(N(j\\omega))`, the unstructured bound.
    nominal_peak, nominal_peak_frequency : float
        :math:`\\|w_p S\\|_\\infty` (Hamiltonian iteration for a state-space weight, the grid
        maximum for a callable one) and where it peaks.
    peak_upper, peak_lower, peak_frequency : float
        Peak mu bounds; ``peak_upper < 1`` certifies robust performance.
    sigma_peak : float
    band : tuple or None
        (low, high) in rad/s, if given.
    band_peaks : dict or None
        Maxima over the grid points inside ``band`` of "nominal", "mu_upper", "mu_lower",
        "sigma_max". For a state-space weight the band's upper values are polished (the
        band's "mu_upper" is its peak to rtol/10 of "mu_lower", or a converged bound) and
        "mu_lower" is a verified lower bound at the band's largest upper value.
    robust_performance : bool or None
        True if peak_upper < 1, False if peak_lower >= 1, None if undecided.
    nominal_performance : bool
    notes : tuple of str
    elapsed : float
    guaranteed, certified_level, guarantee
        Whole-axis guarantee (``certify=True``, state-space weight): whether, and at which
        level, the robust-performance mu is certified on every frequency; ``guarantee`` says
        what was certified or why not (by default: at the evaluated frequencies only).
    """

    omega: np.ndarray
    nominal: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    sigma_max: np.ndarray
    nominal_peak: float
    nominal_peak_frequency: float
    peak_upper: float
    peak_lower: float
    peak_frequency: float
    sigma_peak: float
    band: tuple | None
    band_peaks: dict | None
    robust_performance: bool | None
    nominal_performance: bool
    notes: tuple
    elapsed: float
    #: True when mu <= ``certified_level`` is certified on the whole axis (``certify=True``)
    guaranteed: bool = False
    certified_level: float = float("nan")
    guarantee: str = GRID_ONLY

    mu_upper = renamed("upper", "mu_upper")
    mu_lower = renamed("lower", "mu_lower")

    def _summary(self) -> Summary:
        rp = {True: "robust performance holds", False: "robust performance does NOT hold",
              None: "robust performance undecided"}.get(self.robust_performance, "?")
        npf = "holds" if self.nominal_performance else "does NOT hold"
        s = Summary(f"RobustPerformance: {rp}; nominal performance {npf}")
        s.text(f"Robust performance mu peak [{num(self.peak_lower)}, {num(self.peak_upper)}] "
               f"at {num(self.peak_frequency)} rad/s, with the refinement between grid "
               "points (< 1 certifies ||w_p S||_inf < 1 for every parameter set in the box; "
               "the curves below: at the grid points); nominal ||w_p S||_inf = "
               f"{num(self.nominal_peak)} at {num(self.nominal_peak_frequency)} rad/s; "
               f"unstructured sigma_max peak {num(self.sigma_peak)}.")
        if self.band is not None:
            b = self.band_peaks or {}
            s.row(f"band {num(self.band[0])}..{num(self.band[1])} rad/s",
                  ", ".join(f"{k} {num(v)}" for k, v in b.items()))
        s.row("omega", array_text(self.omega, mode="range", unit="rad/s"))
        for name in ("nominal", "upper", "lower", "sigma_max"):
            s.row(name, array_text(getattr(self, name), self.omega))
        notes_rows(s, self.notes)
        s.row("elapsed", f"{self.elapsed:.3g} s")
        return s


def _sensitivity_plant(up: UncertainPlant):
    """Arrays of [u_Delta; d; u] -> [y_Delta; e; y + d] (see module notes)."""
    s = as_arrays(up)
    nd, nw, nz, ny, nu = up.n_delta, up.nw, up.nz, up.ny, up.nu
    cols = np.r_[np.arange(nd), nd + nw + np.arange(nu)]
    rows = np.r_[np.arange(nd), nd + nz + np.arange(ny)]
    B, C = s.B[:, cols], s.C[rows]
    D = s.D[np.ix_(rows, cols)]
    Ed = np.vstack([np.zeros((nd, ny)), np.eye(ny)])          # d enters y
    Bh = np.hstack([B[:, :nd], np.zeros((s.nstates, ny)), B[:, nd:]])
    Ch = np.vstack([C, C[nd:]])
    Dtop = np.hstack([D[:, :nd], Ed, D[:, nd:]])
    Dh = np.vstack([Dtop, Dtop[nd:]])
    return (s.A, Bh, Ch, Dh)


def _weighted(N, nd: int, ny: int, W):
    """Series connection diag(I_nd, w_p I_ny) N for a state-space weight (arrays)."""
    A, B, C, D = N.A, N.B, N.C, N.D
    I = np.eye(ny)
    Aw, Bw, Cw, Dw = (np.kron(I, W.A), np.kron(I, W.B), np.kron(I, W.C), np.kron(I, W.D))
    Ce, De = C[nd:], D[nd:]
    nx, nxw = A.shape[0], Aw.shape[0]
    Ab = np.block([[A, np.zeros((nx, nxw))], [Bw @ Ce, Aw]])
    Bb = np.vstack([B, Bw @ De])
    Cb = np.block([[C[:nd], np.zeros((nd, nxw))], [Dw @ Ce, Cw]])
    Db = np.vstack([D[:nd], Dw @ De])
    return Ab, Bb, Cb, Db


def _response_at(sysw, omega: float) -> np.ndarray:
    """The weighted loop's matrix at ``omega`` (its feedthrough at infinity)."""
    if not np.isfinite(omega):
        return np.asarray(sysw[3], dtype=complex)
    return freqresp(sysw, [omega])[..., 0]


def _polished_band(sysw, blocks, sw, sel, rtol: float, nominal_peak: float) -> np.ndarray:
    """The sweep's upper curve with its values inside the band polished (the band's peak is
    reported: it must not be a loose curve value), down to a lower bound on the band's peak
    (a verified perturbation at the band's largest upper value); and that lower bound.
    ``nominal_peak``: the band's largest nominal performance, a lower bound on its peak."""
    ups = {float(x): float(u) for x, u in zip(sw.omega[sel], sw.upper[sel], strict=True)}
    # the sweep certifies values below a lower bound on the whole peak cheaply (recertified
    # scalings, possibly loose): a few Newton steps along the band make the values that can
    # be the band's peak comparable, so that its largest one is where the peak is
    prev = None
    for x in sorted(ups):
        if ups[x] <= nominal_peak:
            continue                  # mu there is at most the band's peak
        prev = cheap_bound(freqresp(sysw, [x])[..., 0], blocks, prev, rtol)
        ups[x] = min(ups[x], prev.upper)
    top = max(ups, key=ups.get)       # a lower bound there is a floor for the band's peak
    low = solve(freqresp(sysw, [top])[..., 0], blocks, upper=False, lower_budget=2,
                warm_start=sw.critical)
    floor = max(float(sw.lower[sel].max()), low.lower)
    polish(sysw, blocks, ups, rtol, floor=floor, chain=False)
    upper = np.array(sw.upper, dtype=float)
    upper[sel] = [ups[float(x)] for x in sw.omega[sel]]
    return upper, floor


@with_blas_threads
def robust_performance(uncertain_plant: UncertainPlant, controller,
                       weight: Callable | object, omega=None, band_rad_s=None, *,
                       rtol: float = 1e-3, max_time: float = 600.0,
                       refine: bool = True, full_curves: bool = False,
                       certify: bool = False, stability=None) -> RobustPerformance:
    r"""Nominal and robust performance of a controller with a weighted-sensitivity objective.

    Parameters
    ----------
    uncertain_plant : UncertainPlant
        The design model with its uncertainty (:func:`~smartbeam.uncertain_plant`).
    controller : control.StateSpace, (A, B, C, D) or matrix
        Positive feedback ``u = K y``; must stabilize the nominal plant.
    weight : control.TransferFunction / StateSpace (SISO), number, or callable
        :math:`w_p(s)`; a callable is evaluated at ``s = 1j * omega`` (vectorized).
        :func:`smartbeam.beam.paper.paper_weight` is Eq. 3.26.
    omega : array_like, optional
        Frequencies (rad/s). Default: the pole-aware grid of :func:`~smartbeam.mu_response`
        (refined at the peak for a state-space weight). 0 is always added, and so is the
        frequency of a destabilizing perturbation (``stability``).
    band_rad_s : (float, float), optional
        A band (rad/s) on which the peaks are also reported (over the grid points inside it;
        with the automatic grid, 40 log-spaced points inside the band are added).
    rtol, max_time : float
        Passed to the mu sweep.
    full_curves : bool
        Compute tight upper and lower bounds at every frequency (the curves of Figure 18).
        By default :func:`~smartbeam.mu_response` makes the bounds tight near the peak only;
        elsewhere ``upper`` is a cheaper certified bound and ``lower`` is 0.
    refine : bool
        Golden-section refinement of the mu peaks between grid points.
    certify : bool
        Follow the sweep by a whole-axis cover with interval certificates (state-space
        weights; :func:`~smartbeam.robust.guarantee.whole_axis`): ``guaranteed`` says whether
        the robust-performance mu is bounded by ``certified_level`` on every frequency.
    stability : StabilityMargin or False, optional
        Robust performance implies robust stability: a perturbation of the uncertainty
        channels alone that destabilizes the loop is a verified lower bound on the
        robust-performance mu at its frequency, which the sweep then also evaluates (it
        can lie between grid points, where a real-parameter mu has a kink the grid misses).
        By default (None) it is searched in parameter space
        (:func:`~smartbeam.robust._ray.ray_search`, when every uncertain block is real
        repeated); pass :func:`~smartbeam.robstab`'s result for the same loop to use its
        destabilizing values instead, or False to skip it.

    Returns
    -------
    RobustPerformance

    Examples
    --------
    >>> import numpy as np, smartbeam as sb
    >>> from smartbeam.beam.paper import paper_weight
    >>> model = sb.assemble(sb.paper_beam()).reduced(1)
    >>> up = sb.uncertain_plant(model, sb.ParametricUncertainty(stiffness=0.2))
    >>> r = sb.robust_performance(up, 5.0 * np.eye(4), paper_weight(), omega=[20.8])
    >>> round(r.nominal_peak, 3), r.nominal_performance    # S(0) = I and |w_p(0)| = 1000
    (1000.0, False)
    >>> r.omega.tolist(), np.round(r.upper, 2).tolist(), r.robust_performance
    ([0.0, 20.8], [1000.0, 0.28], False)

    References
    ----------
    Stavroulakis et al., ECCOMAS 2004, Eqs. 3.23-3.26 and Figure 5; Zhou, Doyle & Glover
    (1996), 11.3 (main loop theorem); Skogestad & Postlethwaite (2005), 8.10.
    """
    t0 = time.monotonic()
    up = uncertain_plant
    if not isinstance(up, UncertainPlant):
        raise ConfigError("uncertain_plant", type(up).__name__,
                          "must be an UncertainPlant (sb.uncertain_plant)")
    check_omega(omega)                  # before any work: a bad grid is a ConfigError
    kind, W = weight_parts(weight)
    k = controller_arrays(controller, up.ny, up.nu)
    nd, ny = up.n_delta, up.ny
    N0 = lft_arrays(_sensitivity_plant(up), (k.A, k.B, k.C, k.D), nu=up.nu, ny=up.ny)
    require_stable(N0.A, "plant")
    blocks = [*up.blocks, ComplexFull(ny, ny)]
    band = None
    extra = np.zeros(0)
    if band_rad_s is not None:
        lo, hi = (float(x) for x in band_rad_s)
        if not (0 < lo < hi < np.inf):
            raise ConfigError("band_rad_s", band_rad_s, "must be (low, high) with "
                              "0 < low < high (rad/s)")
        band = (lo, hi)
        extra = np.logspace(np.log10(lo), np.log10(hi), 40)
    Md = (N0.A, N0.B[:, :nd], N0.C[:nd], N0.D[:nd, :nd])
    if kind == "ss":
        sysw = _weighted(N0, nd, ny, W)
        grid = (np.asarray(omega, float).ravel() if omega is not None
                else None if band is None else np.union1d(auto_grid(sysw[0]), extra))
        known = stability_point(Md, lambda w: _response_at(sysw, w), up.channels, up.blocks,
                                blocks, stability, rtol, 0.25 * max_time)
        sw = sweep_system(sysw, blocks, grid, rtol=rtol, max_time=max_time, refine=refine,
                          full_curves=full_curves, known=known)
        S = (sysw[0], sysw[1][:, nd:], sysw[2][nd:], sysw[3][nd:, nd:])

        Gs = freqresp(S, sw.omega)
        nominal = svd(np.moveaxis(Gs, -1, 0), compute_uv=False)[:, 0]
        npk, nf = hinfnorm(S, rtol=1e-6)
        g = whole_axis(sysw, blocks, sw.peak_upper, rtol=rtol) if certify else grid_only()
    else:
        g = grid_only() if not certify else Guarantee(
            False, float("nan"), "a callable weight has no state-space form: the interval "
            "certificates need one (give w_p as a transfer function)")
        grid = (np.asarray(omega, float).ravel() if omega is not None
                else np.union1d(auto_grid(N0.A), extra))

        def resp(w):
            G = freqresp(N0, w)
            wp = np.asarray(W(1j * np.asarray(w)), dtype=complex).reshape(-1)
            if wp.size != np.size(w):
                raise ConfigError("weight", "callable", "w_p(s) must return one value per s")
            G[nd:] *= wp[None, None, :]
            return G

        known = stability_point(Md, lambda w: resp([w])[..., 0] if np.isfinite(w) else None,
                                up.channels, up.blocks, blocks, stability, rtol,
                                0.25 * max_time)
        sw = sweep_response(resp, blocks, grid, rtol=rtol, max_time=max_time, known=known)
        Gs = resp(sw.omega)[nd:, nd:]
        nominal = svd(np.moveaxis(Gs, -1, 0), compute_uv=False)[:, 0]
        i = int(np.argmax(nominal))
        npk, nf = float(nominal[i]), float(sw.omega[i])
    band_peaks = None
    upper = sw.upper
    if band is not None:
        sel = (sw.omega >= band[0]) & (sw.omega <= band[1])
        if not sel.any():
            raise ConfigError("band_rad_s", band_rad_s, "no frequency of omega lies in the band")
        band_lower = float(sw.lower[sel].max())
        if kind == "ss":
            upper, band_lower = _polished_band(sysw, blocks, sw, sel, rtol,
                                               float(nominal[sel].max()))
        band_peaks = {"nominal": float(nominal[sel].max()),
                      "mu_upper": float(upper[sel].max()),
                      "mu_lower": band_lower,
                      "sigma_max": float(sw.sigma[sel].max())}
    rp = True if sw.peak_upper < 1 else (False if sw.peak_lower >= 1 else None)
    notes = (DESIGN_MODEL_NOTE.format(n=up.model.n_coords),
             "performance channel: output disturbance d added to the measurements y, "
             "e_p = w_p (y + d), nominally e_p = w_p S d with S = (I - G K)^-1 "
             "(positive feedback u = K y)")
    if known is not None and known[1].lower >= sw.peak_lower * (1 - 1e-9):
        notes += ("the lower peak is a destabilizing perturbation of the uncertainty "
                  f"channels alone, at {known[0]:.6g} rad/s (robust performance implies "
                  "robust stability: the performance block at 0)",)
    return RobustPerformance(
        omega=sw.omega, nominal=nominal, upper=upper, lower=sw.lower,
        sigma_max=sw.sigma, nominal_peak=float(npk), nominal_peak_frequency=float(nf),
        peak_upper=sw.peak_upper, peak_lower=sw.peak_lower, peak_frequency=sw.peak_frequency,
        sigma_peak=sw.sigma_peak, band=band, band_peaks=band_peaks, robust_performance=rp,
        nominal_performance=bool(npk < 1), notes=notes, elapsed=time.monotonic() - t0,
        guaranteed=g.guaranteed, certified_level=g.level, guarantee=g.text)



_weight = weight_parts   # the old private name (tests, benchmarks)

# deprecated old home of paper_weight (paper data: smartbeam.beam.paper)
__getattr__ = moved(__name__, {"paper_weight": "smartbeam.beam.paper"})
