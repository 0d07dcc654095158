r"""mu bounds of a stable system's frequency response, on a grid that cannot miss sharp peaks.

The automatic grid is a log grid over the band of the system's poles plus, for every lightly
damped pole :math:`p = -\zeta\omega_n + j\omega_d`, points clustered within a few
:math:`\zeta\omega_n` of :math:`\omega_d`; after the sweep the upper bound is refined near its
peak by golden-section search. The scalings and perturbation of each frequency warm-start the
next one.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from .._frozen import Frozen
from .._moved import renamed
from .._summary_repr import Summary, SummaryRepr, array_text, num, structure_text
from .._threads import with_blas_threads
from ..errors import AssumptionError, ConfigError, ConvergenceError
from ..systems._ss import as_arrays
from ..systems.blocks import ComplexFull, as_structure
from ..systems.freqresp import freqresp
from ._mu_ellipsoid import barrier_tol, d_scaling_bounds, eligible
from ._mu_recertify import recertify_many
from ._search import golden_max
from ._svd import svd
from .guarantee import GRID_ONLY, grid_only, whole_axis
from .mu import MuBounds, recertify, solve

__all__ = ["MuResponse", "mu_response", "auto_grid"]


@dataclass(frozen=True, eq=False, repr=False)
class MuResponse(SummaryRepr, Frozen):
    """mu bounds over frequency (rad/s); each point is a verified :class:`MuBounds`.

    ``peak_lower_frequency`` is a deprecated alias of ``critical_frequency``.
    """

    omega: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    peak_upper: float
    peak_lower: float
    peak_frequency: float       # where the upper bound peaks (rad/s)
    critical_frequency: float   # where the lower bound peaks (rad/s)
    peak_bounds: MuBounds       # the bounds (with certificate and perturbation) at the peak
    elapsed: float              # wall time in seconds
    #: True when mu <= ``certified_level`` is certified on the whole axis (``certify=True``)
    guaranteed: bool = False
    certified_level: float = float("nan")
    guarantee: str = GRID_ONLY  # what was certified, or why not

    peak_lower_frequency = renamed("critical_frequency", "peak_lower_frequency")

    def _summary(self) -> Summary:
        s = Summary(f"MuResponse: peak mu in [{num(self.peak_lower)}, {num(self.peak_upper)}] "
                    f"at {num(self.peak_frequency)} rad/s")
        s.row("omega", array_text(self.omega, mode="range", unit="rad/s"))
        s.row("upper", array_text(self.upper, self.omega))
        s.row("lower", array_text(self.lower, self.omega))
        s.row("critical_frequency", f"{num(self.critical_frequency)} rad/s")
        b = self.peak_bounds
        if b is not None:
            s.row("peak_bounds", f"MuBounds [{num(b.lower)}, {num(b.upper)}], "
                                 f"{structure_text(b.structure)}; {b.method}")
        s.row("guaranteed", f"{self.guaranteed}: {self.guarantee}")
        s.row("elapsed", f"{self.elapsed:.3g} s")
        return s


#: poles with damping ratio below this get their own cluster of grid points (a better damped
#: pole's peak is wider than a few spacings of the log grid)
_LIGHT = 0.3


def auto_grid(A: np.ndarray, n_log: int = 200, per_pole: int = 15) -> np.ndarray:
    """Log grid over the pole band plus points clustered at each lightly damped pole."""
    poles = np.linalg.eigvals(A) if A.size else np.array([])
    wn = np.abs(poles)
    wn = wn[wn > 0]
    lo = 0.1 * wn.min() if wn.size else 1e-2
    hi = 10.0 * wn.max() if wn.size else 1e2
    pts = [np.logspace(np.log10(lo), np.log10(hi), n_log)]
    u = np.linspace(-1.0, 1.0, per_pole)
    offsets = np.sign(u) * np.abs(u) ** 2 * 5.0      # denser at the centre, +-5 sigma
    for p in poles:
        if p.imag > 0 and -p.real < _LIGHT * abs(p):
            sig = max(abs(p.real), 1e-12 * abs(p))
            pts.append(p.imag + sig * offsets)
    w = np.unique(np.concatenate(pts))
    return w[w > 0]


def _freqresp(arrays, omega):
    return freqresp((arrays.A, arrays.B, arrays.C, arrays.D), omega)


def _propagate(G, s, res, j, done):
    """Re-certify the neighbours of frequency j with its scalings while that lowers them."""
    for step in (-1, 1):
        k = j + step
        while 0 <= k < len(res) and k not in done:
            b = recertify(G[:, :, k], s, res[j])
            if b is None or b.upper >= res[k].upper * (1 - 1e-6):
                break
            res[k] = _keep_lower(b, res[k])
            k += step


def _keep_lower(new: MuBounds, old: MuBounds) -> MuBounds:
    if old.perturbation is None or new.perturbation is not None:
        return new
    return MuBounds(new.upper, old.lower, old.perturbation, new.scalings, new.structure,
                    new.sigma_max, new.residual, new.method, (new._state[0], old._state[1]))


def _with_perturbation(r: MuBounds, found: MuBounds | None) -> MuBounds:
    """``r`` as a warm start that also carries the perturbation of ``found`` (the lower-bound
    search then starts from it instead of a cold multi-start)."""
    if found is None or r.perturbation is not None:
        return r
    return replace(r, _state=(r._state[0], found._state[1]))


def _converged_all(G, s, rtol: float, lower: bool = True) -> list:
    """Converged, certified upper bounds (with the singular vectors' perturbations) of every
    ``G[:, :, k]`` for complex structures of 2-5 blocks, none repeated
    (:func:`~smartbeam.robust._mu_ellipsoid.eligible`), to the barrier method's accuracy;
    else (and where the ellipsoid method did not converge) None."""
    if not eligible(s, repeated=False):
        return [None] * G.shape[2]
    return d_scaling_bounds(G, s, tol=barrier_tol(rtol), lower=lower)


def full_block_floor(G, s) -> float:
    """A lower bound on the peak of mu over the matrices ``G[:, :, k]``: the largest
    sigma_max of a full complex block's own part M_ii (the perturbation of that block
    alone, of norm 1/sigma_max, makes I - M Delta singular); 0 without full blocks."""
    best = 0.0
    for b, rs, cs in zip(s.blocks, s.row_slices, s.col_slices, strict=True):
        if isinstance(b, ComplexFull) and G.shape[2]:
            best = max(best, float(svd(np.moveaxis(G[cs, rs, :], -1, 0),
                                       compute_uv=False)[:, 0].max()))
    return best


def _cheap_pass(G, s, res, skip: float, rtol: float, cheap_newton: int, deadline: float):
    """Pass 1 of :func:`sweep_matrices`, in place on ``res``: each unsettled frequency keeps
    the previous solved frequency's scalings if they certify at most ``skip`` (a lower bound
    on the peak: it cannot set it) and at most :data:`_MAX_STALE` frequencies in a row do
    so, else gets ``cheap_newton`` warm-started Newton steps; the next solved frequency's
    scalings are then tried on those it skipped as well. The scalings are tried on several
    frequencies at once (stacked; a run ends at the first that needs a solve)."""
    K, prev, k, last, stale = G.shape[2], None, 0, 0, []
    smax = svd(np.moveaxis(G, -1, 0), compute_uv=False)[:, 0] if skip > 0 else None
    while k < K:
        if time.monotonic() > deadline:
            raise ConvergenceError(f"mu sweep: time budget spent after {k} of {K} "
                                   "frequencies; raise max_time or pass fewer frequencies",
                                   iterations=k)
        if res[k] is None and skip > 0 and prev is not None and k < last + _MAX_STALE:
            idx = []
            for j in range(k, min(K, last + _MAX_STALE)):
                if res[j] is not None:
                    break
                idx.append(j)
            ups, make = recertify_many(G[:, :, idx], s, prev, smax[idx])
            below = ups <= skip
            passed = len(idx) if below.all() else int(np.argmin(below))   # first False
            for i in range(passed):
                res[idx[i]] = make(i)   # below a lower bound on the peak: cannot set it
            stale += idx[:passed]
            k += passed
            if passed == len(idx):
                continue
        if res[k] is None:
            res[k] = cheap_bound(G[:, :, k], s, prev, rtol, cheap_newton)
        prev, last = res[k], k + 1
        if stale:                   # the new scalings, from the other side, may do better
            _lower_with(G, s, res, stale, prev, smax)
            stale = []
        k += 1


def cheap_bound(M, s, warm, rtol: float, newton: int = 2) -> MuBounds:
    """Pass 1's certified upper bound of one matrix: ``newton`` Newton steps of the diagonal
    D-G optimization from ``warm`` (the previous frequency's result, or None)."""
    return solve(M, s, lower=False, warm_start=warm, rtol=rtol, full=False,
                 max_newton=newton, max_time=1.0)


def _lower_with(G, s, res, idx: list, bounds, smax) -> None:
    """Replace ``res[i]`` for i in ``idx`` by what the scalings of ``bounds`` certify
    there, where that is smaller."""
    ups, make = recertify_many(G[:, :, idx], s, bounds, smax[idx])
    for i, j in enumerate(idx):
        if ups[i] < res[j].upper:
            res[j] = make(i)


#: at most this many frequencies in a row keep the previous solved frequency's scalings in
#: pass 1: stale scalings certify loose values (measured on the study's H2 robust-performance
#: curve with no limit: 1.74x the values of a solve at every frequency at the median, 10x at
#: most; with 3: 1.02x and 2.7x; with the next solved frequency's scalings tried too: 1.006x
#: and 1.79x)
_MAX_STALE = 3


def sweep_matrices(G, s, *, rtol: float = 1e-3, lower: bool = True,
                   deadline: float = np.inf, cheap_newton: int = 2,
                   full_solves: int = 8, floor: float = 0.0) -> list:
    """Certified bounds at every ``G[:, :, k]``, tight where the peak can be.

    Pass 1: a cheap upper bound at each frequency (a few Newton steps of the diagonal D-G
    optimization, warm-started from the previous solved frequency), or, where the previous
    solved frequency's scalings already certify a value at or below a lower bound on the
    peak (``floor``, or :func:`full_block_floor`), that recertified value (it cannot set
    the peak). Then best-first refinement: the
    frequency with the largest upper bound is solved to the next level (1: diagonal D-G
    converged with a lower bound; 2: full Hermitian scalings), its scalings re-certify its
    neighbours, until the largest upper bound sits at a fully refined frequency or is within
    ``rtol`` of its lower bound, or ``full_solves`` full-scaling solves have run (then the
    peak upper bound is the best certified one found, possibly not tight). Counts, not
    clocks, bound the refinement, so that results do not depend on the machine's load;
    ``deadline`` is only a safety net.
    Elsewhere the upper bound may stay the cheap one (it is
    certified, just not tight), and the lower bound is 0 where it was not computed.
    ``floor``: a known lower bound on the peak (e.g. from a destabilizing perturbation found
    elsewhere); no frequency is refined below it, and refinement ends once the largest upper
    bound is within ``rtol`` of it.
    """
    K = G.shape[2]
    settled = _converged_all(G, s, rtol, lower)
    res = list(settled)
    _cheap_pass(G, s, res, max(floor, full_block_floor(G, s)), rtol, cheap_newton,
                deadline)
    level = np.zeros(K, dtype=int)
    if not lower:       # converged by the ellipsoid method: nothing left to refine there
        level[[k for k, b in enumerate(settled) if b is not None]] = 2
    found = None      # the best lower bound so far: its perturbation warm-starts the next
    done: set = set()
    n_full = 0
    for _ in range(4 * K):
        if time.monotonic() > deadline:
            break
        up = np.array([r.upper for r in res])
        j = int(np.argmax(up))
        r = res[j]
        if level[j] >= 2 or (r.perturbation is not None and r.upper <= r.lower * (1 + rtol)):
            break
        if r.upper <= floor * (1 + rtol):
            break
        if level[j] >= 1:
            if n_full >= full_solves:
                break
            n_full += 1
        others = np.delete(up, j)
        target = max(float(others.max()) if others.size else 0.0, floor)
        left = deadline - time.monotonic()
        nb = solve(G[:, :, j], s, lower=lower and level[j] == 0,
                   warm_start=_with_perturbation(r, found), rtol=rtol,
                   full=level[j] >= 1, target=target, lower_budget=None if level[j] else 2,
                   max_newton=150 if level[j] else 300,
                   max_time=min(60.0, max(left, 0.5)))
        # a full solve stopped by the target (below the runner-up) is resumed if needed later
        level[j] += 1 if level[j] == 0 or nb.upper > target * (1 + 1e-9) else 0
        res[j] = _keep_lower(nb, r) if nb.upper <= r.upper else _keep_lower(r, nb)
        if nb.perturbation is not None and (found is None or nb.lower > found.lower):
            found = nb
        done.add(j)
        _propagate(G, s, res, j, done)
    return res


@with_blas_threads
def mu_response(sys, blocks, omega=None, *, lower: bool = True, refine: bool = True,
                max_time: float = 600.0, rtol: float = 1e-3, floor: float = 0.0,
                certify: bool = False) -> MuResponse:
    r"""Upper and lower bounds on :math:`\mu(G(j\omega))` over frequency.

    Parameters
    ----------
    sys : control.StateSpace, GeneralizedPlant or (A, B, C, D)
        Stable, continuous-time; its frequency response must match ``blocks``
        (``ny = sum(cols)``, ``nu = sum(rows)``).
    blocks : block structure
        As for :func:`~smartbeam.mussv`.
    omega : array_like, optional
        Frequencies in rad/s. Default: :func:`auto_grid` (poles-aware), then refinement.
    lower : bool
        Also compute lower bounds (with perturbations).
    refine : bool
        Golden-section refinement of the upper-bound peak between its grid neighbours.
    max_time : float
        Wall-time bound in seconds for the whole sweep.
    rtol : float
        Passed to :func:`~smartbeam.mussv`.
    floor : float
        A known lower bound on the peak of mu: upper bounds are not refined below it.
    certify : bool
        Follow the sweep by a whole-axis cover with interval certificates
        (:func:`~smartbeam.robust.guarantee.whole_axis`): ``guaranteed`` and
        ``certified_level`` then say whether, and at which level, mu is bounded on the
        whole frequency axis (a grid can miss a narrow real-mu peak). Costs about 0.1 s per
        interval.

    Returns
    -------
    MuResponse
        ``guaranteed`` is False (``guarantee`` says why) unless ``certify`` succeeded.

    Examples
    --------
    >>> import numpy as np, smartbeam as sb
    >>> A = np.array([[0.0, 1.0], [-1.0, -0.02]])       # zeta = 0.01 at 1 rad/s
    >>> r = sb.mu_response((A, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]), [sb.ComplexFull(1, 1)])
    >>> round(r.peak_upper, 2), round(r.peak_frequency, 3)
    (50.0, 1.0)

    References
    ----------
    Packard & Doyle, Automatica 29(1) (1993); Young, Newlin & Doyle (1995).
    """
    t0 = time.monotonic()
    s = as_structure(blocks)
    arrays = as_arrays(sys)
    if arrays.A.size and np.max(np.linalg.eigvals(arrays.A).real) >= 0:
        raise AssumptionError("mu_response needs a stable system: mu over frequency bounds "
                              "robustness only around a nominally stable loop")
    if (arrays.noutputs, arrays.ninputs) != s.m_shape:
        raise ConfigError("blocks", s.to_matlab().tolist(),
                          f"the system is {arrays.noutputs} x {arrays.ninputs} but the "
                          f"structure needs {s.m_shape}")
    w = auto_grid(arrays.A) if omega is None else np.sort(np.asarray(omega, float).ravel())
    if w.size == 0 or np.any(w < 0):
        raise ConfigError("omega", omega, "must be non-empty, frequencies >= 0 in rad/s")
    G = _freqresp(arrays, w)
    res = sweep_matrices(G, s, rtol=rtol, lower=lower, deadline=t0 + max_time, floor=floor)
    up = np.array([r.upper for r in res])
    lo = np.array([r.lower for r in res])
    i = int(np.argmax(up))
    if refine and omega is None and len(w) > 2:
        def f(x):
            b = solve(_freqresp(arrays, [x])[:, :, 0], s, lower=False, warm_start=res[i],
                      rtol=rtol, full=False, max_newton=40, max_time=5.0, target=floor)
            return b.upper, b, x
        a, b = w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)]
        _, (_, bnd, x) = golden_max(f, a, b, iters=12)
        g = _freqresp(arrays, [x])[:, :, 0]
        bnd = solve(g, s, lower=lower, warm_start=bnd, rtol=rtol, full=True,
                    target=max(float(up.max()), floor),
                    max_time=max(t0 + max_time - time.monotonic(), 1.0))
        j = int(np.searchsorted(w, x))
        w = np.insert(w, j, x)
        up, lo = np.insert(up, j, bnd.upper), np.insert(lo, j, bnd.lower)
        res.insert(j, bnd)
    i, il = int(np.argmax(up)), int(np.argmax(lo))
    g = whole_axis(arrays, s, float(up[i]), rtol=rtol) if certify else grid_only()
    return MuResponse(w, up, lo, float(up[i]), float(lo[il]), float(w[i]), float(w[il]),
                      res[i], time.monotonic() - t0, g.guaranteed, g.level, g.text)
