r"""Mixed-sensitivity H-infinity design (MATLAB's / python-control's ``mixsyn``); what no
controller can do about the sensitivity is :mod:`smartbeam.synthesis.sensitivity_limit`.

Sign convention (the package's positive feedback, u = K y). The augmented plant has inputs
[w (ny); u (nu)] and outputs [z1; z2; z3; e], where w is an output disturbance and
e = w + G u is the signal fed to K. With u = K e:

    e = w + G K e  =>  e = (I - G K)^-1 w = S w,      u = K S w,
    T = I - S = -G K S  =>  T w = -G u,

so z1 = W1 e, z2 = W2 u, z3 = -W3 G u give Tzw = [W1 S; W2 K S; W3 T]:

    P = [ W1   W1 G ]
        [ 0    W2   ]
        [ 0   -W3 G ]
        [ I    G    ]

MATLAB's ``augw`` builds [W1, -W1 G; 0, W2; 0, W3 G; I, -G] for a controller in negative
feedback (u = -K y); its K is minus ours, gamma and the closed loop are the same.
"""

from __future__ import annotations

import numbers

import numpy as np

from .._moved import moved
from ..errors import AssumptionError, ConfigError
from ..systems._ss import StateSpaceArrays, as_arrays
from .hinf import HinfResult, hinfsyn

__all__ = ["mixsyn", "augmented_plant", "weight_arrays"]


# ----------------------------------------------------------------------------- weights

def _improper_tf(W) -> tuple[int, int] | None:
    """(numerator degree, denominator degree) of the first improper entry of a
    TransferFunction, else None."""
    num_, den_ = getattr(W, "num_list", None), getattr(W, "den_list", None)
    if num_ is None:
        num_, den_ = W.num, W.den
    for nr, dr in zip(num_, den_, strict=True):
        for n, d in zip(nr, dr, strict=True):
            n, d = np.trim_zeros(np.atleast_1d(n), "f"), np.trim_zeros(np.atleast_1d(d), "f")
            if len(n) > len(d):
                return len(n) - 1, len(d) - 1
    return None


def _siso_or_system(W, name: str) -> StateSpaceArrays:
    """One weight (scalar, 2-D array, TransferFunction, StateSpace, (A, B, C, D)) as arrays."""
    if isinstance(W, numbers.Real) and not isinstance(W, bool):
        return StateSpaceArrays(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)),
                                np.array([[float(W)]]))
    if isinstance(W, np.ndarray) and W.ndim == 2:
        D = np.asarray(W, float)
        return StateSpaceArrays(np.zeros((0, 0)), np.zeros((0, D.shape[1])),
                                np.zeros((D.shape[0], 0)), D)
    if hasattr(W, "num") and hasattr(W, "den") and not hasattr(W, "A"):
        if getattr(W, "dt", 0) not in (0, None):
            raise AssumptionError(f"mixsyn: weight {name} is discrete-time (dt={W.dt}); a "
                                  "continuous-time weight is required")
        bad = _improper_tf(W)
        if bad is not None:
            raise AssumptionError(
                f"mixsyn: weight {name} is improper (numerator degree {bad[0]} > denominator "
                f"degree {bad[1]}): it has no state-space realization. MATLAB users often "
                f"give an improper W3 such as s/wT; use a proper approximation instead, e.g. "
                f"s/wT -> s/(wT (1 + s/(100 wT))), i.e. add far poles above the bandwidth "
                "of interest")
        import control

        W = control.tf2ss(W)
    return as_arrays(W, f"weight {name}")


def _diag(parts: list[StateSpaceArrays]) -> StateSpaceArrays:
    from scipy.linalg import block_diag

    return StateSpaceArrays(block_diag(*[p.A for p in parts]),
                            block_diag(*[p.B for p in parts]),
                            block_diag(*[p.C for p in parts]),
                            block_diag(*[p.D for p in parts]))


