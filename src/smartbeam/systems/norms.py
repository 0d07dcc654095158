r"""H-infinity and H2 norms of continuous-time state-space systems.

:func:`hinfnorm` uses the Hamiltonian level-set iteration of Boyd & Balakrishnan (1990) and
Bruinsma & Steinbuch (1990): :math:`\gamma` is a singular value of :math:`G(j\omega)` exactly
when :math:`j\omega` is an eigenvalue of the Hamiltonian

.. math::

    H(\gamma) = \begin{bmatrix} F & \gamma B R^{-1} B^T \\
                 -\gamma C^T S^{-1} C & -F^T \end{bmatrix},\quad
    F = A + B R^{-1} D^T C,\; R = \gamma^2 I - D^T D,\; S = \gamma^2 I - D D^T .

Each step sets :math:`\gamma = (1 + \mathrm{rtol})\,\gamma_{lb}`, takes the imaginary
eigenvalues :math:`j\omega_i` of :math:`H(\gamma)` and evaluates :math:`\bar\sigma` at the
midpoints of consecutive :math:`\omega_i`; the best value, refined by a local search
inside its interval, is the new lower bound. No imaginary eigenvalue proves
:math:`\|G\|_\infty \le \gamma`. The lower bound is always an actual evaluation of
:math:`\bar\sigma(G(j\omega))`, never an estimate, so it cannot exceed the true norm
(beyond the accuracy of evaluating :math:`G`), whatever the eigenvalue tolerance does.

Which computed eigenvalues count as imaginary. ``scipy.linalg.eigvals`` does not preserve
the Hamiltonian structure, so a crossing :math:`j\omega` is computed off the axis by
about :math:`\kappa(\mu)\,\epsilon\,\|H\|`, :math:`\kappa` its condition number. A
computed :math:`\mu` counts as imaginary if either

1. :math:`|\mathrm{Re}\,\mu| \le 10^{-6}|\mu| + 10^4 \epsilon \|H\|_1` (round-off of
   a well-conditioned eigenvalue), or
2. its mirror image is missing: no other computed eigenvalue lies within
   :math:`|\mathrm{Re}\,\mu|/2` of :math:`-\bar\mu`. The spectrum of a real
   Hamiltonian is symmetric about the imaginary axis, so an eigenvalue truly off the axis
   comes with its mirror; one without it is an imaginary eigenvalue moved off the axis by
   round-off, however ill-conditioned (no threshold on :math:`\kappa`).

Non-minimal realizations need the second test: repeated, uncontrollable or unobservable
modes (a closed loop stacked from separate feedback copies, say) can make a crossing's
condition number :math:`10^{10}`, and it was computed :math:`10^{-4}|\mu|` off the axis.
Both tests err on the loose side: a spurious candidate only adds a test frequency (a
midpoint inside an interval above :math:`\gamma` is still inside it), while a missed
crossing could end the iteration early. A close pair of crossings both moved off the axis
can look like a mirror pair; the narrow interval between them is then missed, as it would
be by any tolerance on the real part.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg as sla

from .._threads import with_blas_threads
from ..errors import AssumptionError, ConfigError, ConvergenceError
from ._ss import as_arrays
from .freqresp import Evaluator

__all__ = ["hinfnorm", "h2norm"]

_EPS = np.finfo(float).eps
_IMAG_RTOL = 1e-6  # |Re mu| <= 1e-6 |mu| + 1e4 eps ||H||_1: mu counts as imaginary
_IMAG_ATOL = 1e4  # (in units of eps ||H||_1)
_PAIR_RTOL = 0.5  # mu is paired if an eigenvalue is within 0.5 |Re mu| of -conj(mu)


def _stability(poles, A) -> tuple[bool, float]:
    """(is_stable, frequency of the least stable pole) with a round-off margin.

    A pole within ``100 eps ||A||_1`` of the imaginary axis counts as on the axis.
    """
    if poles.size == 0:
        return True, np.nan
    tol = 100 * _EPS * np.linalg.norm(A, 1)
    k = int(np.argmax(poles.real))
    return bool(poles[k].real < -tol), float(abs(poles[k].imag))


def _gram_top(G):
    """(largest singular value, its unit right singular vector) of each G[k] (K, ny, nu)."""
    K, ny, nu = G.shape
    if ny == 0 or nu == 0:
        return np.zeros(K), np.zeros((K, nu), complex)
    Gh = np.conj(np.swapaxes(G, 1, 2))
    if nu <= ny:  # largest eigenpair of the smaller Gram matrix: relative accuracy eps
        lam, V = np.linalg.eigh(Gh @ G)
        return np.sqrt(np.maximum(lam[:, -1], 0.0)), V[:, :, -1]
    lam, U = np.linalg.eigh(G @ Gh)
    v = np.einsum("kij,kj->ki", Gh, U[:, :, -1])
    nv = np.linalg.norm(v, axis=1)
    v = v / np.where(nv > 0, nv, 1.0)[:, None]
    return np.sqrt(np.maximum(lam[:, -1], 0.0)), v


def _smax_fast(ev, w) -> np.ndarray:
    """Largest singular value of G(jw) (plain evaluation, no refinement), for ranking."""
    G = np.moveaxis(ev(np.asarray(w, dtype=float), 0), -1, 0)
    if G.shape[1] == 0 or G.shape[2] == 0:
        return np.zeros(len(w))
    if G.shape[1] == 1 or G.shape[2] == 1:
        return np.linalg.norm(G.reshape(G.shape[0], -1), axis=1)
    Gh = np.conj(np.swapaxes(G, 1, 2))
    W = Gh @ G if G.shape[2] <= G.shape[1] else G @ Gh
    return np.sqrt(np.maximum(np.linalg.eigvalsh(W)[:, -1], 0.0))


def _refined_gv(ev, w, V, steps):
    """G(j w_k) v_k with ``steps`` of iterative refinement of x = (j w_k I - A)^{-1} B v_k
    (one state vector per frequency: O(n^2) per step instead of O(n^2 nu))."""
    Ab, Bb, Cb = ev.balanced
    n = Ab.shape[0]
    R = (Bb @ V.T)[:, None, :]
    X = ev._solve(w, R)
    for _ in range(int(steps)):
        AX = (Ab @ X[:, 0, :])[:, None, :]
        X = X + ev._solve(w, R - 1j * w * X + AX)
    return (Cb @ X.reshape(n, -1)).T + V @ ev.D.T


def _smax(ev, w, refine=0) -> np.ndarray:
    """Lower bounds on the largest singular value of G(jw) at each frequency of ``w``.

    Without ``refine`` it is sigma_max of the plain evaluation. With ``refine`` (stiff
    models) it is ||G(jw) v|| for the unit top right singular vector v of the plain
    evaluation, with G v computed by a refined solve: an actual evaluation, never above
    sigma_max, and equal to it up to the square of the plain evaluation's relative error.
    """
    w = np.asarray(w, dtype=float)
    if not refine:
        return _smax_fast(ev, w)
    G = np.moveaxis(ev(w, 0), -1, 0)
    s, V = _gram_top(G)
    fin = np.isfinite(w)
    if fin.any() and ev.poles.size and G.shape[1] and G.shape[2]:
        s = s.copy()
        s[fin] = np.linalg.norm(_refined_gv(ev, w[fin], V[fin], refine), axis=1)
    return s


def _hamiltonian(A, B, C, D, g) -> np.ndarray:
    ny, nu = D.shape
    R = g * g * np.eye(nu) - D.T @ D
    S = g * g * np.eye(ny) - D @ D.T
    RiBt = np.linalg.solve(R, B.T)
    F = A + RiBt.T @ (D.T @ C)
    return np.block([[F, g * B @ RiBt], [-g * C.T @ np.linalg.solve(S, C), -F.T]])


def _unpaired(mu, idx) -> np.ndarray:
    """Mask over ``idx``: eigenvalues ``mu[idx]`` whose mirror image ``-conj(mu)`` has no
    other computed eigenvalue within half the distance to the axis, ``|Re mu| / 2``.

    All pairwise distances at once (a Hamiltonian has a few hundred eigenvalues at most
    here: cheaper than importing a k-d tree, ~0.1 s)."""
    mirror = -mu.real[idx] + 1j * mu.imag[idx]
    d = np.abs(mu[None, :] - mirror[:, None])
    d[np.arange(len(idx)), idx] = np.inf                # the nearest one other than mu itself
    return d.min(axis=1) > _PAIR_RTOL * np.abs(mu.real[idx])


def _imaginary_frequencies(H) -> np.ndarray:
    """Sorted nonnegative omega of the eigenvalues j*omega of H on the imaginary axis.

    An eigenvalue counts as imaginary when it is within round-off of the axis, or when its
    mirror image is missing (see the module docstring). Both tests err on the loose side:
    a false positive only adds a test frequency, while a missed crossing could end the
    iteration early.
    """
    mu = sla.eigvals(H, overwrite_a=True, check_finite=False)
    tol = _IMAG_RTOL * np.abs(mu) + _IMAG_ATOL * _EPS * np.linalg.norm(H, 1)
    imag = np.abs(mu.real) <= tol
    off = np.flatnonzero(~imag)
    if off.size and mu.size > 1:
        imag[off[_unpaired(mu, off)]] = True
    return np.unique(np.abs(mu.imag[imag]))


def _refine(ev, a, b, lb, w_lb, refine, rtol, rounds=12, npts=9):
    """Local grid search for the largest sigma_max in [a, b]; never returns less than lb.

    The zoom (by 4 per round) ranks points by plain evaluations and stops when the values
    next to the best point agree to a tenth of ``rtol`` and the frequency is known to
    ``rtol`` (or the values agree to round-off); on stiff models (``refine``) the
    best two points of each round are re-evaluated accurately and only those values can
    raise lb.
    """
    for _ in range(rounds):
        if not b - a > 1e-13 * max(abs(a), abs(b)):
            break
        grid = np.linspace(a, b, npts)
        s = _smax_fast(ev, grid)
        k = int(np.argmax(s))
        if refine:
            top = np.argsort(s)[-2:]
            sr = _smax(ev, grid[top], refine)
            j = int(np.argmax(sr))
            val, wv = float(sr[j]), float(grid[top[j]])
        else:
            val, wv = float(s[k]), float(grid[k])
        if val > lb:
            lb, w_lb = val, wv
        i0, i1 = max(k - 1, 0), min(k + 1, npts - 1)
        spread = s[k] - min(s[i0], s[i1])
        if spread <= 1e-14 * s[k] or (spread <= 0.1 * rtol * s[k]
                                      and grid[i1] - grid[i0] <= rtol * grid[k]):
            break
        a, b = grid[i0], grid[i1]
    return lb, w_lb


#: candidate frequencies evaluated in full before the local search (more are ranked first)
_MAX_CANDIDATES = 80


def _candidates(ev):
    """Frequencies where the peak may be: 0, each pole's |Im lambda| (and |lambda| of the
    well-damped ones). For a large system only the poles with the largest modal resonance
    estimate ||c_i|| ||b_i|| / |Re lambda_i| and a logarithmic grid over the poles'
    frequency range are kept; the level-set iteration corrects any miss."""
    p = ev.poles
    damped = np.abs(p.real) > 0.1 * np.abs(p)
    w = np.unique(np.concatenate([[0.0], np.abs(p.imag), np.abs(p[damped])]))
    if w.size <= _MAX_CANDIDATES or ev.method != "eig":
        return w
    est = (np.linalg.norm(ev._Ct, axis=0) * np.linalg.norm(ev._Bt, axis=1)
           / np.maximum(np.abs(p.real), 1e-300))
    top = np.argsort(est)[-_MAX_CANDIDATES // 2:]
    wr = np.abs(p[top].imag)
    wr = np.where(damped[top], np.abs(p[top]), wr)
    mag = np.abs(p[np.abs(p) > 0])
    grid = (np.geomspace(mag.min(), mag.max(), _MAX_CANDIDATES // 2) if mag.size
            else np.zeros(0))
    return np.unique(np.concatenate([[0.0], wr, grid]))


def _initial_bound(ev, D, refine, rtol):
    """Largest sigma_max over the candidate frequencies (see :func:`_candidates`), refined
    by a local search around the best one (width a few |Re lambda| of the nearest pole,
    i.e. the resonance's half-power band)."""
    p = ev.poles
    w = _candidates(ev)
    s = _smax_fast(ev, w)
    if refine:  # stiff model: re-evaluate the best few accurately
        top = np.argsort(s)[-5:]
        s[top] = _smax(ev, w[top], refine)
        k = int(top[np.argmax(s[top])])  # only refined values are lower bounds
    else:
        k = int(np.argmax(s))
    sd = float(np.linalg.norm(D, 2)) if D.size else 0.0
    if sd >= s[k]:
        return sd, np.inf
    lo, hi = w[max(k - 1, 0)], (w[k + 1] if k + 1 < w.size else 2 * w[k] + 1.0)
    j = int(np.argmin(np.abs(np.abs(p.imag) - w[k])))
    half = 4 * max(abs(p[j].real), 1e-9 * w[k])
    lo, hi = max(lo, w[k] - half), min(hi, w[k] + half)
    return _refine(ev, lo, hi, float(s[k]), float(w[k]), refine, rtol)


@with_blas_threads
def hinfnorm(sys, rtol: float = 1e-6, *, max_iter: int = 50,
             max_time: float = 300.0) -> tuple[float, float]:
    r"""H-infinity norm of a stable continuous-time system and the frequency of its peak.

    Uses the Hamiltonian level-set iteration (Boyd–Balakrishnan / Bruinsma–Steinbuch),
    started from the largest :math:`\bar\sigma(G(j\omega))` over :math:`\omega = 0, \infty`
    and the poles' frequencies, so lightly damped peaks (damping ratios down to 1e-6) that a
    frequency grid misses are found in one or two Hamiltonian eigenvalue problems.

    Parameters
    ----------
    sys : GeneralizedPlant, control.StateSpace or (A, B, C, D)
        Continuous-time system.
    rtol : float
        Relative accuracy of the returned norm, ``1e-14 <= rtol <= 0.1``.
    max_iter : int
        Bound on the number of Hamiltonian eigenvalue problems.
    max_time : float
        Wall-time bound of the level-set iteration in seconds.

    Returns
    -------
    norm : float
        :math:`\|G\|_\infty = \sup_\omega \bar\sigma(G(j\omega))` within ``rtol``:
        ``norm`` is :math:`\bar\sigma(G(j\,\mathrm{peak\_frequency}))`, a lower bound,
        and the level-set test proves the true norm is at most ``norm * (1 + rtol)``.
        ``inf`` if the system is unstable or has a pole on the imaginary axis (as MATLAB's
        ``hinfnorm``). Stability is judged from the eigenvalues of ``A`` (uncontrollable or
        unobservable unstable modes count); poles within ``100 eps ||A||_1`` of the axis (on
        the balanced realization) count as on it.
    peak_frequency : float
        Frequency (rad/s) where :math:`\bar\sigma` attains the lower bound; ``inf`` when the
        peak is at infinite frequency (:math:`\bar\sigma(D)`). For a system with a pole on
        the imaginary axis, that pole's frequency; for an unstable system, ``nan``.

    Notes
    -----
    ``A`` is balanced and eigen-decomposed once; :math:`\bar\sigma` is then evaluated by the
    modal sum of :func:`~smartbeam.freqresp` (or its Schur fallback), and each Hamiltonian
    costs one ``scipy.linalg.eigvals`` of size 2n (no vectors, about 0.6 of one real Schur
    decomposition). An eigenvalue :math:`\mu` counts as imaginary when
    :math:`|\mathrm{Re}\,\mu| \le 10^{-6}|\mu| + 10^4 \epsilon \|H\|_1` or when no
    computed eigenvalue is within :math:`|\mathrm{Re}\,\mu|/2` of its mirror image
    :math:`-\bar\mu` (an ill-conditioned crossing moved off the axis by round-off, e.g. in
    a non-minimal realization; see the module docstring). Both tests are loose on purpose: a
    false positive only adds a test frequency (every lower bound is an actual evaluation),
    and when no midpoint beats :math:`\gamma` the iteration stops, which is correct whenever
    the true crossings were among the candidates. Lightly damped peaks
    are caught by the start at the poles' frequencies, typically leaving a single
    Hamiltonian test (a large system ranks its poles by the resonance estimate
    :math:`\|c_i\|\|b_i\|/|\mathrm{Re}\,\lambda_i|` and evaluates the best 40 and a
    40-point grid). On stiff realizations (e.g. a fine FE beam, see
    :func:`~smartbeam.freqresp`) each lower bound is :math:`\|G(j\omega) v\|` with one step of
    iterative refinement, v the top right singular vector of the plain evaluation.
    The answer is only as accurate as :math:`G(j\omega)` can be evaluated: for a badly
    conditioned realization (a lightly damped mode behind an ill-conditioned similarity)
    that may be worse than ``rtol``.

    Raises
    ------
    ConvergenceError
        If ``max_iter`` or ``max_time`` is reached.
    AssumptionError
        If ``sys`` is discrete-time or has NaN/inf entries.

    Examples
    --------
    >>> import control as ct, smartbeam as sb
    >>> n, w = sb.hinfnorm(ct.ss(ct.tf([100], [1, 10, 100])))
    >>> round(n, 6), round(w, 4)
    (1.154701, 7.0711)

    References
    ----------
    S. Boyd & V. Balakrishnan, Systems & Control Letters 15 (1990) 1-7;
    N. A. Bruinsma & M. Steinbuch, Systems & Control Letters 14 (1990) 287-293.
    """
    try:
        ok = 1e-14 <= float(rtol) <= 0.1
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ConfigError("rtol", rtol, "must be a number in [1e-14, 0.1]")
    rtol = float(rtol)
    s = as_arrays(sys)
    if s.nstates == 0 or s.D.size == 0:
        return (float(np.linalg.norm(s.D, 2)) if s.D.size else 0.0), 0.0
    ev = Evaluator(s.A, s.B, s.C, s.D)
    A, B, C = ev.balanced
    stable, w_crit = _stability(ev.poles, A)
    if not stable:
        marginal = np.max(ev.poles.real) <= 100 * _EPS * np.linalg.norm(A, 1)
        return np.inf, (w_crit if marginal else np.nan)
    refine = ev.default_refine()  # stiff models: refined evaluations (see freqresp)
    lb, w_peak = _initial_bound(ev, s.D, refine, rtol)
    if lb == 0.0:
        return 0.0, 0.0
    t0 = time.perf_counter()
    for _ in range(int(max_iter)):
        if time.perf_counter() - t0 > max_time:
            break
        g = (1 + rtol) * lb
        w = _imaginary_frequencies(_hamiltonian(A, B, C, s.D, g))
        if w.size == 0:
            return lb, w_peak
        mids = (w[:-1] + w[1:]) / 2 if w.size > 1 else w
        sm = _smax(ev, mids, refine)
        k = int(np.argmax(sm))
        if sm[k] <= g:  # no interval above g: the candidates were not level crossings
            if sm[k] > lb:
                lb, w_peak = float(sm[k]), float(mids[k])
            return lb, w_peak
        a, b = (w[k], w[k + 1]) if w.size > 1 else (w[k], w[k])
        lb, w_peak = _refine(ev, a, b, float(sm[k]), float(mids[k]), refine, rtol)
    raise ConvergenceError(f"hinfnorm: no convergence within {max_iter} iterations / "
                           f"{max_time} s (lower bound {lb:.6g} at {w_peak:.6g} rad/s)",
                           elapsed=time.perf_counter() - t0, last=(float(lb), float(w_peak)))


#: eigenvector condition numbers up to this allow the modal H2 formula
_H2_MODAL_COND = 1e8
#: ... if its round-off estimate cond(V) eps sum|terms| is below this fraction of the result
_H2_MODAL_RTOL = 1e-7


def _h2_modal(ev):
    """||G||_2^2 = sum_ij (Ct^H Ct)_ji (Bt Bt^H)_ij / -(lambda_i + conj(lambda_j)) in the
    eigenvector basis (A = V diag(lambda) V^-1, Bt = V^-1 B, Ct = C V): the Gramian of a
    diagonal A in closed form. None when V is too ill-conditioned for it to be accurate."""
    if ev.method != "eig" or not ev.cond <= _H2_MODAL_COND:
        return None
    lam, Bt, Ct = ev.poles, ev._Bt, ev._Ct
    den = -(lam[:, None] + lam.conj()[None, :])
    terms = ((Ct.conj().T @ Ct).T * (Bt @ Bt.conj().T)) / den
    val = float(terms.sum().real)
    if not val > 0 or ev.cond * _EPS * float(np.abs(terms).sum()) > _H2_MODAL_RTOL * val:
        return None
    return float(np.sqrt(val))


@with_blas_threads
def h2norm(sys) -> float:
    r"""H2 norm of a stable continuous-time system.

    :math:`\|G\|_2^2 = \mathrm{tr}(C P C^T)` with the controllability Gramian
    :math:`A P + P A^T + B B^T = 0`. When the balanced ``A`` has a well-conditioned
    eigenvector matrix (:math:`\kappa_1(V) \le 10^8` and the round-off estimate
    :math:`\kappa_1(V)\,\epsilon \sum_{ij} |t_{ij}| \le 10^{-7} \|G\|_2^2`) the Gramian
    of the diagonalized system is used in closed form,
    :math:`\|G\|_2^2 = \sum_{ij} t_{ij}`,
    :math:`t_{ij} = (\tilde C^H \tilde C)_{ji} (\tilde B \tilde B^H)_{ij} /
    (-\lambda_i - \bar\lambda_j)` (an :math:`O(n^2 (n_u + n_y))` step after the
    eigen-decomposition). Otherwise the Lyapunov equation (or the observability one,
    :math:`\mathrm{tr}(B^T Q B)`, when there are fewer outputs than inputs) is solved by
    Bartels–Stewart on the balanced realization and its residual is checked.

    Returns
    -------
    float
        ``inf`` if ``D != 0`` (the impulse response has a Dirac part) or the system is
        unstable or has a pole on the imaginary axis (as MATLAB's ``norm(sys, 2)``).

    Raises
    ------
    AssumptionError
        If ``sys`` is discrete-time or has NaN/inf entries, or if the Lyapunov residual is
        not small (the system is too close to instability for an accurate answer).

    Examples
    --------
    >>> import control as ct, smartbeam as sb
    >>> round(sb.h2norm(ct.ss(ct.tf([100], [1, 10, 100]))), 6)  # sqrt(5)
    2.236068

    References
    ----------
    K. Zhou, J. C. Doyle & K. Glover, Robust and Optimal Control (1996), Lemma 4.4.
    """
    s = as_arrays(sys)
    if np.any(s.D != 0):
        return np.inf
    if s.nstates == 0 or s.D.size == 0:
        return 0.0
    ev = Evaluator(s.A, s.B, s.C, s.D)
    A, B, C = ev.balanced
    if not _stability(ev.poles, A)[0]:
        return np.inf
    modal = _h2_modal(ev)
    if modal is not None:
        return modal
    if C.shape[0] < B.shape[1]:  # fewer outputs: observability side, tr(B^T Q B)
        A, B, C = A.T, C.T, B.T
    P = sla.solve_continuous_lyapunov(A, -B @ B.T)
    res = np.linalg.norm(A @ P + P @ A.T + B @ B.T, 1)
    scale = 2 * np.linalg.norm(A, 1) * np.linalg.norm(P, 1) + np.linalg.norm(B, 1) ** 2
    if not res <= 1e3 * A.shape[0] * _EPS * scale:
        raise AssumptionError(f"h2norm: Lyapunov residual {res:.3g} is not small (relative "
                              f"{res / scale:.3g}); the system is too close to instability "
                              "for an accurate H2 norm")
    return float(np.sqrt(max(np.trace(C @ P @ C.T), 0.0)))
