"""The assembled structural model: M q'' + D q' + K q = f + B_a v (Eq. 2.15).

``q`` are the model's generalized coordinates: the free physical DOFs for a model from
:func:`~smartbeam.assemble`, modal coordinates for one from :meth:`StructuralModel.reduced`.
Physical free-DOF values are always ``transform @ q`` (``transform`` is the identity for a
physical model), so every consumer that uses :meth:`force_matrix` and :meth:`output_matrix`
works on both.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from .._frozen import Frozen, frozen_value
from .._summary_repr import Summary, SummaryRepr, array_text, num
from ..errors import ConfigError
from .eigen import generalized_eigh
from .spec import SmartBeam

__all__ = ["StructuralModel"]


@dataclass(frozen=True, eq=False, repr=False)
class StructuralModel(SummaryRepr, Frozen):
    """Free-DOF finite-element model of a smart beam (SI units).

    Attributes
    ----------
    spec : SmartBeam
    M, D, K : ndarray or scipy.sparse array
        Mass, damping and stiffness in generalized coordinates (dense up to 600 free DOFs).
    nodes : ndarray
        x coordinate of every node (m), constrained ones included.
    free_dofs : ndarray
        Global DOF numbers (2 node + {0: w, 1: theta}) of the free physical DOFs.
    dof_labels : tuple of (node, "w" | "theta")
        Label of each free physical DOF.
    actuator_matrix : ndarray
        Generalized force per volt of each patch's actuator (N m / V), coords x patches.
    sensor_charge_matrix : ndarray
        Sensor charge per unit generalized coordinate (C), patches x coords.
    transform : ndarray or None
        Physical free-DOF values = transform @ q; None means the identity.
    """

    spec: SmartBeam
    M: object
    K: object
    D: object
    nodes: np.ndarray
    free_dofs: np.ndarray
    dof_labels: tuple
    actuator_matrix: np.ndarray
    sensor_charge_matrix: np.ndarray
    transform: np.ndarray | None = None
    _eig_cache: dict = field(default_factory=dict, repr=False)

    _freeze_skip = ("_eig_cache",)     # filled on first use (eigen-decomposition)

    def _summary(self) -> Summary:
        sp = self.spec
        kind = "physical DOFs" if self.transform is None else "modal coordinates"
        s = Summary(f"StructuralModel: {self.n_coords} {kind}; {self.n_nodes - 1} "
                    f"{sp.theory} elements, {sp.boundary}, {self.n_patches} patch(es)")
        f = self.natural_frequencies(min(4, self.n_coords))
        s.row("frequencies", ", ".join(num(x) for x in f) + " Hz"
              + (" ..." if self.n_coords > f.size else ""))
        for name in ("M", "D", "K"):
            m = getattr(self, name)
            s.row(name, f"{'sparse' if sps.issparse(m) else 'dense'} {m.shape[0]} x "
                        f"{m.shape[1]}")
        s.row("nodes", array_text(self.nodes, mode="range", unit="m"))
        s.row("actuator_matrix", array_text(self.actuator_matrix))
        s.row("sensor_charge_matrix", array_text(self.sensor_charge_matrix))
        s.row("transform", "identity" if self.transform is None
              else array_text(self.transform))
        return s

    # -- sizes --------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """Shape of M, D and K."""
        return self.M.shape

    @property
    def n_coords(self) -> int:
        """Number of generalized coordinates."""
        return self.M.shape[0]

    @property
    def n_dof(self) -> int:
        """Number of free physical DOFs."""
        return self.free_dofs.size

    @property
    def n_nodes(self) -> int:
        return self.nodes.size

    @property
    def n_patches(self) -> int:
        return self.actuator_matrix.shape[1]

    @property
    def is_sparse(self) -> bool:
        return sps.issparse(self.M)

    @property
    def tip_node(self) -> int:
        """Node whose transverse motion is "the tip": the free end of a cantilever, the
        midspan node otherwise."""
        if self.spec.boundary == "clamped-free":
            return self.n_nodes - 1
        return int(np.argmin(np.abs(self.nodes - 0.5 * self.spec.length)))

    # -- DOF bookkeeping ----------------------------------------------------------------
    def node_index(self, node: int) -> int:
        """Normalize a node number; negative numbers count from the tip end (-1 = last)."""
        if isinstance(node, bool) or not isinstance(node, int | np.integer):
            raise ConfigError("node", node, "must be an integer node number")
        n = self.n_nodes
        if not -n <= node < n:
            raise ConfigError("node", node, f"the mesh has nodes 0..{n - 1}")
        return int(node) % n

    @cached_property
    def _dof_position(self) -> dict[int, int]:
        return {int(g): i for i, g in enumerate(self.free_dofs)}

    def dof_index(self, node: int, kind: str = "w") -> int:
        """Position of a nodal DOF in the free physical DOF vector.

        Examples
        --------
        >>> import smartbeam as sb
        >>> m = sb.assemble(sb.paper_beam())
        >>> m.dof_index(-1, "w"), m.dof_index(1, "theta")
        (6, 1)
        """
        if kind not in ("w", "theta"):
            raise ConfigError("kind", kind, 'must be "w" or "theta"')
        i = self.node_index(node)
        g = 2 * i + (0 if kind == "w" else 1)
        try:
            return self._dof_position[g]
        except KeyError:
            raise ConfigError("node", node, f"DOF {kind} of node {i} (x = {self.nodes[i]:g} m) "
                              f"is constrained by the {self.spec.boundary} boundary") from None

    def _physical_rows(self, rows: np.ndarray) -> np.ndarray:
        """Rows of ``transform`` (or of the identity) for the given free-DOF positions."""
        if self.transform is None:
            E = np.zeros((rows.size, self.n_coords))
            E[np.arange(rows.size), rows] = 1.0
            return E
        return np.asarray(self.transform[rows])

    def output_matrix(self, nodes, kind: str = "w") -> np.ndarray:
        """Map q -> w (or theta) at ``nodes``; a constrained DOF gives a zero row."""
        nodes = [self.node_index(n) for n in np.atleast_1d(nodes).tolist()]
        out = np.zeros((len(nodes), self.n_coords))
        for r, n in enumerate(nodes):
            g = 2 * n + (0 if kind == "w" else 1)
            if g in self._dof_position:
                out[r] = self._physical_rows(np.array([self._dof_position[g]]))[0]
        return out

    def force_matrix(self, nodes) -> np.ndarray:
        """Generalized forces of unit transverse forces (N) at ``nodes`` (coords x nodes).
        A force on a constrained DOF does no work and maps to zero."""
        return self.output_matrix(nodes, "w").T

    # -- modal analysis -----------------------------------------------------------------
    def _eig(self, n: int):
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ConfigError("n", n, "must be a positive integer (the number of modes)")
        n = int(min(n, self.n_coords))
        cached = self._eig_cache.get("eig")
        if cached is None or cached[0].size < n:
            cached = generalized_eigh(self.K, self.M, n)
            self._eig_cache["eig"] = cached
        return cached[0][:n], cached[1][:, :n]

    def natural_frequencies(self, n: int = 20) -> np.ndarray:
        """The lowest ``n`` undamped natural frequencies in Hz, ascending (all ``n_coords``
        of them when ``n`` is larger)."""
        lam, _ = self._eig(n)
        f = np.sqrt(np.maximum(lam, 0.0)) / (2 * np.pi)
        f.setflags(write=False)
        return f

    def mode_shapes(self, n: int = 20) -> np.ndarray:
        """Mass-normalized mode shapes as free physical DOF vectors (n_dof x n; n at most
        ``n_coords``)."""
        _, phi = self._eig(n)
        out = phi if self.transform is None else self.transform @ phi
        return frozen_value(np.array(out))

    # -- statics ------------------------------------------------------------------------
    def _force_vector(self, force) -> np.ndarray:
        if force is None:
            return np.zeros(self.n_coords)
        if isinstance(force, dict):
            nodes = list(force)
            return self.force_matrix(nodes) @ np.array([float(force[k]) for k in nodes])
        f = np.asarray(force, dtype=float).ravel()
        if f.size != self.n_dof:
            raise ConfigError("force", f.shape, f"must have {self.n_dof} entries (free DOFs) "
                              "or be a {node: newtons} dict")
        return f if self.transform is None else self.transform.T @ f

    def static_displacement(self, force=None, voltage=None) -> np.ndarray:
        """Static free-DOF displacement under nodal loads and actuator voltages.

        Parameters
        ----------
        force : array of length n_dof, or dict {node: N}, optional
            Free-DOF load vector, or transverse forces at nodes.
        voltage : array of length n_patches, optional
            Actuator voltages (V).

        Examples
        --------
        A 1 N tip force on a plain cantilever deflects its tip by L^3 / (3 EI):

        >>> import dataclasses, smartbeam as sb
        >>> spec = dataclasses.replace(sb.paper_beam(), patches=())
        >>> m = sb.assemble(spec)
        >>> EI = spec.material.youngs_modulus * spec.width * spec.thickness**3 / 12
        >>> w = m.static_displacement(force={-1: 1.0})[m.dof_index(-1, "w")]
        >>> round(float(w / (spec.length**3 / (3 * EI))), 10)
        1.0
        """
        f = self._force_vector(force)
        if voltage is not None:
            v = np.asarray(voltage, dtype=float).ravel()
            if v.size != self.n_patches:
                raise ConfigError("voltage", v.shape, f"must have {self.n_patches} entries")
            f = f + self.actuator_matrix @ v
        q = spla.spsolve(sps.csc_array(self.K), f) if self.is_sparse else np.linalg.solve(
            self.K, f)
        return q if self.transform is None else self.transform @ q

    # -- reduction ----------------------------------------------------------------------
    def reduced(self, n_modes: int) -> StructuralModel:
        """Modal truncation to the lowest ``n_modes`` modes.

        The reduced model has the same patches, nodes and DOF labels; its generalized
        coordinates are modal amplitudes (M = I, K = diag(omega^2), D = Phi^T D Phi), and
        ``transform`` maps them back to physical DOFs.

        Examples
        --------
        >>> import smartbeam as sb
        >>> full = sb.assemble(sb.paper_beam(n_elements=16))
        >>> red = full.reduced(3)
        >>> red.shape, bool(abs(red.natural_frequencies(3) - full.natural_frequencies(3)).max()
        ...                 < 1e-9)
        ((3, 3), True)
        """
        if isinstance(n_modes, bool) or not isinstance(n_modes, int | np.integer) or not (
                1 <= n_modes <= self.n_coords):
            raise ConfigError("n_modes", n_modes, f"must be an integer in 1..{self.n_coords}")
        lam, phi = self._eig(int(n_modes))
        D = phi.T @ (self.D @ phi)
        T = phi if self.transform is None else self.transform @ phi
        return StructuralModel(
            spec=self.spec, M=np.eye(n_modes), K=np.diag(lam), D=0.5 * (D + D.T),
            nodes=np.array(self.nodes), free_dofs=np.array(self.free_dofs),
            dof_labels=self.dof_labels, actuator_matrix=phi.T @ self.actuator_matrix,
            sensor_charge_matrix=self.sensor_charge_matrix @ phi, transform=np.array(T),
        )