def weight_arrays(W, n: int, name: str, role: str) -> StateSpaceArrays:
    """A weight as an n x n stable proper state space.

    A scalar, a SISO system, a list / 1-D array of n of them (diagonal weight), an n x n
    2-D array (static), or an n x n system. ``role`` names the signal it weights.
    """
    if isinstance(W, list) or (isinstance(W, np.ndarray) and W.ndim == 1):
        if len(W) != n:
            raise ConfigError(name, f"list of {len(W)}",
                              f"a per-channel list needs {n} entr{'y' if n == 1 else 'ies'} "
                              f"(one per {role})")
        parts = [_siso_or_system(w, f"{name}[{i}]") for i, w in enumerate(W)]
        for i, p in enumerate(parts):
            if p.D.shape != (1, 1):
                raise ConfigError(f"{name}[{i}]", f"{p.D.shape[0]}x{p.D.shape[1]}",
                                  "each entry of a per-channel list must be SISO")
        s = _diag(parts)
    else:
        s = _siso_or_system(W, name)
        if s.D.shape == (1, 1) and n > 1:
            s = _diag([s] * n)                   # a SISO weight applies to every channel
    if s.D.shape != (n, n):
        raise ConfigError(name, f"{s.D.shape[0]}x{s.D.shape[1]}",
                          f"must be {n}x{n} ({role}), a scalar / SISO weight, or a list of "
                          f"{n} SISO weights")
    if s.nstates:
        lam = np.linalg.eigvals(s.A)
        tol = 1e-12 * max(1.0, float(np.max(np.abs(lam))))
        bad = lam[lam.real >= -tol]
        if bad.size:
            p = bad[np.argmax(bad.real)]
            hint = (" (pure integral action); move it slightly into the left half-plane, e.g. "
                    "Skogestad & Postlethwaite's (s/M + wB)/(s + wB A) with A = 1e-4"
                    if abs(p) <= 1e3 * tol else "")
            raise AssumptionError(
                f"mixsyn: weight {name} is not stable: it has a pole at s = {p:.6g}{hint}. "
                "An unstable weight makes the augmented plant not stabilizable (no "
                "controller can move a weight's pole)")
    return s


# ------------------------------------------------------------------- augmented plant

def _augment(G: StateSpaceArrays, W1, W2, W3):
    """The generalized plant of the module docstring as arrays, with index sizes."""
    ny, nu, ng = G.noutputs, G.ninputs, G.nstates
    Ws = [W for W in (W1, W2, W3) if W is not None]
    n = ng + sum(W.nstates for W in Ws)
    nin = ny + nu
    # signals as maps of (state, [w; u]): e = w + G u, u, v = -G u
    Cg = np.zeros((ny, n))
    Cg[:, :ng] = G.C
    e_C, e_D = Cg, np.hstack([np.eye(ny), G.D])
    u_C, u_D = np.zeros((nu, n)), np.hstack([np.zeros((nu, ny)), np.eye(nu)])
    v_C, v_D = -Cg, np.hstack([np.zeros((ny, ny)), -G.D])
    A = np.zeros((n, n))
    B = np.zeros((n, nin))
    A[:ng, :ng] = G.A
    B[:ng, ny:] = G.B
    Crows, Drows = [], []
    k = ng
    for W, (sC, sD) in ((W1, (e_C, e_D)), (W2, (u_C, u_D)), (W3, (v_C, v_D))):
        if W is None:
            continue
        m = W.nstates
        A[k:k + m, :] += W.B @ sC
        A[k:k + m, k:k + m] += W.A
        B[k:k + m] = W.B @ sD
        Cz = W.D @ sC
        Cz[:, k:k + m] += W.C
        Crows.append(Cz)
        Drows.append(W.D @ sD)
        k += m
    C = np.vstack([*Crows, e_C])
    D = np.vstack([*Drows, e_D])
    return StateSpaceArrays(A, B, C, D)


def _weights(G: StateSpaceArrays, W1, W2, W3):
    ny, nu = G.noutputs, G.ninputs
    if W1 is None:
        raise ConfigError("W1", None, "the sensitivity weight W1 is required")
    w1 = weight_arrays(W1, ny, "W1", f"plant output, G has {ny}")
    w2 = None if W2 is None else weight_arrays(W2, nu, "W2", f"plant input, G has {nu}")
    w3 = None if W3 is None else weight_arrays(W3, ny, "W3", f"plant output, G has {ny}")
    return w1, w2, w3


def augmented_plant(G, W1, W2=None, W3=None) -> StateSpaceArrays:
    """The mixed-sensitivity generalized plant (inputs [w; u], outputs [z1; z2; z3; e]) for
    positive feedback u = K e; see the module docstring. Arrays (``A, B, C, D``)."""
    Ga = as_arrays(G, "G")
    return _augment(Ga, *_weights(Ga, W1, W2, W3))


def _check_d12(G, w1, w2, w3, P):
    ny, nu = G.noutputs, G.ninputs
    nz = P.noutputs - ny
    D12 = P.D[:nz, ny:]
    sv = np.linalg.svd(D12, compute_uv=False) if D12.size else np.zeros(0)
    scale = max(1.0, float(np.linalg.norm(P.D, 2)))
    rank = int(np.sum(sv > 1e-10 * scale))
    if rank >= nu:
        return
    strict = float(np.linalg.norm(G.D)) <= 1e-14 * scale
    if w2 is None:
        why = ("G is strictly proper (G(oo) = 0), so without a control weight W2 nothing in "
               "z penalizes u at high frequency" if strict else
               f"without W2, D12 = [W1(oo) G(oo); -W3(oo) G(oo)] has rank {rank} < {nu} "
               "controls")
        raise AssumptionError(
            f"mixsyn: ill-posed problem, D12 = 0 in the control directions: {why}; the "
            "optimal controller would have unbounded gain. Give a control weight W2 (e.g. "
            "W2 = 1e-3 or the inverse of the admissible actuator signal)")
    raise AssumptionError(
        f"mixsyn: D12 = [W1(oo) G(oo); W2(oo); -W3(oo) G(oo)] has rank {rank} < {nu} "
        "controls: W2(oo) is singular (a strictly proper or rank-deficient control weight), "
        "so some control directions are free at high frequency; make W2 biproper with "
        "W2(oo) invertible")


