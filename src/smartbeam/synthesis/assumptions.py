r"""Assumptions of H2 and H-infinity output-feedback synthesis, checked and explained.

For the generalized plant

.. math:: \dot x = A x + B_1 w + B_2 u,\quad z = C_1 x + D_{11} w + D_{12} u,\quad
          y = C_2 x + D_{21} w + D_{22} u

the Riccati-based (DGKF) solutions need (Doyle, Glover, Khargonekar & Francis, IEEE TAC 34,
1989; Zhou, Doyle & Glover 1996, sec. 14.1 and 17.1):

1. (A, B2) stabilizable and (C2, A) detectable;
2. D12 of full column rank and D21 of full row rank;
3. [A - jwI, B2; C1, D12] of full column rank and [A - jwI, B1; C2, D21] of full row rank
   for every real w (no invariant zeros of P12 or P21 on the imaginary axis).

Stabilizability, detectability and the zero conditions are decided exactly, not on a frequency
grid: the candidate modes are the eigenvalues of A (resp. of A - B2 D12^+ C1 and
A - B1 D21^+ C2, whose unobservable / uncontrollable modes are precisely the invariant zeros)
that lie on or to the right of the imaginary axis up to a relative tolerance, and each
candidate is judged by the smallest singular value of its Popov-Belevitch-Hautus matrix. A
lightly damped zero cannot be missed, since it is an eigenvalue of a matrix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._frozen import Frozen
from .._summary_repr import Summary, SummaryRepr
from ..errors import AssumptionError
from ..systems._ss import partition

__all__ = ["AssumptionItem", "AssumptionReport", "check_assumptions"]

#: an eigenvalue with |Re| <= AXIS_RTOL |lambda| (+ a tiny absolute floor) is on the axis
AXIS_RTOL = 1e-8
#: PBH matrix with sigma_min <= PBH_RTOL * ||matrix|| loses rank
PBH_RTOL = 1e-10
#: singular values below RANK_RTOL * sigma_max (or ~0 in absolute terms) do not count
RANK_RTOL = 1e-10


@dataclass(frozen=True, eq=False)
class AssumptionItem(Frozen):
    """One checked assumption: ``name``, ``passed`` and a physical explanation."""

    name: str
    passed: bool
    message: str


@dataclass(frozen=True, eq=False, repr=False)
class AssumptionReport(SummaryRepr, Frozen):
    """Outcome of :func:`check_assumptions`; ``ok`` is True when every item passed."""

    items: tuple[AssumptionItem, ...]

    def _summary(self) -> Summary:
        n_bad = len(self.failed)
        s = Summary("AssumptionReport: " + ("every assumption holds" if self.ok else
                                            f"{n_bad} of {len(self.items)} assumptions fail"))
        for i in self.items:
            s.row(i.name, ("ok" if i.passed else "FAILS") + (f": {i.message}" if i.message
                                                            and not i.passed else ""))
        return s

    @property
    def ok(self) -> bool:
        return all(i.passed for i in self.items)

    @property
    def failed(self) -> tuple[AssumptionItem, ...]:
        return tuple(i for i in self.items if not i.passed)

    def __getitem__(self, name: str) -> AssumptionItem:
        for i in self.items:
            if i.name == name:
                return i
        raise KeyError(name)

    def raise_if_failed(self, skip=()):
        """Raise :class:`~smartbeam.errors.AssumptionError` listing every failed item."""
        bad = [i for i in self.failed if i.name not in skip]
        if bad:
            raise AssumptionError("; ".join(f"[{i.name}] {i.message}" for i in bad))


def _rank(M, scale):
    if M.size == 0:
        return 0
    s = np.linalg.svd(M, compute_uv=False)
    tol = max(RANK_RTOL * s[0], 1e-14 * scale, np.finfo(float).tiny)
    return int(np.sum(s > tol))


def _right_of_axis(ev, anorm, closed_rhp=True):
    """Eigenvalues in the closed right half-plane (or on the axis only), with tolerance."""
    tol = np.maximum(AXIS_RTOL * np.abs(ev), 1e-12 * anorm)
    sel = ev.real >= -tol if closed_rhp else np.abs(ev.real) <= tol
    sel &= ev.imag >= 0  # one of each conjugate pair
    return ev[sel]


def _uncontrollable(A, B, candidates):
    """Candidates lam with [A - lam I, B] rank deficient (PBH)."""
    n = A.shape[0]
    scale = max(np.linalg.norm(np.hstack([A, B]), 2), np.finfo(float).tiny)
    out = []
    for lam in candidates:
        M = np.hstack([A - lam * np.eye(n), B.astype(complex)])
        smin = np.linalg.svd(M, compute_uv=False)[-1] if n else 1.0
        if smin <= PBH_RTOL * scale:
            out.append(complex(lam))
    return out


def _fmt(vals):
    return ", ".join(f"{v.real:.4g}{v.imag:+.4g}j" for v in vals[:4]) + (
        ", ..." if len(vals) > 4 else "")


def _zero_item(name, A, B, C, D, what):
    """Imaginary-axis invariant zeros of (A, B, C, D), D of full column rank."""
    U, s, Vt = np.linalg.svd(D, full_matrices=True)
    k = D.shape[1]
    Dpinv = (Vt.T / s) @ U[:, :k].T
    At = A - B @ Dpinv @ C
    Ct = U[:, k:].T @ C
    ev = np.linalg.eigvals(At) if At.size else np.zeros(0, complex)
    cand = _right_of_axis(ev, np.linalg.norm(At, 1) if At.size else 0.0, closed_rhp=False)
    zeros = _uncontrollable(At.T, Ct.T, cand)
    if zeros:
        return AssumptionItem(name, False, f"{what} has invariant zero(s) on the imaginary axis "
                              f"at s = {_fmt(zeros)}")
    return AssumptionItem(name, True, f"{what} has no invariant zeros on the imaginary axis")


def check_assumptions(P, nmeas=None, ncon=None):
    """Check the assumptions of H2 / H-infinity synthesis and explain each failure.

    Parameters
    ----------
    P : GeneralizedPlant, control.StateSpace or (A, B, C, D)
        Inputs ordered [w; u], outputs [z; y].
    nmeas, ncon : int, optional
        Numbers of measurements y and controls u (default: ``P.ny``, ``P.nu``).

    Returns
    -------
    AssumptionReport
        ``.ok`` and ``.items`` (each with ``name``, ``passed``, ``message``); item names are
        ``"D12 rank"``, ``"D21 rank"``, ``"stabilizable"``, ``"detectable"``,
        ``"P12 axis zeros"``, ``"P21 axis zeros"``.

    Raises
    ------
    AssumptionError
        If the plant has NaN or infinite entries, or is discrete-time.

    Examples
    --------
    >>> import numpy as np
    >>> A, B, C = -np.eye(1), np.array([[1.0, 1.0]]), np.array([[1.0], [1.0]])
    >>> r = check_assumptions((A, B, C, np.array([[0.0, 0.0], [1.0, 0.0]])), 1, 1)
    >>> r.ok, r["D12 rank"].message[:37]
    (False, 'D12 has rank 0 < 1 controls: the regu')

    References
    ----------
    Zhou, Doyle & Glover, *Robust and Optimal Control* (1996), sec. 14.1, 17.1.
    """
    s, (A, B1, B2, C1, C2, D11, D12, D21, D22) = partition(P, nmeas, ncon)
    n, nu, ny = A.shape[0], B2.shape[1], C2.shape[0]
    scale = max(np.linalg.norm(s.C, 1) + np.linalg.norm(s.D, 1),
                np.linalg.norm(s.B, 1), 1e-300)
    items = []
    r12 = _rank(D12, scale)
    ok12 = r12 == nu
    items.append(AssumptionItem("D12 rank", ok12, "D12 has full column rank" if ok12 else (
        f"D12 has rank {r12} < {nu} controls: the regulated output z does not penalize the "
        "actuator voltages (not all of them independently); add a control weight to z, e.g. "
        "a voltage weight, or call hinfsyn(..., regularize=True)")))
    r21 = _rank(D21, scale)
    ok21 = r21 == ny
    items.append(AssumptionItem("D21 rank", ok21, "D21 has full row rank" if ok21 else (
        f"D21 has rank {r21} < {ny} measurements: the measurements are noise-free (some sensor "
        "signal has no noise in w), so the controller would be asked to trust them exactly; "
        "add sensor noise to w or call hinfsyn(..., regularize=True)")))
    ev = np.linalg.eigvals(A) if n else np.zeros(0, complex)
    cand = _right_of_axis(ev, np.linalg.norm(A, 1) if n else 0.0)
    bad = _uncontrollable(A, B2, cand)
    items.append(AssumptionItem("stabilizable", not bad, "(A, B2) is stabilizable" if not bad else (
        f"(A, B2) is not stabilizable: a mode the actuators cannot influence is unstable or on "
        f"the imaginary axis (eigenvalue(s) {_fmt(bad)}); no controller can make the loop "
        "stable. Move or add actuators, or remove that mode from the model")))
    bad = _uncontrollable(A.T, C2.T, cand)
    items.append(AssumptionItem("detectable", not bad, "(C2, A) is detectable" if not bad else (
        f"(C2, A) is not detectable: a mode the sensors cannot see is unstable or on the "
        f"imaginary axis (eigenvalue(s) {_fmt(bad)}); no controller can stabilize what it "
        "cannot measure. Move or add sensors, or remove that mode from the model")))
    if ok12:
        it = _zero_item("P12 axis zeros", A, B2, C1, D12, "P12 (controls u -> regulated z)")
        if not it.passed:
            it = AssumptionItem(it.name, False, it.message + (
                ": at that frequency some actuator signal leaves z unchanged, so its cost is "
                "not seen (e.g. a weight with a pole or notch on the axis); move it slightly "
                "into the left half-plane"))
        items.append(it)
    if ok21:
        it = _zero_item("P21 axis zeros", A.T, C2.T, B1.T, D21.T,
                        "P21 (disturbances w -> measurements y)")
        if not it.passed:
            it = AssumptionItem(it.name, False, it.message + (
                ": at that frequency the sensors see no disturbance or noise, so the "
                "estimator is singular (e.g. a noise weight with a zero on the axis); move it "
                "slightly into the left half-plane"))
        items.append(it)
    return AssumptionReport(tuple(items))
