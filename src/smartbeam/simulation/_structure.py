"""The simulated structure in modal coordinates, and its link to the design plant (internal).

The simulation model (possibly a finer "truth" model) is decomposed into its mass-normalized
modes. The design plant only says what the controller measures (``plant.measurement``); the
sensors themselves are the simulation model's, so a coarse design on a fine truth model shows
spillover. Load node numbers refer to the design model and are mapped to the simulation model
by coordinate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps

from ..beam.eigen import generalized_eigh
from ..errors import AssumptionError, ConfigError

__all__ = ["ModalStructure", "modal_structure", "map_nodes", "resolve_nodes"]

#: relative off-diagonal modal damping above which damping counts as non-proportional
PROPORTIONAL_RTOL = 1e-8


@dataclass(frozen=True, eq=False)
class ModalStructure:
    omega: np.ndarray       # rad/s, ascending
    c: np.ndarray           # modal damping 2 zeta omega (1/s)
    phi: np.ndarray         # mass-normalized modes, coords x n
    M: np.ndarray           # mass matrix (dense) for projecting initial conditions

    @property
    def n(self) -> int:
        return self.omega.size


def _dense(A):
    return A.toarray() if sps.issparse(A) else np.asarray(A, dtype=float)


def modal_structure(model) -> ModalStructure:
    """All modes of ``model``; refuses non-proportional damping."""
    lam, phi = generalized_eigh(model.K, model.M, model.n_coords)
    if np.any(lam <= 0):
        raise AssumptionError("the simulated model has a rigid-body or unstable mode "
                              "(non-positive stiffness eigenvalue); simulation needs a "
                              "supported beam")
    Dm = phi.T @ (model.D @ phi)
    Dm = 0.5 * (Dm + Dm.T)
    diag = np.diag(Dm).copy()
    off = Dm - np.diag(diag)
    if np.abs(off).max(initial=0.0) > PROPORTIONAL_RTOL * max(np.abs(diag).max(initial=0.0),
                                                              1e-300):
        raise AssumptionError("the model's damping is not proportional (it couples the "
                              "modes); the modal simulator needs Rayleigh or modal damping")
    return ModalStructure(omega=np.sqrt(lam), c=diag, phi=np.asarray(phi), M=_dense(model.M))


def resolve_nodes(model, nodes, path: str = "load.nodes") -> tuple[int, ...]:
    """"all" (every node with a free transverse DOF) or node numbers of ``model``."""
    if isinstance(nodes, str):
        if nodes != "all":
            raise ConfigError(path, nodes, 'must be "all" or node numbers')
        return tuple(n for n, k in model.dof_labels if k == "w")
    out = []
    for n in nodes:
        try:
            i = model.node_index(n)
            model.dof_index(i, "w")
        except ConfigError as e:
            raise ConfigError(path, n, e.reason) from None
        out.append(i)
    return tuple(out)


def map_nodes(design, sim, nodes: tuple[int, ...]) -> np.ndarray:
    """Node numbers of ``sim`` at the coordinates of the ``design`` nodes."""
    if design is sim:
        return np.asarray(nodes, dtype=int)
    tol = 1e-9 * design.spec.length
    out = []
    for n in nodes:
        x = design.nodes[n]
        j = int(np.argmin(np.abs(sim.nodes - x)))
        if abs(sim.nodes[j] - x) > tol:
            raise ConfigError("load.nodes", n,
                              f"design node {n} (x = {x:g} m) is not a node of the simulated "
                              "model; use a truth mesh that refines the design mesh (e.g. "
                              "n_elements a multiple of the design's)")
        out.append(j)
    return np.asarray(out, dtype=int)


def check_compatible(design, sim) -> None:
    """The simulated beam must carry the design beam's patches on the same supports."""
    if design is sim:
        return
    a, b = design.spec, sim.spec
    if a.boundary != b.boundary or abs(a.length - b.length) > 1e-9 * a.length:
        raise ConfigError("model", f"{b.boundary}, L = {b.length}",
                          f"the simulated beam must have the design beam's supports and length "
                          f"({a.boundary}, L = {a.length} m)")
    if a.n_patches != b.n_patches or any(
            abs(p.start - q.start) > 1e-9 * a.length or abs(p.end - q.end) > 1e-9 * a.length
            for p, q in zip(a.patches, b.patches, strict=True)):
        raise ConfigError("model.spec.patches", b.n_patches,
                          "the simulated beam must carry the design beam's patches at the same "
                          "places (the controller drives them)")


def measurement_rows(model, ms: ModalStructure, measurement: str) -> tuple[np.ndarray, str]:
    """Rows mapping (eta, eta') to the measurement; returns (rows n_patches x n, "q" | "v")."""
    S = model.sensor_charge_matrix @ ms.phi
    if measurement == "voltage":           # V_S = G_S dq/dt (Eqs. 2.6-2.8)
        return model.spec.sensor_gain * S, "v"
    if measurement == "charge":
        return S, "q"
    if measurement == "displacement":      # w at the node nearest each patch's far end
        ends = [int(np.argmin(np.abs(model.nodes - p.end))) for p in model.spec.patches]
        return model.output_matrix(ends, "w") @ ms.phi, "q"
    raise ConfigError("plant.measurement", measurement, "is not a known measurement")


def initial_state(model, ms: ModalStructure, x0) -> np.ndarray:
    """Balanced modal state (interleaved omega eta, eta') of x0 = q0 or (q0, v0)."""
    z = np.zeros(2 * ms.n)
    if x0 is None:
        return z
    parts = x0 if isinstance(x0, tuple | list) and len(x0) == 2 and np.ndim(x0[0]) == 1 else (
        x0, None)
    vecs = []
    for name, v in zip(("x0[0]", "x0[1]"), parts, strict=True):
        if v is None:
            vecs.append(np.zeros(model.n_coords))
            continue
        try:
            v = np.asarray(v, dtype=float).ravel()
        except (TypeError, ValueError):
            raise ConfigError(name, type(v).__name__, "must be a real vector") from None
        if not np.all(np.isfinite(v)):
            raise ConfigError(name, "NaN/inf", "must be finite")
        if v.size != model.n_coords:
            raise ConfigError(name, f"{v.size} entries", f"must have {model.n_coords} entries "
                              "(the model's generalized coordinates, e.g. "
                              "model.static_displacement(...))")
        vecs.append(v)
    MP = ms.M @ ms.phi
    z[0::2] = ms.omega * (MP.T @ vecs[0])
    z[1::2] = MP.T @ vecs[1]
    return z