def mixsyn(G, W1, W2=None, W3=None, *, rtol=1e-4, backoff=None, **hinfsyn_options
           ) -> HinfResult:
    r"""Mixed-sensitivity H-infinity controller: minimize ‖[W1 S; W2 K S; W3 T]‖∞.

    S = (I - G K)^-1 (at the plant output) and T = I - S, for the controller in positive
    feedback u = K y (the package's convention; MATLAB's ``mixsyn`` returns -K).

    Parameters
    ----------
    G : control.StateSpace or (A, B, C, D)
        The plant u -> y (nu inputs, ny outputs).
    W1 : weight
        Sensitivity weight, ny x ny (required).
    W2 : weight, optional
        Control (K S) weight, nu x nu. Needed when G is strictly proper.
    W3 : weight, optional
        Complementary-sensitivity weight, ny x ny.
    rtol, backoff
        As in :func:`~smartbeam.hinfsyn` (``backoff=1.05`` for a practical controller).
    **hinfsyn_options
        ``max_iter``, ``max_time``, ``gamma``, ``regularize``, passed on to ``hinfsyn``.

    A weight is a number, a SISO system (applied to every channel), a ``list`` (or 1-D
    array) of one number / SISO system per channel (a diagonal weight), an n x n 2-D array
    (static) or an n x n system (``control.TransferFunction``, ``control.StateSpace``; a
    ``tuple`` is always ``(A, B, C, D)``). Weights must be stable (every pole with Re < 0; a
    pole very close to 0, like S&P's (s/M + wB)/(s + wB A) with A = 1e-4, is fine) and
    proper.

    Returns
    -------
    HinfResult
        ``K`` (u = K y), ``gamma``, ``gamma_bracket`` (lower end proven infeasible),
        ``achieved`` = ‖[W1 S; W2 K S; W3 T]‖∞ recomputed on the closed loop, whose
        outputs are [z1; z2; z3] (absent weights omitted), inputs w.

    Raises
    ------
    ConfigError
        A weight of the wrong size (named).
    AssumptionError
        An unstable or improper weight (named), no W2 with a strictly proper G (D12 = 0),
        or a violated H-infinity assumption of the augmented plant (e.g. G with poles on
        the imaginary axis).

    Notes
    -----
    MATLAB / python-control: ``[K, CL, gamma] = mixsyn(G, W1, W2, W3)`` corresponds to
    ``r = sb.mixsyn(G, W1, W2, W3)`` with ``K = -r.K``, ``CL = r.closed_loop``, ``gamma =
    r.gamma``; MATLAB's ``augw(G, W1, W2, W3)`` to :func:`augmented_plant` (whose y and
    z3 rows carry +G and -W3 G for positive feedback). An empty weight ``[]`` is ``None``
    here.

    Examples
    --------
    Skogestad & Postlethwaite, Example 2.11 (gamma_opt = 1.37):

    >>> import numpy as np, control as ct, smartbeam as sb
    >>> G = ct.tf(200, np.polymul([10, 1], np.polymul([0.05, 1], [0.05, 1])))
    >>> W1 = ct.tf([1 / 1.5, 10], [1, 1e-4 * 10])       # (s/M + wB) / (s + wB A)
    >>> r = sb.mixsyn(ct.tf2ss(G), W1, 1.0)
    >>> round(r.gamma, 2), r.achieved <= r.gamma * (1 + r.rtol)
    (1.37, True)
    """
    Ga = as_arrays(G, "G")
    w1, w2, w3 = _weights(Ga, W1, W2, W3)
    P = _augment(Ga, w1, w2, w3)
    _check_d12(Ga, w1, w2, w3, P)
    try:
        return hinfsyn((P.A, P.B, P.C, P.D), Ga.noutputs, Ga.ninputs, rtol=rtol,
                       backoff=backoff, **hinfsyn_options)
    except AssumptionError as exc:
        raise AssumptionError(f"mixsyn (augmented plant of [W1 S; W2 K S; W3 T]): {exc}. "
                              "Poles of G on the imaginary axis (e.g. rigid-body modes or "
                              "integrators) make it fail: shift them slightly into the "
                              "left half-plane") from exc


# deprecated old home of best_sensitivity and SensitivityLimit
__getattr__ = moved(__name__, dict.fromkeys(["best_sensitivity", "SensitivityLimit"],
                                            "smartbeam.synthesis.sensitivity_limit"))
