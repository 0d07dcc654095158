r"""Structured singular value of a constant matrix: certified upper and lower bounds.

Convention (MATLAB's ``mussv``): for ``M`` of shape ``(m, n)`` and a structure whose block
``i`` is ``rows_i x cols_i`` (so :math:`\Delta` is ``n x m``, ``n = sum(rows)``,
``m = sum(cols)``),

.. math:: \mu(M) = \Big(\min\{\bar\sigma(\Delta) : \Delta \text{ structured},\
          \det(I - M\Delta) = 0\}\Big)^{-1}, \qquad \mu = 0 \text{ if no such } \Delta.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .._frozen import Frozen
from .._summary_repr import Summary, SummaryRepr, num, structure_text
from .._threads import with_blas_threads
from ..errors import ConfigError
from ..systems.blocks import ComplexFull, ComplexRepeated, Structure, as_structure
from . import _mu_closed_form as cf
from ._lapack import eigvalsh_general
from ._mu_solve_lower import exact_test, lower_stage
from ._mu_upper import FULL_MAX_PARAMS, UpperState, full_skipped, scalings_matrices, upper_bound
from ._square import square_form
from ._svd import norm2

__all__ = ["MuBounds", "MuScalings", "mussv", "solve", "recertify"]

CERT_TOL = 1e-9   # certificate: lambda_max(LMI, D_right) <= CERT_TOL * sigma_max(M)^2
_INFLATE = 1.0 + 1e-10


@dataclass(frozen=True, eq=False, repr=False)
class MuScalings(SummaryRepr, Frozen):
    r"""D-G scalings certifying :math:`\mu(M) \le \beta` (Fan, Tits & Doyle 1991).

    ``D_left`` (``m x m``) acts on the rows of ``M``, ``D_right`` (``n x n``) on its columns;
    both are positive definite and commute with :math:`\Delta` (full Hermitian ``k x k`` on a
    repeated block, ``d I`` on a full block). ``G`` has the layout of :math:`\Delta`
    (``n x m``), Hermitian ``k x k`` on real blocks, zero elsewhere. The certificate is

    .. math:: M^* D_\ell M + j(G M - M^* G^*) - \beta^2 D_r \preceq 0.

    For square blocks ``D_left == D_right =: D`` and ``G^* = G``, the usual form.
    """

    D_left: np.ndarray
    D_right: np.ndarray
    G: np.ndarray

    @property
    def D(self) -> np.ndarray:
        """``D_right`` (equal to ``D_left`` when every block is square)."""
        return self.D_right

    def _summary(self) -> Summary:
        s = Summary(f"MuScalings: D_left {np.shape(self.D_left)}, D_right "
                    f"{np.shape(self.D_right)}, G {np.shape(self.G)}")
        for name in ("D_left", "D_right"):
            D = np.asarray(getattr(self, name))
            ev = np.linalg.eigvalsh(D) if D.size else np.zeros(1)
            s.row(name, f"eigenvalues {num(ev.min())} .. {num(ev.max())}")
        G = np.asarray(self.G)
        s.row("G", f"||G||_2 {num(np.linalg.norm(G, 2) if G.size else 0.0)}")
        s.text("lmi(M, beta) <= 0 certifies mu(M) <= beta.")
        return s

    def lmi(self, M, beta: float) -> np.ndarray:
        """The matrix that must be negative semidefinite for ``mu(M) <= beta``."""
        M = np.asarray(M, dtype=complex)
        GM = self.G @ M
        L = M.conj().T @ self.D_left @ M + 1j * (GM - GM.conj().T) - beta**2 * self.D_right
        return 0.5 * (L + L.conj().T)

    def residual(self, M, beta: float) -> float:
        """Largest generalized eigenvalue of ``(lmi(M, beta), D_right)`` (<= 0 certifies)."""
        return float(eigvalsh_general(self.lmi(M, beta), self.D_right)[-1])


@dataclass(frozen=True, eq=False, repr=False)
class MuBounds(SummaryRepr, Frozen):
    """Bounds on mu; every field was verified before it was returned.

    ``perturbation`` is the block-diagonal :math:`\\Delta` (``n x m``) with
    :math:`\\bar\\sigma(\\Delta) = 1/\\text{lower}` and
    :math:`\\sigma_{\\min}(I - M\\Delta) \\le 10^{-8}(1 + \\bar\\sigma(M)\\bar\\sigma(\\Delta))`,
    or None (then ``lower = 0``). ``scalings`` certify ``upper``: ``residual`` is
    ``scalings.residual(M, upper)`` (:math:`\\le` ``1e-9 * sigma_max(M)**2``).
    """

    upper: float
    lower: float
    perturbation: np.ndarray | None
    scalings: MuScalings
    structure: Structure
    sigma_max: float
    residual: float
    method: str
    _state: tuple = field(default=(None, None), repr=False)

    @property
    def bounds(self) -> tuple[float, float]:
        """``(lower, upper)`` (MATLAB's ``mussv`` returns ``[upper lower]``)."""
        return (self.lower, self.upper)

    def _summary(self) -> Summary:
        gap = (self.upper - self.lower) / self.upper if self.upper > 0 else 0.0
        s = Summary(f"MuBounds: mu in [{num(self.lower)}, {num(self.upper)}] "
                    f"(relative gap {num(gap, 2)})")
        s.row("structure", structure_text(self.structure))
        s.row("sigma_max", f"{num(self.sigma_max)} (unstructured bound)")
        p = self.perturbation
        s.row("perturbation", "None (lower bound 0)" if p is None else
              f"array{np.shape(p)}; sigma_max(Delta) = 1/lower = "
              f"{num(1 / self.lower if self.lower > 0 else np.inf)}")
        sc = self.scalings
        s.row("scalings", f"D_left {np.shape(sc.D_left)}, D_right {np.shape(sc.D_right)}, "
                          f"G {np.shape(sc.G)}; residual {num(self.residual, 3)}")
        s.row("method", self.method)
        return s


def _trivial(m: int, n: int, gshape) -> MuScalings:
    return MuScalings(np.eye(m, dtype=complex), np.eye(n, dtype=complex),
                      np.zeros(gshape, dtype=complex))


def _scalings_from_state(sq, st: UpperState, smax: float) -> MuScalings:
    D, G = scalings_matrices(sq, st)
    c = 1.0 / np.max(np.abs(np.diag(D)))
    D, G = c * 0.5 * (D + D.conj().T), c * smax * 0.5 * (G + G.conj().T)
    r, k = sq.rpos, sq.cpos
    return MuScalings(D[np.ix_(k, k)].copy(), D[np.ix_(r, r)].copy(), G[np.ix_(r, k)].copy())


def _certify(M, sc: MuScalings, smax: float):
    """``(beta, residual)``: the smallest beta these scalings certify and
    ``sc.residual(M, beta)``, or None if they certify nothing useful."""
    try:
        A = sc.lmi(M, 0.0)
        lam = float(eigvalsh_general(A, sc.D_right)[-1])
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.isfinite(lam):
        return None
    if lam < -CERT_TOL * smax**2:
        return 0.0, lam                  # lmi(M, 0) is the matrix of residual(M, 0)
    beta = np.sqrt(max(lam, 0.0)) * _INFLATE
    resid = sc.residual(M, beta)
    return (beta, resid) if resid <= CERT_TOL * smax**2 else None


def _closed_form_upper(M, s: Structure, smax: float):
    """(beta, scalings, method) for single-block structures, else None."""
    if len(s.blocks) != 1:
        return None
    b = s.blocks[0]
    m, n = M.shape
    if isinstance(b, ComplexFull):
        return (smax * _INFLATE, None), _trivial(m, n, (n, m)), "closed form: full block"
    fun = cf.complex_repeated if isinstance(b, ComplexRepeated) else cf.real_repeated
    _, _, T, Gh = fun(M / smax)
    if T is None:
        return None
    D = T.conj().T @ T
    c = 1.0 / np.max(np.abs(np.diag(D)))
    D = c * 0.5 * (D + D.conj().T)
    G = np.zeros((n, n), dtype=complex) if Gh is None else T.conj().T @ Gh @ T
    G = c * smax * 0.5 * (G + G.conj().T)
    sc = MuScalings(D.copy(), D.copy(), G)
    cert = _certify(M, sc, smax)
    if cert is None:
        return None
    name = "complex repeated" if isinstance(b, ComplexRepeated) else "real repeated"
    return cert, sc, f"closed form: {name}"


#: one matrix at a time the ellipsoid method costs about what the barrier method does up to
#: three scaling groups (measured per matrix: 2.2 against 4.1 ms for two, 5.8 against 4.1 ms
#: for three); above, ~4x more, so there only the sweeps use it, for a whole grid at once
_ELLIPSOID_ONE_MAX_GROUPS = 3


def _ellipsoid_upper(M, s: Structure, rtol: float, lower: bool):
    """The converged D-scaling bound of a complex structure of 2-3 blocks, none repeated
    (:mod:`._mu_ellipsoid`: the optimum over scaling ratios up to e^12, where the barrier
    method's bounded parameters can stay above it when the optimal scalings are extreme),
    with the singular vectors' perturbation if ``lower``; or None. Imported here: that
    module builds :class:`MuBounds`."""
    from ._mu_ellipsoid import barrier_tol, d_scaling_bound

    return d_scaling_bound(M, s, tol=barrier_tol(rtol), lower=lower, repeated=False,
                           max_groups=_ELLIPSOID_ONE_MAX_GROUPS)


@with_blas_threads
def mussv(M, blocks, *, upper: bool = True, lower: bool = True, warm_start=None,
          rtol: float = 1e-3, max_time: float = 60.0, seed: int = 0) -> MuBounds:
    r"""Upper and lower bounds on the structured singular value of a matrix.

    Parameters
    ----------
    M : array_like, shape (m, n)
        Complex matrix; ``m = sum(cols)``, ``n = sum(rows)`` of the blocks.
    blocks : sequence of RealRepeated, ComplexRepeated, ComplexFull, or (k, 2) array
        Block structure; a MATLAB ``BlockStructure`` array is accepted
        (``[-n 0]`` real repeated, ``[n 0]`` complex repeated, ``[r c]`` full ``r x c``).
    upper, lower : bool
        Compute that bound. Without it, ``upper = sigma_max(M)`` (certified by D = I, G = 0)
        or ``lower = 0`` (no perturbation) are returned.
    warm_start : MuBounds, optional
        A result for the same structure at a nearby matrix (e.g. the previous frequency);
        its scalings and perturbation seed the searches. With a warm start only the diagonal
        D-G scalings are optimized (plus the warm start's own scalings, if they certify a
        smaller bound): the full Hermitian stage on repeated blocks, which can be markedly
        tighter and slower, runs only without ``warm_start``.
    rtol : float
        The upper-bound optimization stops once ``upper <= lower * (1 + rtol)``.
    max_time : float
        Wall-time budget in seconds for each of the two searches.
    seed : int
        Seed of the random starting points of the lower-bound search.

    Returns
    -------
    MuBounds
        ``lower <= upper <= sigma_max(M) (1 + 1e-10)`` (the certificate's round-off
        margin), both verified (see :class:`MuBounds`).

    Notes
    -----
    Upper bound: the D-G scalings of the mixed-mu bound (Fan, Tits & Doyle), the largest
    generalized eigenvalue minimized by a Dinkelbach iteration over barrier-method levels;
    diagonal scalings first, then (without ``warm_start``) full Hermitian D and G on
    repeated blocks when they have at most 1,500 parameters (``method`` says when they were
    skipped; e.g. three RealRepeated(18) blocks need 1,945). Single blocks use the closed
    forms (sigma_max, spectral radius, largest real eigenvalue). Lower bound: a power
    iteration for mixed structures, then a constrained search for the smallest structured
    Delta with an eigenvalue of :math:`M\Delta` at 1; without ``warm_start`` the upper bound
    is computed between the two, and the constrained search runs only if the gap is still
    above ``rtol`` (and stops once it is below). Purely real structures of two or
    three blocks (small rank): an exact search of the cube's edges by Kronecker pencils (two
    scalars: the lower bound is mu, and mu = 0 is decided; if the scalings do not certify it,
    ``upper`` is 0 and ``method`` says the exact test is the certificate) and a face scan
    (three scalars; ``method`` says when a lower bound 0 is unresolved). See ``docs/mu.md``.

    Examples
    --------
    >>> import numpy as np, smartbeam as sb
    >>> M = np.array([[0, 2], [-0.5, 0]])
    >>> b = sb.mussv(M, [sb.RealRepeated(2)])              # repeated real scalar
    >>> round(b.lower, 6), round(b.upper, 6)
    (0.0, 0.0)
    >>> b = sb.mussv(M, [[-1, 0], [-1, 0]])                 # two independent real scalars
    >>> round(b.lower, 4), round(b.upper, 4)
    (1.0, 1.0)

    References
    ----------
    Fan, Tits & Doyle, IEEE TAC 36(1) (1991) 25-38; Young, Newlin & Doyle, Int. J. Robust
    Nonlinear Control 5 (1995); Packard & Doyle, Automatica 29(1) (1993) 71-109.
    """
    return solve(M, blocks, upper=upper, lower=lower, warm_start=warm_start, rtol=rtol,
                 max_time=max_time, seed=seed, full=warm_start is None)


def solve(M, blocks, *, upper: bool = True, lower: bool = True, warm_start=None,
          rtol: float = 1e-3, max_time: float = 60.0, seed: int = 0, full: bool = True,
          target: float = 0.0, lower_budget: int | None = None,
          max_newton: int = 300, lower_polish: bool = True,
          centered: bool = False) -> MuBounds:
    """:func:`mussv` with the stage controls: the staged solver of the mu sweeps.

    The frequency sweeps (:func:`~smartbeam.mu_response`, :func:`~smartbeam.robstab`,
    :func:`~smartbeam.robust_performance`) call this at each frequency to spend effort where
    the peak can be: cheap diagonal scalings first, full Hermitian ones and the lower-bound
    search only where needed.

    Parameters
    ----------
    M, blocks, upper, lower, warm_start, rtol, max_time, seed
        As for :func:`mussv`.
    full : bool
        Also optimize full Hermitian scalings on repeated blocks (after the diagonal ones).
    target : float
        Stop improving the upper bound once it is below ``target`` (original units; e.g. the
        peak found so far in a sweep).
    lower_budget : int or None
        Number of starting points of the lower-bound search (None: all).
    max_newton : int
        Newton-step budget of each stage of the upper-bound optimization.
    lower_polish : bool
        Refine the power iteration's perturbation by a local constrained search (off in
        golden-section searches, which polish their final point only).
    centered : bool
        With a ``target``: return the central point of the barrier level that first gets
        below it, not the first point below it (scalings deep inside the feasible set:
        the interval certificates need them; a few more Newton steps).

    Returns
    -------
    MuBounds
        Certified upper bound, verified lower bound.
    """
    s = as_structure(blocks)
    M = s.check_matrix(M)
    _check_options(s, warm_start, rtol, max_time, seed)
    m, n = M.shape
    smax = norm2(M)
    triv = _trivial(m, n, (n, m))
    if smax == 0.0:
        return MuBounds(0.0, 0.0, None, triv, s, 0.0, 0.0, "zero matrix")
    Mn = M / smax
    wst, wdelta = warm_start._state if isinstance(warm_start, MuBounds) else (None, None)
    beta, sc, method, state = smax * _INFLATE, triv, "trivial: sigma_max", None
    resid = None        # sc.residual(M, beta), once _certify has computed it
    t0 = time.monotonic()
    lo, delta, small, rest = 0.0, None, None, None
    ell = _ellipsoid_upper(M, s, rtol, lower) if upper and not centered else None
    if ell is not None and wdelta is None:
        wdelta = ell._state[1]          # the singular vectors' perturbation starts the search
    if lower:
        # both bounds: the power iteration, then the upper bound, then the rest of the search
        # only if the gap is still open (it stops once within rtol of the upper bound)
        staged = upper and not centered
        lo, delta, small, rest = lower_stage(M, Mn, s, smax, wdelta, seed, max_time,
                                             lower_budget, lower_polish, staged)
    if upper:
        closed = _closed_form_upper(M, s, smax)
        if closed is not None:
            (beta, resid), sc, method = closed
        elif ell is not None:
            beta, resid, sc, method, state = (ell.upper, ell.residual, ell.scalings,
                                              ell.method, ell._state[0])
        else:
            goal = max(lo * (1 + rtol), target) / smax
            left = max(max_time - (time.monotonic() - t0), 0.5)
            state, found = _dg_upper(M, Mn, s, smax, wst, full, goal, rtol, max_newton, left,
                                     centered)
            if found is not None and found[0] < beta:
                beta, resid, sc, method = found
    if sc is triv:
        beta = smax * _INFLATE
    if rest is not None and beta > lo * (1 + rtol):
        lo2, d2 = rest(beta / (smax * (1 + rtol)))
        if lo2 > lo:
            lo, delta = lo2, d2
    if lo > beta:
        beta, resid = lo, None
    if small is not None:
        exact, method = exact_test(small, upper, beta, lo, method)
        if exact != beta:
            beta, resid = exact, None
    if resid is None:
        resid = sc.residual(M, beta)
    dn = None if delta is None else delta * smax
    return MuBounds(float(beta), float(lo), delta, sc, s, smax, resid, method,
                    (state, dn))


def _dg_upper(M, Mn, s: Structure, smax, wst, full, goal, rtol, max_newton, max_time,
              centered):
    """(optimizer state, (beta, residual, scalings, method) or None) of :func:`solve`'s D-G
    upper bound: the barrier optimization, then the certificate recomputed on ``M``."""
    sq = square_form(s)
    state = upper_bound(sq, sq.pad(Mn), warm=wst, full=full, target=goal,
                        tol=min(1e-4, 0.1 * rtol), max_newton=max_newton, max_time=max_time,
                        centered=centered)
    cand = _scalings_from_state(sq, state, smax)
    cert = _certify(M, cand, smax)
    if cert is None:
        return state, None
    method = ("D-G scaling" if s.has_real else "D scaling") + (
        " (full blocks)" if state.full else " (diagonal)")
    if full and full_skipped(sq):
        method += (f"; full Hermitian scalings skipped ({full_skipped(sq)} "
                   f"parameters > {FULL_MAX_PARAMS})")
    return state, (cert[0], cert[1], cand, method)


def _check_options(s: Structure, warm_start, rtol, max_time, seed):
    """ConfigError for options that would silently give a looser or meaningless result."""
    if warm_start is not None:
        if not isinstance(warm_start, MuBounds):
            raise ConfigError("warm_start", type(warm_start).__name__,
                              "must be a MuBounds returned by mussv (or None)")
        if warm_start.structure.to_matlab().tolist() != s.to_matlab().tolist():
            raise ConfigError("warm_start", warm_start.structure.to_matlab().tolist(),
                              f"was computed for a different block structure than "
                              f"{s.to_matlab().tolist()}")
    for name, v in (("rtol", rtol), ("max_time", max_time)):
        if isinstance(v, bool) or not isinstance(v, int | float | np.floating) \
                or not np.isfinite(v) or v <= 0:
            raise ConfigError(name, v, "must be a positive finite number")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError("seed", seed, "must be a non-negative integer")


def recertify(M, s: Structure, bounds: MuBounds) -> MuBounds | None:
    """Re-certification with another point's scalings: an upper bound on ``mu(M)``.

    The sweeps use it to carry the scalings of one frequency to its neighbours (one
    generalized eigenvalue problem instead of a solve).

    Parameters
    ----------
    M : (m, n) array_like
        The matrix.
    s : Structure
        Its block structure (that of ``bounds``).
    bounds : MuBounds
        A result of :func:`solve` or :func:`mussv`, e.g. at a nearby frequency.

    Returns
    -------
    MuBounds or None
        Upper bound certified by the scalings of ``bounds`` (``lower`` is 0, no
        perturbation); None if they certify nothing below sigma_max(M).
    """
    from ._mu_recertify import recertify_many  # that module builds on this one

    ups, make = recertify_many(s.check_matrix(M)[:, :, None], s, bounds)
    return make(0) if np.isfinite(ups[0]) else None
