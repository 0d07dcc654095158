r"""Re-assembly of a model at other physical values, and the derivatives of its matrices.

The damping rule: Rayleigh damping keeps its coefficients :math:`\alpha, \beta` at the
nominal fit (:class:`~smartbeam.RayleighDamping` ``(alpha=, beta=)``), so
:math:`D = \alpha M + \beta K` moves with M and K; modal damping keeps the nominal damping
matrix.

A model from :meth:`~smartbeam.StructuralModel.reduced` has modal coordinates
:math:`q = \Phi_r^T M \ldots` with the *nominal* modes :math:`\Phi_r` (its ``transform``). It
is re-assembled in full and projected onto those same modes, :math:`M_r = \Phi_r^T M \Phi_r`
etc., so the derivatives are taken in the nominal reduced coordinates. What is neglected is
the change of the mode shapes outside the span of :math:`\Phi_r` (a perturbed *full* model
re-reduced with its own modes differs from the projection by that change); with all modes kept
the projection is exact.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sps

from ..beam.assembly import assemble
from ..beam.damping import rayleigh_fit
from ..beam.model import StructuralModel
from ..beam.paths import with_values
from ..beam.spec import RayleighDamping
from ..errors import AssumptionError, ConfigError

__all__ = ["Reassembler", "Coefficients", "coefficients", "AFFINE_TOL", "NOMINAL_TOL"]

#: relative size of X(+1) + X(-1) - 2 X(0) at which a parameter counts as entering affinely
AFFINE_TOL = 1e-8
#: relative mismatch allowed between a model and the re-assembly of its spec
NOMINAL_TOL = 1e-8


def _dense(X) -> np.ndarray:
    return X.toarray() if sps.issparse(X) else np.array(X, dtype=float)


@dataclass(frozen=True, eq=False)
class Coefficients:
    """M, D, K, actuator matrix and measurement rows (y = Cv q' + Cq q) in model coords."""

    M: np.ndarray
    D: np.ndarray
    K: np.ndarray
    Ba: np.ndarray
    Cv: np.ndarray
    Cq: np.ndarray

    def parts(self):
        return (self.M, self.D, self.K, self.Ba, self.Cv, self.Cq)


def coefficients(model: StructuralModel, measurement: str) -> Coefficients:
    """The :class:`Coefficients` of ``model`` for a plant with ``measurement``."""
    n, npz = model.n_coords, model.n_patches
    Cs = np.asarray(model.sensor_charge_matrix, dtype=float)
    zero = np.zeros((npz, n))
    if measurement == "voltage":
        Cv, Cq = model.spec.sensor_gain * Cs, zero
    elif measurement == "charge":
        Cv, Cq = zero, Cs
    else:
        ends = [int(np.argmin(np.abs(model.nodes - p.end))) for p in model.spec.patches]
        Cv, Cq = zero, model.output_matrix(ends, "w")
    return Coefficients(_dense(model.M), _dense(model.D), _dense(model.K),
                        np.asarray(model.actuator_matrix, dtype=float), Cv, Cq)


def _mismatch(a: Coefficients, b: Coefficients) -> float:
    return max(float(np.abs(x - y).max() / max(np.abs(x).max(), 1e-300))
               for x, y in zip(a.parts(), b.parts(), strict=True) if x.size and
               np.abs(x).max() > 0)


class Reassembler:
    """Builds ``model`` again at other values of its spec's fields, under the damping rule.

    Examples
    --------
    >>> import numpy as np, smartbeam as sb
    >>> model = sb.assemble(sb.paper_beam())
    >>> r = Reassembler(model)
    >>> m2 = r.model_at({"material.density": 2712.6 * 1.1})
    >>> bool(np.allclose(m2.K, model.K)), bool(np.allclose(m2.M, model.M))
    (True, False)
    """

    def __init__(self, model: StructuralModel):
        if not isinstance(model, StructuralModel):
            raise ConfigError("model", type(model).__name__, "must be a StructuralModel")
        self.model = model
        spec = model.spec
        self.T = None if model.transform is None else np.asarray(model.transform, dtype=float)
        self.rayleigh = isinstance(spec.damping, RayleighDamping)
        if self.rayleigh:
            full = model if self.T is None else assemble(spec)
            a, b = rayleigh_fit(spec.damping, full.M, full.K)
            self.damping = RayleighDamping(alpha=a, beta=b)
        self.D_keep = _dense(model.D)
        nominal = self.model_at({})
        for name in ("M", "K", "D"):
            x, y = _dense(getattr(model, name)), _dense(getattr(nominal, name))
            err = float(np.abs(x - y).max() / max(np.abs(x).max(), 1e-300))
            if not err <= NOMINAL_TOL:
                raise AssumptionError(
                    f"the model's {name} differs from the re-assembly of its spec (relative "
                    f"{err:.3g}): physical uncertainty needs a model from sb.assemble(spec) "
                    "or its .reduced(n)")

    def model_at(self, values: dict) -> StructuralModel:
        """The model with ``{path: SI value}`` set (ConfigError for a non-physical value)."""
        m = self.model
        spec = with_values(m.spec, values)
        if self.rayleigh:
            spec = replace(spec, damping=self.damping)
        full = assemble(spec)
        if self.T is None:
            if self.rayleigh:
                return full
            return replace(full, D=self.D_keep.copy(), _eig_cache={})
        T = self.T
        M, K = _dense(full.M), _dense(full.K)
        Mr, Kr = T.T @ M @ T, T.T @ K @ T
        if self.rayleigh:
            Dr = self.damping.alpha * Mr + self.damping.beta * Kr
        else:
            Dr = self.D_keep.copy()
        return StructuralModel(
            spec=spec, M=0.5 * (Mr + Mr.T), K=0.5 * (Kr + Kr.T), D=0.5 * (Dr + Dr.T),
            nodes=np.array(full.nodes), free_dofs=np.array(full.free_dofs),
            dof_labels=full.dof_labels, actuator_matrix=T.T @ full.actuator_matrix,
            sensor_charge_matrix=full.sensor_charge_matrix @ T, transform=np.array(T))

    def derivative(self, path: str, at_minus: dict, at_zero: dict, at_plus: dict,
                   measurement: str):
        """(dX/d delta, curvature) from the models at delta = -1, 0, +1 of ``path``.

        The derivative is the central difference (X(+1) - X(-1)) / 2, exact for a parameter
        that enters affinely; the curvature :math:`\\max\\|X(+1) + X(-1) - 2X(0)\\| /
        \\max\\|X(+1) - X(-1)\\|` measures the departure from affinity.
        """
        cm, c0, cp = (coefficients(self.model_at(v), measurement)
                      for v in (at_minus, at_zero, at_plus))
        parts = [0.5 * (p - q) for p, q in zip(cp.parts(), cm.parts(), strict=True)]
        rel = 0.0
        for d, p, q, z in zip(parts, cp.parts(), cm.parts(), c0.parts(), strict=True):
            if not d.size:
                continue
            curv = float(np.abs(p + q - 2 * z).max())
            ref = float(np.abs(d).max()) + 1e-13 * float(np.abs(z).max())
            rel = max(rel, curv / ref if ref > 0 else (np.inf if curv > 0 else 0.0))
        return Coefficients(*parts), rel, c0
