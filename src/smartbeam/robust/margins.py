r"""Robust stability margin against the parametric uncertainty (paper Eqs. 3.18-3.22).

With the controller closed (positive feedback ``u = K y``), the uncertain plant becomes
:math:`N = F_L(G, K)` with inputs ``[u_Delta; w]`` and outputs ``[y_Delta; z]``; its
``u_Delta -> y_Delta`` block :math:`M_\Delta(s)` is the matrix of the paper's Figure 4 ("P"
there). The loop is stable for every :math:`\Delta = \mathrm{diag}(\delta_M I, \delta_\Lambda I,
\delta_K I)` with :math:`\max|\delta| < k` exactly when
:math:`\sup_\omega \mu_\Delta(M_\Delta(j\omega)) \le 1/k`, so the stability margin (in units
of the uncertainty box: margin 2 tolerates twice the stated percentages) is
:math:`k_{\max} = 1/\sup_\omega\mu`. The mu upper bound gives a certified lower bound on the
margin; the mu lower bound's perturbation, which has :math:`\max|\delta| = 1/\mu_{lower}` and
makes :math:`I - M_\Delta(j\omega_c)\Delta` singular, is an actual destabilizing parameter set
and bounds the margin from above. Both are checked: the perturbed model is rebuilt from the
scaled M, Lambda, K (:meth:`UncertainPlant.at`) and its closed loop must have a pole at
:math:`\pm j\omega_c`.

The upper-bound certificate holds at the frequencies evaluated (the pole-aware grid of
:func:`~smartbeam.mu_response`, refined at the peak, plus 0 and infinity), as in MATLAB's
``robstab``; a purely real mu can jump between grid points.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._frozen import Frozen
from .._moved import renamed
from .._summary_repr import Summary, SummaryRepr, array_text, notes_rows, num, percent
from .._threads import with_blas_threads
from ..errors import ConfigError
from ..systems.closed_loop import DESIGN_MODEL_NOTE, controller_arrays, require_stable
from ..systems.lft import lft_arrays
from ..systems.uncertain import UncertainPlant
from .guarantee import GRID_ONLY
from .margins_lft import POLE_TOL, lft_margin_fields, parameter_search, sweep_fields
from .mu_sweep import Sweep, check_omega, sweep_system

__all__ = ["StabilityMargin", "robstab"]

#: a matrix factor 1 + p delta at or below this counts as not physical
PHYSICAL_TOL = 1e-9


@dataclass(frozen=True, eq=False, repr=False)
class StabilityMargin(SummaryRepr, Frozen):
    """Robust stability margin of a controller against parametric uncertainty.

    Attributes
    ----------
    margin : (float, float)
        (lower, upper) bounds on the margin :math:`k_{\\max}` in units of the uncertainty box;
        lower = 1/peak mu upper bound (certified), upper = 1/peak mu lower bound (attained by
        ``destabilizing``). ``inf`` when mu is 0.
    critical_frequency : float
        rad/s where the destabilizing perturbation puts a closed-loop pole (``inf``: the mass
        factor reaches zero, poles escape to infinity).
    destabilizing : dict or None
        ``{"mass": d_M, "damping": d_L, "stiffness": d_K}`` in box units (0 for a certain
        parameter), None when no destabilizing perturbation was found. For physical
        uncertainty (:class:`~smartbeam.PhysicalUncertainty`): ``{path: value}`` in the
        parameter's SI unit (``units``).
    destabilizing_percent : dict or None
        The same as percent changes of each matrix, :math:`100\\,p\\,\\delta` (physical:
        of each parameter's nominal value; nan for a nominal of 0).
    destabilizing_delta : dict or None
        The same in box units, :math:`\\delta` per parameter.
    units : dict or None
        ``{path: unit}`` for physical uncertainty, else None.
    physical : bool or None
        Whether :math:`1 + p\\delta > 10^{-9}` for all three (else the destabilizing set is not a
        physical beam, e.g. negative stiffness); for physical uncertainty, whether every
        parameter stays physical (moduli, densities, gain > 0, d31 keeps its sign, mass >= 0).
    robustly_stable : bool or None
        True if margin lower > 1 (stable on the whole box), False if margin upper <= 1 (a
        destabilizing set lies in the box), None if the bounds straddle 1.
    omega, upper, lower, sigma_max : ndarray
        The curves of the paper's Figure 18 (rad/s; sigma_max = the unstructured bound
        :math:`\\bar\\sigma(M_\\Delta)` with the balanced factorization). Without
        ``full_curves`` the bounds are tight near the peak only: elsewhere upper is a
        cheaper certified bound and lower is 0 (not computed). ``mu_upper`` and ``mu_lower``
        are deprecated aliases.
    peak_upper, peak_lower, peak_frequency, sigma_peak : float
    verification : dict
        ``pole_distance`` = min over closed-loop poles of the rebuilt model of
        :math:`|\\lambda \\mp j\\omega_c| / \\max(1, \\omega_c)`, ``max_real_part`` of those
        poles, ``tolerance``, ``verified`` (pole_distance <= tolerance).
    notes : tuple of str
    elapsed : float
        Wall time in seconds.
    guaranteed, certified_level, guarantee
        Whole-axis guarantee (``certify=True``): mu <= ``certified_level`` on every
        frequency, certified by interval certificates, and ``margin[0]`` is then at most
        ``1 / certified_level`` (it may come out below the grid value). By default
        ``guaranteed`` is False and ``guarantee`` says the margin is certified at the
        evaluated frequencies only.
    """

    margin: tuple
    critical_frequency: float
    destabilizing: dict | None
    destabilizing_percent: dict | None
    physical: bool | None
    robustly_stable: bool | None
    omega: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    sigma_max: np.ndarray
    peak_upper: float
    peak_lower: float
    peak_frequency: float
    sigma_peak: float
    verification: dict
    notes: tuple
    elapsed: float
    #: True when mu <= ``certified_level`` is certified on the whole axis (``certify=True``);
    #: ``margin[0]`` then holds on the whole axis too
    guaranteed: bool = False
    certified_level: float = float("nan")
    guarantee: str = GRID_ONLY
    destabilizing_delta: dict | None = None
    units: dict | None = None

    mu_upper = renamed("upper", "mu_upper")
    mu_lower = renamed("lower", "mu_lower")

    def _summary(self) -> Summary:
        lo, hi = (float(x) for x in self.margin)
        verdict = {True: "robustly stable for the modeled uncertainty",
                   False: "NOT robustly stable for the modeled uncertainty",
                   None: "robust stability undecided (the margin bounds straddle 1)"}
        s = Summary(f"StabilityMargin: {verdict.get(self.robustly_stable, '?')}")
        text = f"Robust stability margin [{num(lo)}, {num(hi)}] (x the uncertainty box): "
        if not np.isfinite(lo):
            text += "the loop is stable for any size of the modeled uncertainty (mu = 0)"
        else:
            text += f"the loop tolerates up to {percent(lo)} of the modeled uncertainty"
        if self.destabilizing:
            if self.units and self.destabilizing_percent:
                pct = ", ".join(f"{k} = {self.destabilizing[k]:.4g} {self.units[k]}"
                                + ("" if not np.isfinite(v) else f" ({v:+.4g} %)")
                                for k, v in self.destabilizing_percent.items())
            elif self.destabilizing_percent:
                pct = ", ".join(f"{k} {v:+.4g} %"
                                for k, v in self.destabilizing_percent.items())
            else:
                pct = ", ".join(f"{k} = {v:.4g}" for k, v in self.destabilizing.items())
            phys = "" if self.physical else ", not a physical beam"
            w = self.critical_frequency
            where = (f"puts a closed-loop pole at {num(w)} rad/s" if np.isfinite(w)
                     else "sends closed-loop poles to infinity (the mass factor reaches 0)")
            ok = self.verification.get("verified") if self.verification else None
            check = {True: "verified", False: "NOT verified", None: "not verified"}[ok]
            text += (f"; a destabilizing combination of {percent(hi)} ({pct}{phys}) "
                     f"{where} ({check})")
        elif np.isfinite(lo):
            text += "; no destabilizing perturbation was found (mu lower bound 0)"
        s.text(text + ".")
        s.row("mu peak", f"upper {num(self.peak_upper)}, lower {num(self.peak_lower)} at "
                         f"{num(self.peak_frequency)} rad/s, with the refinement between grid "
                         "points (the curves below: at the grid points); the unstructured "
                         f"bound ||M||_inf is {num(self.sigma_peak)}{self._sigma_at()}")
        s.row("omega", array_text(self.omega, mode="range", unit="rad/s"))
        for name in ("upper", "lower", "sigma_max"):
            s.row(name, array_text(getattr(self, name), self.omega))
        v = self.verification or {}
        if "pole_distance" in v:
            ok = {True: "verified", False: "NOT verified"}.get(v.get("verified"), "unknown")
            s.row("verification", f"pole at relative distance {num(v['pole_distance'], 3)} "
                                  f"of j w_c: {ok} (tol {num(v.get('tolerance'), 3)})")
        s.row("guaranteed", f"{self.guaranteed}: {self.guarantee}")
        notes_rows(s, self.notes)
        s.row("elapsed", f"{self.elapsed:.3g} s")
        return s

    def _sigma_at(self) -> str:
        """`` at 6617 rad/s``: where the sigma_max curve reaches ``sigma_peak``; where and how
        high it peaks when it stays below it; "" without a curve."""
        sig = np.asarray(self.sigma_max, float)
        if sig.size == 0 or sig.shape != np.shape(self.omega) or not np.isfinite(sig).any():
            return ""
        k = int(np.nanargmax(sig))
        at = f" at {num(float(np.asarray(self.omega)[k]))} rad/s"
        if not np.isclose(sig[k], self.sigma_peak, rtol=1e-12, atol=0):
            return f" (the grid's sigma_max peaks at {num(float(sig[k]))}{at})"
        return at


def _block_values(up: UncertainPlant, delta: np.ndarray) -> dict[str, float]:
    """delta of each parameter from the block-diagonal perturbation (0 for certain ones)."""
    out = dict.fromkeys(up.parameter_names, 0.0)
    start = 0
    for name, b in zip(up.channels, up.blocks, strict=True):
        v = delta[start, start]
        if abs(v.imag) > 1e-9 * max(1.0, abs(v)):
            raise AssertionError("internal: a real block carries a complex value")
        out[name] = float(v.real)
        start += b.n
    return out


def _verify(up: UncertainPlant, K, d: dict, w_c: float) -> dict:
    """Rebuild the physical model at d and locate its closed-loop poles near +-j w_c."""
    if not np.isfinite(w_c):
        return {**up.critical_at_infinity(d), "tolerance": POLE_TOL}
    try:
        rebuilt = up.rebuild(d)
    except ConfigError as e:     # a physical parameter outside what a beam can have
        return {"pole_distance": np.nan, "max_real_part": np.nan, "tolerance": POLE_TOL,
                "verified": None, "detail": f"not re-assembled: {e}"}
    T = lft_arrays(rebuilt, K)
    poles = np.linalg.eigvals(T.A)
    dist = np.abs(poles - 1j * w_c) / max(1.0, w_c)
    k = int(np.argmin(dist))
    return {"pole_distance": float(dist[k]), "max_real_part": float(poles.real.max()),
            "closest_pole": complex(poles[k]), "tolerance": POLE_TOL,
            "verified": bool(dist[k] <= POLE_TOL)}


def _unresolved_poles(A: np.ndarray, omega) -> list[float]:
    """Frequencies of lightly damped closed-loop poles (zeta < 0.3) that a user grid misses:
    no grid point within 3 |Re p| (or 3 % when that is wider) of Im p."""
    if omega is None:
        return []
    w = np.asarray(omega, dtype=float).ravel()
    out = []
    for p in np.linalg.eigvals(A):
        if p.imag > 0 and -p.real < 0.3 * abs(p):
            half = max(3 * abs(p.real), 0.03 * p.imag)
            if not np.any(np.abs(w - p.imag) <= half):
                out.append(float(p.imag))
    return out


@with_blas_threads
def robstab(uncertain_plant: UncertainPlant, controller, omega=None, *, rtol: float = 1e-3,
            max_time: float = 600.0, refine: bool = True, full_curves: bool = False,
            verify: bool = True, certify: bool = False) -> StabilityMargin:
    r"""Robust stability margin of a controller for a beam with uncertain M, Lambda, K.

    Parameters
    ----------
    uncertain_plant : UncertainPlant, or any closed-loop LFT system
        From :func:`~smartbeam.uncertain_plant` (the design model). Or, MATLAB-style
        ``robstab(sys, blocks)``: a stable system (``control.StateSpace`` or (A, B, C, D))
        whose first inputs and outputs are the Delta channels of ``blocks`` (the
        controller already closed); its other channels are ignored.
    controller : control.StateSpace, (A, B, C, D) or matrix; or a block structure
        Positive feedback ``u = K y`` (``nu x ny``); must stabilize the nominal plant. With
        a system as first argument: the block structure (any form
        :func:`~smartbeam.mussv` takes); ``destabilizing`` then gives each block's value
        (``"block i"``: the real or complex scalar, or sigma_max of a full block) and the
        verification closes ``u = Delta y`` around the system.
    omega : array_like, optional
        Frequencies (rad/s). Default: the pole-aware grid of :func:`~smartbeam.mu_response`
        with peak refinement. 0 and infinity are always added. A given grid is used as is:
        the certificate holds at its points only (``notes`` warns when it misses a lightly
        damped closed-loop pole, and :func:`~smartbeam.sample_robustness` can expose a grid
        that missed the peak).
    rtol : float
        Relative gap at which the mu upper-bound optimization stops.
    max_time : float
        Wall-time bound (s) of the mu sweep.
    full_curves : bool
        Compute tight upper and lower bounds at every frequency (the curves of Figure 18).
        By default :func:`~smartbeam.mu_response` makes the bounds tight near the peak only;
        elsewhere ``upper`` is a cheaper certified bound and ``lower`` is 0.
    refine : bool
        Golden-section refinement between grid points of the upper-bound peak (for a given
        ``omega``) and of the lower-bound peak (the destabilizing perturbation).
    verify : bool
        Rebuild the model at the destabilizing values and check the closed-loop pole.
    certify : bool
        Follow the sweep by a whole-axis cover with interval certificates
        (:func:`~smartbeam.robust.guarantee.whole_axis`, about 0.1 s per interval):
        ``guaranteed`` then says whether mu is bounded by ``certified_level`` on every
        frequency, and ``margin[0]`` becomes ``min(grid margin, 1 / certified_level)``.

    Returns
    -------
    StabilityMargin

    Raises
    ------
    AssumptionError
        If the controller does not stabilize the nominal plant.

    Examples
    --------
    Direct velocity feedback (u = 0.1 y, collocated rate sensors) on a 2-mode model of the
    paper's beam with +-50 % stiffness: the loop only loses stability when the stiffness
    vanishes, at 1/0.5 = 2 times the box, at zero frequency:

    >>> import numpy as np, smartbeam as sb
    >>> model = sb.assemble(sb.paper_beam()).reduced(2)
    >>> up = sb.uncertain_plant(model, sb.ParametricUncertainty(stiffness=0.5))
    >>> m = sb.robstab(up, 0.1 * np.eye(4), omega=[5.0, 20.0, 100.0])
    >>> [round(x, 6) for x in m.margin], m.critical_frequency, m.verification["verified"]
    ([2.0, 2.0], 0.0, True)
    >>> round(m.destabilizing_percent["stiffness"], 6), m.physical   # K(1 - 1.0) = 0
    (-100.0, False)

    References
    ----------
    Doyle, IEE Proc. D 129 (1982); Zhou, Doyle & Glover (1996), 11.3; Young, Newlin & Doyle,
    Int. J. Robust Nonlinear Control 5 (1995); MATLAB ``robstab``.
    """
    t0 = time.monotonic()
    up = uncertain_plant
    omega = check_omega(omega)          # before any work: a bad grid is a ConfigError
    if not isinstance(up, UncertainPlant):
        if _is_system(up) and controller is not None:
            return StabilityMargin(**lft_margin_fields(
                up, controller, omega, rtol=rtol, max_time=max_time, refine=refine,
                full_curves=full_curves, verify=verify, certify=certify, t0=t0))
        raise ConfigError("uncertain_plant", type(up).__name__,
                          "must be an UncertainPlant (sb.uncertain_plant), or a closed-loop "
                          "system with a block structure: robstab(sys, blocks)")
    k = controller_arrays(controller, up.ny, up.nu)
    K = (k.A, k.B, k.C, k.D)
    N = lft_arrays(up, K)
    require_stable(N.A, "plant")
    nd = up.n_delta
    notes = [DESIGN_MODEL_NOTE.format(n=up.model.n_coords)]
    if nd == 0:
        inf = float("inf")
        z = np.zeros(0)
        return StabilityMargin((inf, inf), np.nan, None, None, None, True, z, z, z, z, 0.0,
                               0.0, np.nan, 0.0, {"verified": True}, tuple(notes),
                               time.monotonic() - t0)
    Md = (N.A, N.B[:, :nd], N.C[:nd], N.D[:nd, :nd])
    missed = _unresolved_poles(N.A, omega)
    if missed:
        notes.append("WARNING: the given omega does not resolve the lightly damped closed-loop "
                     f"poles at {', '.join(f'{x:.4g}' for x in missed)} rad/s; mu may peak "
                     "between grid points and margin[0] is then not certified (use the "
                     "default grid)")
    critical = parameter_search(Md, up.blocks, rtol, 0.25 * max_time)
    if critical is not None:
        notes.append("destabilizing parameters found by a search of the parameter box's "
                     "directions (closed-loop eigenvalues), verified as a mu lower bound at "
                     f"{critical[0]:.6g} rad/s")
    sw: Sweep = sweep_system(Md, up.blocks, omega, rtol=rtol, max_time=max_time,
                             refine=refine, full_curves=full_curves, critical=critical)
    if sw.real_jump:
        notes.append("purely real mu: no upper bound on the frequency grid reaches the "
                     "destabilizing set found in parameter space (real mu is non-zero at "
                     "isolated frequencies only), so margin[0] is set to margin[1]: exact "
                     "when the parameter-space search found the set (one parameter: its two "
                     "directions), not certified otherwise")
    dest = pct = phys = dest_delta = None
    ver = {"verified": None}
    if sw.critical is not None:
        dest_delta = _block_values(up, np.asarray(sw.critical.perturbation))
        dest = up.delta_units(dest_delta)
        pct = up.delta_percent(dest_delta)
        phys = bool(up.delta_physical(dest_delta))
        if verify:
            ver = _verify(up, K, dest_delta, sw.critical_frequency)
            if ver["verified"] is None:
                notes.append("the destabilizing values were not checked by re-assembly: "
                             + ver.get("detail", "not physical"))
            elif not ver["verified"]:
                notes.append("WARNING: the rebuilt model at the destabilizing values has no "
                             "closed-loop pole within the tolerance of the critical frequency "
                             f"(distance {ver['pole_distance']:.3g}); treat margin[1] with care")
        if sw.critical.lower < sw.peak_lower:
            notes.append("the destabilizing set was recomputed at the critical frequency and "
                         f"has max|delta| = {1 / sw.critical.lower:.6g}, slightly above the "
                         "margin's upper bound found in the sweep")
    else:
        notes.append("no destabilizing perturbation was found (mu lower bound 0)")
    return StabilityMargin(
        **sweep_fields(sw, Md, up.blocks, rtol=rtol, certify=certify, verification=ver,
                       notes=notes, t0=t0),
        destabilizing=dest, destabilizing_percent=pct, physical=phys,
        destabilizing_delta=dest_delta, units=dict(getattr(up, "units", None) or {}) or None)


def _is_system(x) -> bool:
    return (isinstance(x, tuple) and len(x) == 4) or all(hasattr(x, k) for k in "ABCD")

