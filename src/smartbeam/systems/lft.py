r"""Linear fractional transformations and the Redheffer star product.

Partition conventions (Zhou, Doyle & Glover 1996, chapter 10; MATLAB's ``lft``/``starp``):

*Lower LFT* :math:`F_L(P, K)`: ``P`` has inputs ``[w; u]`` and outputs ``[z; y]``; ``K`` maps
``y -> u`` in positive feedback, ``u = K y``:

.. math::  F_L(P, K) = P_{11} + P_{12} K (I - P_{22} K)^{-1} P_{21}.

*Upper LFT* :math:`F_U(P, \Delta)`: ``P`` has inputs ``[u_Delta; w]`` and outputs
``[y_Delta; z]``; ``Delta`` maps ``y_Delta -> u_Delta``, ``u_Delta = Delta y_Delta``:

.. math::  F_U(P, \Delta) = P_{22} + P_{21} \Delta (I - P_{11} \Delta)^{-1} P_{12}.

*Star product* :math:`P_1 \star P_2` (``star(P1, P2, ny, nu)``): the last ``ny`` outputs of
``P1`` drive the first ``ny`` inputs of ``P2``; the first ``nu`` outputs of ``P2`` drive the
last ``nu`` inputs of ``P1``. The result has inputs ``[w1; w2]`` (the other inputs of ``P1``,
then of ``P2``) and outputs ``[z1; z2]``. ``lft(P, K)`` is ``star(P, K, K.ninputs,
K.noutputs)`` and ``lft(P, D, "upper")`` is ``star(D, P, D.noutputs, D.ninputs)``.

Every system may be a ``control.StateSpace`` (or transfer function), a
:class:`~smartbeam.GeneralizedPlant`, a tuple ``(A, B, C, D)``, or a constant (possibly
complex) matrix (array, nested list or scalar); two constant matrices give a constant
matrix, anything else a ``control.StateSpace`` with states ``[x1; x2]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._threads import with_blas_threads
from ..errors import AssumptionError, ConfigError
from ._ss import SystemRecipe, as_arrays, partition, recipe, system_of

__all__ = ["lft", "star", "lft_arrays", "output_sensitivity_arrays"]

_COND_MAX = 1e12  # largest condition number of the loop matrix accepted as well posed


@dataclass(frozen=True, eq=False)
class _Sys:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    static: bool
    inputs: list | None
    outputs: list | None

    @property
    def nin(self) -> int:
        return self.D.shape[1]

    @property
    def nout(self) -> int:
        return self.D.shape[0]


def _labels(s, attr):
    lab = getattr(s, attr, None)
    return list(lab) if lab is not None else None


def _parts(x, name: str) -> _Sys:
    """Normalize a system or a constant matrix."""
    x = system_of(x)
    if hasattr(x, "num") and hasattr(x, "den"):      # control.TransferFunction
        import control

        x = control.ss(x)
    if isinstance(x, tuple) and len(x) == 4 and not np.isscalar(x[0]):
        s = as_arrays(x, name)
        return _Sys(s.A, s.B, s.C, s.D, False, None, None)
    if all(hasattr(x, k) for k in "ABCD"):
        s = as_arrays(x, name)
        return _Sys(s.A, s.B, s.C, s.D, False, _labels(x, "input_labels"),
                    _labels(x, "output_labels"))
    try:
        D = np.atleast_2d(np.asarray(x))
    except (TypeError, ValueError):
        D = None
    if D is None or D.ndim != 2 or not np.issubdtype(D.dtype, np.number):
        raise ConfigError(name, type(x).__name__, "expected a control.StateSpace, a "
                          "GeneralizedPlant, (A, B, C, D) or a constant 2-D matrix")
    if not np.all(np.isfinite(D)):
        raise ConfigError(name, "non-finite", "the matrix has NaN or infinite entries")
    D = D.astype(complex) if np.iscomplexobj(D) else D.astype(float)
    p, m = D.shape
    return _Sys(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p, 0)), D, True, None, None)


def _check_count(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise ConfigError(name, value, "must be an integer >= 0")
    return int(value)


def _blkdiag(a, b):
    out = np.zeros((a.shape[0] + b.shape[0], a.shape[1] + b.shape[1]),
                   dtype=np.result_type(a, b))
    out[:a.shape[0], :a.shape[1]] = a
    out[a.shape[0]:, a.shape[1]:] = b
    return out


def _loop_solve(E, D12, D21, R):
    """Z^-1 R for Z = [[I, -D12], [-D21, I]] by its Schur complement E = I - D12 D21: with
    R = [c; d], the top rows a = E^-1 (c + D12 d), the bottom ones d + D21 a (exact when D12
    is zero, as for a strictly proper plant channel)."""
    ny = E.shape[0]
    c, d = R[:ny], R[ny:]
    rhs = c + D12 @ d
    a = np.linalg.solve(E, rhs) if ny and D12.any() else rhs
    return np.vstack([a, d + D21 @ a])


def _star_arrays(s1: _Sys, s2: _Sys, ny: int, nu: int):
    """Closed-form star product of two realizations (see module notes)."""
    m1, p1, p2 = s1.nin - nu, s1.nout - ny, s2.nout - nu
    D1, D2 = s1.D, s2.D
    # loop signals e1 (ny, out of P1) and e2 (nu, out of P2):
    #   e1 = C1l x1 + D1la w1 + D1lb e2,   e2 = C2l x2 + D2ll e1 + D2la w2
    # i.e. Z [e1; e2] = rhs with Z = [[I, -D1lb], [-D2ll, I]]; Z is invertible iff its Schur
    # complement E = I - D1lb D2ll is, which is what well-posedness means (Z's own condition
    # number grows with the square of a large controller gain even when E = I)
    D12, D21 = D1[p1:, m1:], D2[:nu, :ny]
    E = np.eye(ny, dtype=np.result_type(D1, D2)) - D12 @ D21
    if E.size and np.linalg.cond(E) > _COND_MAX:
        raise AssumptionError(
            "the interconnection is not well posed: I - D1_22 D2_11 is singular (the two "
            "systems' direct feedthroughs form an algebraic loop with gain 1); change the "
            "feedthrough of one of them, e.g. make the controller strictly proper")
    Cl = _blkdiag(s1.C[p1:], s2.C[:nu])
    Dl = _blkdiag(D1[p1:, :m1], D2[:nu, ny:])
    Bl = np.block([[np.zeros((s1.A.shape[0], ny)), s1.B[:, m1:]],
                   [s2.B[:, :ny], np.zeros((s2.A.shape[0], nu))]])
    De = np.block([[np.zeros((p1, ny)), D1[:p1, m1:]],
                   [D2[nu:, :ny], np.zeros((p2, nu))]])
    ZC, ZD = _loop_solve(E, D12, D21, Cl), _loop_solve(E, D12, D21, Dl)
    A = _blkdiag(s1.A, s2.A) + Bl @ ZC
    B = _blkdiag(s1.B[:, :m1], s2.B[:, ny:]) + Bl @ ZD
    C = _blkdiag(s1.C[:p1], s2.C[nu:]) + De @ ZC
    D = _blkdiag(D1[:p1, :m1], D2[nu:, ny:]) + De @ ZD
    return A, B, C, D


def _names(s1: _Sys, s2: _Sys, ny: int, nu: int):
    """External signal labels when both systems carry them and they stay unique."""
    if s1.static and s2.static:
        return None, None
    ins = (s1.inputs[:s1.nin - nu] if s1.inputs else None,
           s2.inputs[ny:] if s2.inputs else None)
    outs = (s1.outputs[:s1.nout - ny] if s1.outputs else None,
            s2.outputs[nu:] if s2.outputs else None)

    def join(pair, counts):
        a, b = pair
        a = a if a is not None else ([] if counts[0] == 0 else None)
        b = b if b is not None else ([] if counts[1] == 0 else None)
        if a is None or b is None or len(set(a + b)) != len(a) + len(b):
            return None
        return a + b

    return (join(ins, (s1.nin - nu, s2.nin - ny)), join(outs, (s1.nout - ny, s2.nout - nu)))


def _finish(s1: _Sys, s2: _Sys, ny: int, nu: int):
    """The interconnection as a ``control.StateSpace`` (a matrix for two matrices)."""
    out = _finish_recipe(s1, s2, ny, nu)
    return out.statespace() if isinstance(out, SystemRecipe) else out


def _finish_recipe(s1: _Sys, s2: _Sys, ny: int, nu: int):
    A, B, C, D = _star_arrays(s1, s2, ny, nu)
    if s1.static and s2.static:
        return D
    if any(np.iscomplexobj(m) and np.any(m.imag != 0) for m in (A, B, C, D)):
        raise ConfigError("K_or_Delta", "complex matrix", "a state-space system can only be "
                          "closed with a real matrix; evaluate the frequency response first "
                          "and close the LFT on constant matrices")
    inputs, outputs = _names(s1, s2, ny, nu)
    return recipe(A.real, B.real, C.real, D.real, inputs=inputs, outputs=outputs)


@with_blas_threads
def star(P1, P2, ny: int, nu: int):
    r"""Redheffer star product :math:`P_1 \star P_2`.

    Parameters
    ----------
    P1, P2 : control.StateSpace, GeneralizedPlant, (A, B, C, D) or 2-D array
        Constant matrices may be complex (when both are constant).
    ny : int
        Number of outputs of ``P1`` (its last ``ny``) that drive the first ``ny`` inputs of
        ``P2`` (MATLAB ``starp``'s ``dimy``).
    nu : int
        Number of outputs of ``P2`` (its first ``nu``) that drive the last ``nu`` inputs of
        ``P1`` (MATLAB ``starp``'s ``dimu``).

    Returns
    -------
    control.StateSpace or ndarray
        Inputs ``[w1; w2]``, outputs ``[z1; z2]`` (see module notes); a matrix when both
        arguments are matrices.

    Raises
    ------
    ConfigError
        If ``ny`` or ``nu`` do not fit the systems (the message names the partition).
    AssumptionError
        If the interconnection is not well posed.

    Examples
    --------
    Two static gains in a loop: ``z1 = w1 + u1``, ``y1 = w1 + u1``; ``u1 = 0.5 y1 + w2``:

    >>> import numpy as np
    >>> P1 = np.array([[1.0, 1.0], [1.0, 1.0]])
    >>> P2 = np.array([[0.5, 1.0], [0.0, 1.0]])
    >>> star(P1, P2, ny=1, nu=1).tolist()
    [[2.0, 2.0], [0.0, 1.0]]

    References
    ----------
    Zhou, Doyle & Glover, *Robust and Optimal Control* (1996), section 10.1.
    """
    s1, s2 = _parts(P1, "P1"), _parts(P2, "P2")
    ny, nu = _check_count(ny, "ny"), _check_count(nu, "nu")
    for k, lim, what in ((ny, s1.nout, "P1 has {lim} outputs (its last ny feed P2)"),
                         (ny, s2.nin, "P2 has {lim} inputs (its first ny are fed by P1)"),
                         (nu, s2.nout, "P2 has {lim} outputs (its first nu feed P1)"),
                         (nu, s1.nin, "P1 has {lim} inputs (its last nu are fed by P2)")):
        if k > lim:
            raise ConfigError("ny" if k is ny else "nu", k, "too large: " + what.format(lim=lim))
    return _finish(s1, s2, ny, nu)


@with_blas_threads
def lft(P, K_or_Delta, kind: str = "lower", nu: int | None = None, ny: int | None = None):
    r"""Lower or upper linear fractional transformation.

    Parameters
    ----------
    P : control.StateSpace, GeneralizedPlant, UncertainPlant, (A, B, C, D) or 2-D array
        ``kind="lower"``: inputs ``[w; u]``, outputs ``[z; y]``.
        ``kind="upper"``: inputs ``[u_Delta; w]``, outputs ``[y_Delta; z]``.
    K_or_Delta : control.StateSpace, (A, B, C, D) or 2-D array
        Lower: the controller ``K`` (``ny`` inputs ``y``, ``nu`` outputs ``u``, positive
        feedback ``u = K y``). Upper: ``Delta`` (inputs ``y_Delta``, outputs ``u_Delta``,
        ``u_Delta = Delta y_Delta``).
    kind : {"lower", "upper"}
    nu, ny : int, optional
        Sizes of the closed partition: ``nu`` = number of ``u`` (or ``u_Delta``) inputs of
        ``P``, ``ny`` = number of ``y`` (or ``y_Delta``) outputs. Default: a
        GeneralizedPlant's ``nu``/``ny`` for ``kind="lower"``, else the shape of
        ``K_or_Delta``; when given, ``K_or_Delta`` must have ``ny`` inputs and ``nu`` outputs.

    Returns
    -------
    control.StateSpace or ndarray
        :math:`F_L(P, K)` (inputs ``w``, outputs ``z``, states ``[x_P; x_K]``) or
        :math:`F_U(P, \Delta)` (inputs ``w``, outputs ``z``); a matrix when both are matrices.

    Raises
    ------
    ConfigError
        On a partition mismatch; the message says which partition (``u``/``y`` of ``P`` or
        inputs/outputs of ``K_or_Delta``) is wrong.
    AssumptionError
        If :math:`I - P_{22} K` (or :math:`I - P_{11}\Delta`) is singular at infinity.

    Examples
    --------
    A plant 1/(s + 1) in positive feedback with K = -3 has its pole at -4:

    >>> import control as ct, numpy as np, smartbeam as sb
    >>> P = ct.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 0.0], [0.0, 0.0]])
    >>> T = sb.lft(P, -3.0)
    >>> np.round(T.poles().real, 6).tolist()
    [-4.0]

    Closing an upper LFT on constant matrices: :math:`F_U` of the scalar form of
    :math:`1/(1 + \delta)` is exactly that:

    >>> G = np.array([[-1.0, 1.0], [-1.0, 1.0]])
    >>> float(sb.lft(G, 0.25, kind="upper")[0, 0].real)
    0.8

    References
    ----------
    Zhou, Doyle & Glover, *Robust and Optimal Control* (1996), section 10.1.
    """
    out = lft_arrays(P, K_or_Delta, kind, nu, ny)
    return out.statespace() if isinstance(out, SystemRecipe) else out


@with_blas_threads
def lft_arrays(P, K_or_Delta, kind: str = "lower", nu: int | None = None,
               ny: int | None = None):
    """:func:`lft` without python-control (internal): the same interconnection as a
    :class:`~smartbeam.systems._ss.SystemRecipe` (arrays and the signal names ``lft`` gives),
    or a matrix when both arguments are matrices."""
    if kind not in ("lower", "upper"):
        raise ConfigError("kind", kind, 'must be "lower" or "upper"')
    sP = _parts(P, "P")
    other = "K" if kind == "lower" else "Delta"
    sK = _parts(K_or_Delta, other)
    if kind == "lower":
        nu = getattr(P, "nu", None) if nu is None else nu
        ny = getattr(P, "ny", None) if ny is None else ny
    part_u, part_y = ("u", "y") if kind == "lower" else ("u_Delta", "y_Delta")
    nu = sK.nout if nu is None else _check_count(nu, "nu")
    ny = sK.nin if ny is None else _check_count(ny, "ny")
    if sK.nout != nu:
        raise ConfigError(f"{other}.outputs", sK.nout, f"{other} must have one output per "
                          f"{part_u} input of P: nu = {nu}")
    if sK.nin != ny:
        raise ConfigError(f"{other}.inputs", sK.nin, f"{other} must have one input per "
                          f"{part_y} output of P: ny = {ny}")
    if nu > sP.nin:
        raise ConfigError(f"P.inputs ({part_u})", sP.nin, f"P has {sP.nin} inputs, fewer "
                          f"than the {nu} {part_u} inputs that {other} drives")
    if ny > sP.nout:
        raise ConfigError(f"P.outputs ({part_y})", sP.nout, f"P has {sP.nout} outputs, fewer "
                          f"than the {ny} {part_y} outputs that {other} reads")
    if kind == "lower":
        return _finish_recipe(sP, sK, ny, nu)
    return _finish_recipe(sK, sP, nu, ny)


def output_sensitivity_arrays(P, K):
    """(internal) The loop ``u = K y`` closed on the plant's control channel
    ``y = G u + d``, from an output disturbance ``d`` to ``y``: ``S = (I - G K)^-1``
    (positive feedback), as :func:`lft_arrays` gives it. Finite wherever the loop is
    stable, also at an undamped plant's poles, where ``G`` itself is infinite."""
    _, (A, _B1, B2, _C1, C2, _D11, _D12, _D21, D22) = partition(P, None, None)
    ny = C2.shape[0]
    H = (A, np.hstack([np.zeros((A.shape[0], ny)), B2]), np.vstack([C2, C2]),
         np.block([[np.eye(ny), D22], [np.eye(ny), D22]]))
    return lft_arrays(H, K, nu=B2.shape[1], ny=ny)
