"""The smart beam's generalized plant (Eqs. 2.16, 3.1, 3.2) with named signals.

    x' = A x + B1 w + B2 u
    z  = C1 x + D11 w + D12 u
    y  = C2 x + D21 w + D22 u

Inputs, in this order: ``w[0..]`` = transverse force (N) at each disturbance node, then one
sensor-noise input per patch; ``u[0..]`` = actuator voltages (V).
Outputs: ``z[0..]`` = transverse displacement (m) at each regulated node, then
``voltage_weight * u`` (one per patch); ``y[0..]`` = the measured signal of each patch.

Defaults (documented assumptions; the paper gives no values):

* ``voltage_weight = 1e-5`` m/V: 500 V of actuator voltage costs as much as 5 mm of
  displacement (Bryson's rule with the paper's +-500 V limit), so D12 has full column rank.
* ``sensor_noise = 1.0`` V: each sensor reading carries white noise of unit intensity scaled
  to 1 V, so D21 has full row rank. The noise enters y only. The level sets the estimator's
  bandwidth: with 1 V the H2 and H-infinity controllers of the paper beam are stable with
  poles below ~1.6e4 rad/s; with 1 mV they reach 1.6e7 rad/s (an estimator faster than any
  realistic sampling rate) and have unstable poles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps

from .._frozen import Frozen
from .._summary_repr import NOT_BUILT, Summary, SummaryRepr, array_text, peek, system_text
from .._threads import with_blas_threads
from ..beam.eigen import generalized_eigh
from ..beam.model import StructuralModel
from ..errors import ConfigError
from ._ss import lazy_statespace, recipe

__all__ = ["GeneralizedPlant", "plant", "MEASUREMENTS", "second_order_realization"]

MEASUREMENTS = ("voltage", "charge", "displacement")
DEFAULT_VOLTAGE_WEIGHT = 1e-5
DEFAULT_SENSOR_NOISE = 1.0


@lazy_statespace("sys", system="sys")
@dataclass(frozen=True, eq=False, repr=False)
class GeneralizedPlant(SummaryRepr, Frozen):
    """A generalized plant: ``sys`` with inputs [w; u] and outputs [z; y].

    Attributes
    ----------
    sys : control.StateSpace
        Named signals ``w[i]``, ``u[i]``, ``z[i]``, ``y[i]``; built on first access
        (python-control is imported then, not by :func:`plant`).
    nw, nu, nz, ny : int
        Partition sizes.
    model : StructuralModel
    measurement : str
        ``"voltage"``, ``"charge"`` or ``"displacement"``.
    disturbance_nodes, regulated_nodes : tuple of int
    voltage_weight, sensor_noise : float
    coordinates : str
        ``"modal"`` or ``"physical"``.
    displacement_map : ndarray
        Generalized displacements of the model, q = displacement_map @ x.
    velocity_map : ndarray
        q' = velocity_map @ x.
    """

    sys: object
    nw: int
    nu: int
    nz: int
    ny: int
    model: StructuralModel
    measurement: str
    disturbance_nodes: tuple
    regulated_nodes: tuple
    voltage_weight: float
    sensor_noise: float
    coordinates: str
    displacement_map: np.ndarray
    velocity_map: np.ndarray

    @property
    def nmeas(self) -> int:
        return self.ny

    @property
    def ncon(self) -> int:
        return self.nu

    @property
    def n_disturbance(self) -> int:
        """Number of force inputs (the first ``w`` inputs)."""
        return len(self.disturbance_nodes)

    def _summary(self) -> Summary:
        sys = peek(self, "sys")
        n = np.shape(self.displacement_map)[1] if sys is NOT_BUILT else None
        states = system_text(sys) if n is None else f"{n} states (sys not built)"
        s = Summary(f"GeneralizedPlant: {states}; w {self.nw}, u {self.nu} -> z {self.nz}, "
                    f"y {self.ny}")
        s.text(f"{self.measurement} measurement, {self.coordinates} coordinates; "
               f"{self.n_disturbance} disturbance force(s) + {self.nw - self.n_disturbance} "
               f"sensor-noise input(s); {self.nu} actuator voltage(s).")
        s.row("disturbance_nodes", ", ".join(map(str, self.disturbance_nodes)))
        s.row("regulated_nodes", ", ".join(map(str, self.regulated_nodes)))
        s.row("voltage_weight", f"{self.voltage_weight:g} m/V")
        s.row("sensor_noise", f"{self.sensor_noise:g} V")
        model = self.model
        s.row("model", f"{type(model).__name__}, {getattr(model, 'n_coords', '?')} "
                       "coordinates")
        s.row("displacement_map", array_text(self.displacement_map))
        s.row("velocity_map", array_text(self.velocity_map))
        return s


def _nodes(model: StructuralModel, nodes, name: str) -> tuple[int, ...]:
    """Resolve "all" (every node with a free transverse DOF) or a list of node numbers."""
    if isinstance(nodes, str):
        if nodes == "tip":
            return (model.tip_node,)
        if nodes != "all":
            raise ConfigError(name, nodes, 'must be "all", "tip" or a list of node numbers')
        return tuple(n for n, k in model.dof_labels if k == "w")
    out = []
    for n in np.atleast_1d(nodes).tolist():
        i = model.node_index(n)
        model.dof_index(i, "w")  # raises when the transverse DOF is constrained
        out.append(i)
    if not out:
        raise ConfigError(name, nodes, "must name at least one node")
    return tuple(out)


def second_order_realization(model: StructuralModel, coordinates: str = "modal"):
    """First-order form of M q'' + D q' + K q = f.

    Returns ``A, Tq, Tv, Tf``: x' = A x + Tf f, q = Tq x, q' = Tv x.

    ``"modal"`` uses all mass-normalized modes Phi and the balanced states
    x_i = (omega_i eta_i, eta_i') with q = Phi eta, so that each undamped mode is the
    skew block [[0, omega], [-omega, 0]] (block-diagonal A for proportional damping).
    ``"physical"`` is the paper's Eq. (2.17), x = [q; q'].
    """
    n = model.n_coords
    if coordinates == "modal":
        lam, phi = generalized_eigh(model.K, model.M, n)
        w = np.sqrt(np.maximum(lam, 0.0))
        if np.any(w <= 0):
            raise ConfigError("model", "rigid-body modes",
                              "the modal realization needs a positive-definite stiffness")
        Dm = phi.T @ (model.D @ phi)
        A = np.zeros((2 * n, 2 * n))
        i = np.arange(n)
        A[2 * i, 2 * i + 1] = w
        A[2 * i + 1, 2 * i] = -w
        A[1::2, 1::2] = -Dm
        Tq = np.zeros((n, 2 * n))
        Tv = np.zeros((n, 2 * n))
        Tq[:, 0::2] = phi / w
        Tv[:, 1::2] = phi
        Tf = np.zeros((2 * n, n))
        Tf[1::2] = phi.T
        return A, Tq, Tv, Tf
    if coordinates == "physical":
        M = model.M.toarray() if sps.issparse(model.M) else np.asarray(model.M)
        K = model.K.toarray() if sps.issparse(model.K) else np.asarray(model.K)
        D = model.D.toarray() if sps.issparse(model.D) else np.asarray(model.D)
        Minv = np.linalg.inv(M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ D]])
        Tq = np.hstack([np.eye(n), np.zeros((n, n))])
        Tv = np.hstack([np.zeros((n, n)), np.eye(n)])
        Tf = np.vstack([np.zeros((n, n)), Minv])
        return A, Tq, Tv, Tf
    raise ConfigError("coordinates", coordinates, 'must be "modal" or "physical"')


def _measurement_rows(model, measurement, Tq, Tv):
    gain = model.spec.sensor_gain
    if measurement == "voltage":      # V_S = G_S dq/dt (Eqs. 2.6-2.8)
        return gain * model.sensor_charge_matrix @ Tv
    if measurement == "charge":       # q(t) (Eq. 2.6), coulombs
        return model.sensor_charge_matrix @ Tq
    if measurement == "displacement":  # w at the patch's far end, m
        ends = []
        for p in model.spec.patches:
            ends.append(int(np.argmin(np.abs(model.nodes - p.end))))
        return model.output_matrix(ends, "w") @ Tq
    raise ConfigError("measurement", measurement, f"must be one of {MEASUREMENTS}")


@with_blas_threads
def plant(model: StructuralModel, disturbance_nodes="all", measurement: str = "voltage",
          regulated_nodes="all", voltage_weight: float = DEFAULT_VOLTAGE_WEIGHT,
          sensor_noise: float = DEFAULT_SENSOR_NOISE, coordinates: str = "modal"
          ) -> GeneralizedPlant:
    """State-space generalized plant of a smart beam.

    Parameters
    ----------
    model : StructuralModel
        From :func:`~smartbeam.assemble` (or a ``reduced`` one).
    disturbance_nodes, regulated_nodes : "all", "tip" or list of int
        Nodes with a force input / a displacement output. "all" means every node whose
        transverse DOF is free.
    measurement : {"voltage", "charge", "displacement"}
        What each patch's sensor delivers: ``"voltage"`` = G_S dq/dt (the paper's current
        amplifier), ``"charge"`` = q, ``"displacement"`` = w at the patch's far end.
    voltage_weight : float
        Weight (m/V) of the actuator voltages in z; must be > 0 for a regular problem.
    sensor_noise : float
        Scale of the sensor-noise inputs (units of y); must be > 0 for a regular problem.
    coordinates : {"modal", "physical"}
        Modal coordinates (default) are far better conditioned for large models.

    Returns
    -------
    GeneralizedPlant
        Controllers designed on it are used in positive feedback, u = K y.

    Examples
    --------
    >>> import smartbeam as sb
    >>> P = sb.plant(sb.assemble(sb.paper_beam()))
    >>> P.sys.nstates, P.nw, P.nu, P.nz, P.ny
    (16, 8, 4, 8, 4)
    >>> P.sys.input_labels[:2], P.sys.output_labels[-1]
    (['w[0]', 'w[1]'], 'y[3]')
    """
    if not isinstance(model, StructuralModel):
        raise ConfigError("model", type(model).__name__, "must be a StructuralModel")
    if model.n_patches == 0:
        raise ConfigError("model.spec.patches", (), "a plant needs at least one patch pair")
    for name, v in (("voltage_weight", voltage_weight), ("sensor_noise", sensor_noise)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v < 0:
            raise ConfigError(name, v, "must be a finite number >= 0")
    if measurement not in MEASUREMENTS:
        raise ConfigError("measurement", measurement, f"must be one of {MEASUREMENTS}")
    dnodes = _nodes(model, disturbance_nodes, "disturbance_nodes")
    rnodes = _nodes(model, regulated_nodes, "regulated_nodes")
    A, Tq, Tv, Tf = second_order_realization(model, coordinates)
    npz = model.n_patches
    B1 = np.hstack([Tf @ model.force_matrix(dnodes), np.zeros((A.shape[0], npz))])
    B2 = Tf @ model.actuator_matrix
    C1 = np.vstack([model.output_matrix(rnodes, "w") @ Tq, np.zeros((npz, A.shape[0]))])
    C2 = _measurement_rows(model, measurement, Tq, Tv)
    nw, nz = len(dnodes) + npz, len(rnodes) + npz
    D = np.zeros((nz + npz, nw + npz))
    D[len(rnodes):nz, nw:] = float(voltage_weight) * np.eye(npz)          # D12
    D[nz:, len(dnodes):nw] = float(sensor_noise) * np.eye(npz)             # D21
    inputs = [f"w[{i}]" for i in range(nw)] + [f"u[{i}]" for i in range(npz)]
    outputs = [f"z[{i}]" for i in range(nz)] + [f"y[{i}]" for i in range(npz)]
    sys = recipe(A, np.hstack([B1, B2]), np.vstack([C1, C2]), D, inputs=inputs,
                 outputs=outputs, name="smartbeam")
    return GeneralizedPlant(sys=sys, nw=nw, nu=npz, nz=nz, ny=npz, model=model,
                            measurement=measurement, disturbance_nodes=dnodes,
                            regulated_nodes=rnodes, voltage_weight=float(voltage_weight),
                            sensor_noise=float(sensor_noise), coordinates=coordinates,
                            displacement_map=Tq, velocity_map=Tv)
